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
}
