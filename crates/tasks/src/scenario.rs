//! Scenario files: TOML, parsed with the path of every bad key kept for the error message.

use serde::de::DeserializeOwned;

use crate::error::TaskError;

/// Parses `text` as `T`; a syntax error, an unknown key, a wrong type or a missing key comes
/// back as [`TaskError::Scenario`] naming the dotted key.
pub fn parse<T: DeserializeOwned>(text: &str) -> Result<T, TaskError> {
    let de = toml::Deserializer::parse(text).map_err(|e| syntax_error(&e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let message = inner.message().to_string();
        // A missing key is reported at its parent's path; an unknown one at its own.
        let key = match field_in(&message, "missing field `") {
            Some(k) if path == "." || path.is_empty() => k,
            Some(k) => format!("{path}.{k}"),
            None => path,
        };
        TaskError::scenario(key, message.trim().to_string())
    })
}

/// `text` with `overrides` applied, each `dotted.key=VALUE` (the `--set` of the CLI, as in
/// Hydra or rl-baselines3-zoo's `--hyperparams`): the key's tables are created where missing,
/// VALUE is read as a TOML value (`3e-4`, `true`, `[256, 256]`, `"s"`) and, where it is not
/// one, as a bare string (`greedy`). Later overrides win. Nothing is checked against a schema
/// here: parsing the result with [`parse`] refuses an unknown key or a wrong type by name.
pub fn with_overrides(text: &str, overrides: &[String]) -> Result<String, TaskError> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut root: toml::Table = toml::from_str(text).map_err(|e| syntax_error(&e))?;
    for o in overrides {
        let Some((key, value)) = o.split_once('=') else {
            return Err(TaskError::scenario(
                o.trim(),
                "an override is KEY=VALUE, e.g. sac.learning_rate=1e-4",
            ));
        };
        let key = key.trim();
        if key.is_empty() {
            return Err(TaskError::scenario(o.trim(), "no key before the '='"));
        }
        let parts: Vec<&str> = key.split('.').map(str::trim).collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(TaskError::scenario(key, "empty part in the dotted key"));
        }
        let value = parse_value(value.trim());
        let (last, tables) = parts.split_last().expect("split yields at least one part");
        let mut table = &mut root;
        for (depth, part) in tables.iter().enumerate() {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| {
                TaskError::scenario(
                    parts[..=depth].join("."),
                    format!("is a value, not a table, so {key} cannot be set"),
                )
            })?;
        }
        table.insert(last.to_string(), value);
    }
    toml::to_string(&root).map_err(|e| TaskError::scenario("(overrides)", e.to_string()))
}

/// VALUE of an override: a TOML value where it is one, else the text as a string.
fn parse_value(text: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

fn field_in(message: &str, prefix: &str) -> Option<String> {
    let start = message.find(prefix)? + prefix.len();
    let end = message[start..].find('`')? + start;
    Some(message[start..end].to_string())
}

fn syntax_error(e: &toml::de::Error) -> TaskError {
    TaskError::scenario("(syntax)", e.message().to_string())
}

/// Checks `value` lies in `[lo, hi]` (and is finite), naming `key`.
pub fn check_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), TaskError> {
    if !value.is_finite() || value < lo || value > hi {
        return Err(TaskError::scenario(
            key,
            format!("must be in [{lo}, {hi}], got {value}"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        name: String,
        #[serde(default)]
        inner: Inner,
    }
    #[derive(Debug, Default, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        rows: u32,
    }

    #[test]
    fn errors_name_the_key() {
        let e = parse::<Outer>("name = \"a\"\n[inner]\nrows = \"six\"\n").unwrap_err();
        assert_eq!(e.field(), "inner.rows", "{e}");
        let e = parse::<Outer>("name = \"a\"\n[inner]\nrows = 1\ncols = 2\n").unwrap_err();
        assert_eq!(e.field(), "inner.cols", "{e}");
        let e = parse::<Outer>("[inner]\nrows = 1\n").unwrap_err();
        assert_eq!(e.field(), "name", "{e}");
        let e = parse::<Outer>("name = \n").unwrap_err();
        assert_eq!(e.field(), "(syntax)", "{e}");
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Run {
        name: String,
        #[serde(default)]
        sac: Sac,
    }
    #[derive(Debug, Default, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Sac {
        learning_rate: f64,
        hidden: Vec<u32>,
        base: String,
    }

    fn run(text: &str, overrides: &[&str]) -> Result<Run, TaskError> {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        parse(&with_overrides(text, &o)?)
    }

    #[test]
    fn overrides_set_values_create_tables_and_later_ones_win() {
        let text = "name = \"a\" # a comment\n[sac]\nlearning_rate = 3e-4\nhidden = [256, 256]\n";
        assert_eq!(
            with_overrides(text, &[]).unwrap(),
            text,
            "no override: the text as it is"
        );
        let r = run(
            text,
            &["sac.learning_rate=1e-4", "sac.base = greedy", "name=\"b\""],
        )
        .unwrap();
        assert_eq!(
            r,
            Run {
                name: "b".into(),
                sac: Sac {
                    learning_rate: 1e-4,
                    hidden: vec![256, 256],
                    base: "greedy".into()
                }
            }
        );
        let r = run(
            "name = \"a\"\n",
            &["sac.hidden=[64]", "sac.hidden=[32, 32]"],
        )
        .unwrap();
        assert_eq!(r.sac.hidden, vec![32, 32]);
    }

    #[test]
    fn bad_overrides_name_the_key() {
        let text = "name = \"a\"\n";
        assert_eq!(
            run(text, &["sac.learning_rate"]).unwrap_err().field(),
            "sac.learning_rate"
        );
        assert_eq!(run(text, &["sac..x=1"]).unwrap_err().field(), "sac..x");
        assert_eq!(run(text, &["=1"]).unwrap_err().field(), "=1");
        assert_eq!(run(text, &["name.x=1"]).unwrap_err().field(), "name");
        // The schema refuses what the override cannot know: unknown keys, wrong types.
        assert_eq!(run(text, &["sac.lr=1"]).unwrap_err().field(), "sac.lr");
        assert_eq!(
            run(text, &["sac.learning_rate=fast"]).unwrap_err().field(),
            "sac.learning_rate"
        );
    }
}
