//! Numbers, dates and durations as the pages show them.

/// Unix ms as `2026-12-24 21:03 UTC` (no time zone database on the server; the page's
/// `<time datetime>` carries the instant for the browser).
pub fn date(ms: i64) -> String {
    chrono::DateTime::from_timestamp_millis(ms)
        .map(|t| t.format("%Y-%m-%d %H:%M UTC").to_string())
        .unwrap_or_default()
}

/// Unix ms as RFC 3339, for `<time datetime>`.
pub fn iso(ms: i64) -> String {
    chrono::DateTime::from_timestamp_millis(ms)
        .map(|t| t.to_rfc3339_opts(chrono::SecondsFormat::Secs, true))
        .unwrap_or_default()
}

/// A span of milliseconds as `45 s`, `12 min 5 s`, `3 h 4 min`.
pub fn duration(ms: i64) -> String {
    let s = ms.max(0) / 1000;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, s % 3600 / 60),
    }
}

/// An integer with thousands separators: `1,048,576`.
pub fn count(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A byte size as `812 B`, `4.2 KiB`, `1.3 MiB`.
pub fn bytes(n: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if n < 1024 {
        return format!("{n} B");
    }
    let mut v = n as f64 / 1024.0;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    format!("{v:.1} {}", UNITS[unit])
}

/// A measured value with four significant digits (`0.8125`, `1,234`, `1.2e-5`).
pub fn value(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e6).contains(&a) {
        format!("{x:.3e}")
    } else if a >= 1000.0 {
        let sign = if x < 0.0 { "-" } else { "" };
        format!("{sign}{}", count(a.round() as u64))
    } else {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.decimals$}")
    }
}

/// A mean over `n` samples with its 95 % interval: for a rate, Wilson's interval over the
/// samples as trials, every number to three decimals (`0.800 [0.490, 0.943]`); otherwise the
/// half-width `ci95` (`5,234 ± 120.0`).
pub fn estimate(mean: f64, ci95: f64, n: u64, rate: bool) -> String {
    if rate && let Some((lo, hi)) = actuate_tasks::stats::wilson(mean, n) {
        return format!("{mean:.3} [{lo:.3}, {hi:.3}]");
    }
    format!("{} ± {}", value(mean), value(ci95))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_dates_and_spans_read_as_people_write_them() {
        assert_eq!(count(0), "0");
        assert_eq!(count(999), "999");
        assert_eq!(count(1_000), "1,000");
        assert_eq!(count(1_048_576), "1,048,576");
        assert_eq!(bytes(812), "812 B");
        assert_eq!(bytes(4300), "4.2 KiB");
        assert_eq!(duration(45_900), "45 s");
        assert_eq!(duration(725_000), "12 min 5 s");
        assert_eq!(duration(11_040_000), "3 h 4 min");
        assert_eq!(date(1_798_146_180_000), "2026-12-24 21:03 UTC");
        assert_eq!(iso(1_798_146_180_000), "2026-12-24T21:03:00Z");
        assert_eq!(value(0.812_54), "0.8125");
        assert_eq!(value(-12.345_6), "-12.35");
        assert_eq!(value(1234.4), "1,234");
        assert_eq!(value(1.2e-5), "1.200e-5");
        assert_eq!(value(0.0), "0");
        // 8 of 10: [0.4902, 0.9433] (actuate_tasks::stats::wilson); 20 of 20 is not [1, 1].
        assert_eq!(estimate(0.8, 0.3, 10, true), "0.800 [0.490, 0.943]");
        assert_eq!(estimate(1.0, 0.0, 20, true), "1.000 [0.839, 1.000]");
        assert_eq!(estimate(5234.0, 120.0, 10, false), "5,234 ± 120.0");
        assert_eq!(
            estimate(0.5, 0.1, 0, true),
            "0.5000 ± 0.1000",
            "no trials, no Wilson"
        );
    }
}
