//! Seed 001 Algorithm 2, the immediate reward over the rewarding area after the module.
//!
//! With the K parcels of the rewarding area sorted by centroid y:
//! - step 1, pair-wise gap: d_k = y_min(p_{k+1}) − y_max(p_k) (negative when they overlap);
//! - step 2, local score: ls_k = min(10·G·arctan(d_k) + G, cap) (cap 6; G = N in the
//!   pseudocode, K in the text — see [`ScoreGain`](super::config::ScoreGain));
//! - step 3, worst case: r_t = min_k ls_k (= ls of the smallest gap, ls being increasing in d
//!   for G > 0);
//! - step 4, bonus: r_t += 20 if no d_k < 0 and K ≥ 3.
//!
//! With fewer than two parcels there is no pair and the reward is 0 (the paper is silent; our
//! choice).

/// Algorithm 2 over `intervals` = (y_min, y_max) of the parcels in the rewarding area, in any
/// order (they are sorted by centroid here, in place).
pub fn gap_reward(
    intervals: &mut [(f32, f32)],
    gain: f32,
    cap: f32,
    bonus: f32,
    bonus_min_parcels: usize,
) -> f32 {
    if intervals.len() < 2 {
        return 0.0;
    }
    intervals.sort_by(|a, b| (a.0 + a.1).total_cmp(&(b.0 + b.1)));
    let score = |d: f32| (10.0 * gain * d.atan() + gain).min(cap);
    let mut d_min = f32::INFINITY;
    let mut worst = f32::INFINITY;
    for pair in intervals.windows(2) {
        let d = pair[1].0 - pair[0].1;
        d_min = d_min.min(d);
        if gain <= 0.0 {
            worst = worst.min(score(d));
        }
    }
    // For G > 0 the local score is increasing in d, so the worst score is the score of the
    // smallest gap: one arctan a step instead of one per pair, the same value bit for bit.
    if gain > 0.0 {
        worst = score(d_min);
    }
    let all_apart = d_min >= 0.0;
    if all_apart && intervals.len() >= bonus_min_parcels {
        worst += bonus;
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_hand_computed_values() {
        // d1 = 0.3 − 0.2 = 0.1, d2 = 0.45 − 0.5 = −0.05, given in shuffled order.
        let mut v = vec![(0.45, 0.6), (0.0, 0.2), (0.3, 0.5)];
        // G = N = 25: ls1 = min(250·atan(0.1) + 25, 6) = 6; ls2 = 250·atan(−0.05) + 25
        // = −12.4896 + 25 = 12.5104 → 6. Worst 6, no bonus (an overlap).
        assert!((gap_reward(&mut v, 25.0, 6.0, 20.0, 3) - 6.0).abs() < 1e-5);
        // d2 = −0.2: 250·atan(−0.2) + 25 = 250·(−0.197396) + 25 = −24.3489.
        let mut v = vec![(0.0, 0.2), (0.3, 0.5), (0.3, 0.6)];
        let r = gap_reward(&mut v, 25.0, 6.0, 20.0, 3);
        assert!((r - (-24.3489)).abs() < 1e-3, "{r}");
        // All apart, K = 3: 6 + 20.
        let mut v = vec![(0.0, 0.2), (0.3, 0.5), (0.7, 0.9)];
        assert!((gap_reward(&mut v, 25.0, 6.0, 20.0, 3) - 26.0).abs() < 1e-5);
        // G = K = 3, d = 0.1 and 0.2: min(30·atan(0.1) + 3, 30·atan(0.2) + 3) = 5.99006.
        let mut v = vec![(0.0, 0.2), (0.3, 0.5), (0.7, 0.9)];
        let r = gap_reward(&mut v, 3.0, 6.0, 20.0, 3);
        assert!((r - (5.99006 + 20.0)).abs() < 1e-4, "{r}");
        // Two parcels apart: no bonus (K < 3).
        let mut v = vec![(0.0, 0.2), (0.3, 0.5)];
        assert!((gap_reward(&mut v, 25.0, 6.0, 20.0, 3) - 6.0).abs() < 1e-5);
        // A negative fixed gain scores every pair (the shortcut needs G > 0): G = −1,
        // d = 0.1 and 0.2: min(−10·atan(0.1) − 1, −10·atan(0.2) − 1) = −2.97396.
        let mut v = vec![(0.0, 0.2), (0.3, 0.5), (0.7, 0.9)];
        let r = gap_reward(&mut v, -1.0, 6.0, 0.0, 3);
        assert!((r - (-2.973_96)).abs() < 1e-4, "{r}");
        // One parcel: nothing to score.
        assert_eq!(gap_reward(&mut [(0.0, 0.2)], 25.0, 6.0, 20.0, 3), 0.0);
    }
}
