//! Scenario and config files: TOML, parsed with the path of every bad key kept for the error
//! message; `--set` overrides of their keys; `extends`, a file built on another.

use std::path::{Path, PathBuf};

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

/// The key naming the file a config or scenario file builds on.
pub const EXTENDS: &str = "extends";

/// The text of the file at `path` with its `extends` chain resolved: a file may name another
/// (`extends = "base.toml"`, relative to the file's own directory) whose keys it starts from.
/// Its own keys are merged over the base's key by key, a table into a table, any other value
/// (arrays too) replacing the base's; the base may itself extend another. A key of the base
/// cannot be removed, only given another value. The values at `path_keys` (dotted keys of
/// relative paths, e.g. a training config's `env.scenario`) are rebased so they still name
/// what they named from the base's directory. A file without `extends` comes back as it is,
/// comments and all; otherwise the merged TOML. A missing file, a cycle and an `extends` that
/// is not a string are refused naming `extends`; unknown keys are left to the schema, which
/// refuses them by name when the text is parsed.
pub fn read_extended(path: &Path, path_keys: &[&str]) -> Result<String, TaskError> {
    let text = read(path, None)?;
    let root: toml::Table = toml::from_str(&text).map_err(|e| syntax_error(&e))?;
    if !root.contains_key(EXTENDS) {
        return Ok(text);
    }
    let mut chain = Vec::new();
    let table = resolve(path, root, path_keys, &mut chain)?;
    toml::to_string(&table).map_err(|e| TaskError::scenario(EXTENDS, e.to_string()))
}

/// A file by its name only: messages may reach clients of a service, which must not learn
/// where the server keeps its files.
fn name(path: &Path) -> String {
    path.file_name()
        .map_or_else(|| "a file".into(), |n| n.to_string_lossy().into_owned())
}

fn read(path: &Path, extended_by: Option<&Path>) -> Result<String, TaskError> {
    std::fs::read_to_string(path).map_err(|e| {
        let cause = e.kind();
        match extended_by {
            None => TaskError::invalid("file", format!("{}: {cause}", name(path))),
            Some(by) => TaskError::scenario(
                EXTENDS,
                format!("{} (extended by {}): {cause}", name(path), name(by)),
            ),
        }
    })
}

/// `root`, the table of the file at `path`, merged over its base's (recursively); `chain`
/// holds the files being resolved, to refuse a cycle.
fn resolve(
    path: &Path,
    mut root: toml::Table,
    path_keys: &[&str],
    chain: &mut Vec<PathBuf>,
) -> Result<toml::Table, TaskError> {
    let me = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    if chain.contains(&me) {
        let names: Vec<String> = chain.iter().map(|p| name(p)).collect();
        return Err(TaskError::scenario(
            EXTENDS,
            format!(
                "{} extends itself through {}",
                name(path),
                names.join(" → ")
            ),
        ));
    }
    let Some(base) = root.remove(EXTENDS) else {
        return Ok(root);
    };
    let toml::Value::String(base) = base else {
        return Err(TaskError::scenario(
            EXTENDS,
            format!("in {}: must be a file name, a string", name(path)),
        ));
    };
    chain.push(me);
    let base_path = path.parent().unwrap_or(Path::new(".")).join(&base);
    let text = read(&base_path, Some(path))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| {
        TaskError::scenario(EXTENDS, format!("{}: {}", name(&base_path), e.message()))
    })?;
    let mut merged = resolve(&base_path, table, path_keys, chain)?;
    chain.pop();
    let base_dir = Path::new(&base).parent().unwrap_or(Path::new(""));
    for key in path_keys {
        rebase(&mut merged, key, base_dir);
    }
    merge(&mut merged, root);
    Ok(merged)
}

/// Merges `over` into `base`: tables into tables, other values replacing.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// The relative path at dotted `key` of `table`, written from a file in `dir` (relative to
/// the extending file), made relative to the extending file.
fn rebase(table: &mut toml::Table, key: &str, dir: &Path) {
    let (tables, last) = match key.rsplit_once('.') {
        Some((t, l)) => (t.split('.').collect::<Vec<_>>(), l),
        None => (Vec::new(), key),
    };
    let mut t = table;
    for part in tables {
        match t.get_mut(part) {
            Some(toml::Value::Table(inner)) => t = inner,
            _ => return,
        }
    }
    if let Some(toml::Value::String(p)) = t.get_mut(last)
        && Path::new(p.as_str()).is_relative()
    {
        *p = normalise(&dir.join(p.as_str())).display().to_string();
    }
}

/// `path` with `x/..` and `.` taken out, lexically (leading `..` kept).
fn normalise(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component<'_>> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out.iter().collect()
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

    #[test]
    fn a_file_extends_its_base_key_by_key_and_paths_keep_their_target() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, text).unwrap();
            p
        };
        write(
            "bases/root.toml",
            "name = \"root\"\nscenario = \"../s.toml\"\n[sac]\nlearning_rate = 3e-4\nhidden = [256, 256]\nbase = \"x\"\n",
        );
        write(
            "bases/mid.toml",
            "extends = \"root.toml\"\n[sac]\nhidden = [64]\n",
        );
        let top = write(
            "top.toml",
            "# a comment\nextends = \"bases/mid.toml\"\nname = \"top\"\n[sac]\nbase = \"greedy\"\n",
        );
        let text = read_extended(&top, &["scenario"]).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(t["name"].as_str(), Some("top"));
        assert_eq!(t["scenario"].as_str(), Some("s.toml"), "{text}");
        assert!(!t.contains_key(EXTENDS));
        #[derive(Debug, Deserialize, PartialEq)]
        #[serde(deny_unknown_fields)]
        struct Top {
            name: String,
            scenario: String,
            sac: Sac,
        }
        let parsed: Top = parse(&text).unwrap();
        assert_eq!(
            parsed.sac,
            Sac {
                learning_rate: 3e-4,
                hidden: vec![64],
                base: "greedy".into()
            }
        );
        // A chain over directories: each base's paths keep naming what they named.
        write(
            "shared/root.toml",
            "name = \"r\"\nscenario = \"scenes/s.toml\"\ninit = \"/abs/ckpt\"\n",
        );
        write("family/mid.toml", "extends = \"../shared/root.toml\"\n");
        let leaf = write("runs/leaf.toml", "extends = \"../family/mid.toml\"\n");
        let t: toml::Table =
            toml::from_str(&read_extended(&leaf, &["scenario", "init"]).unwrap()).unwrap();
        assert_eq!(t["scenario"].as_str(), Some("../shared/scenes/s.toml"));
        assert_eq!(t["init"].as_str(), Some("/abs/ckpt"), "absolute paths stay");
        // Without `extends` the text is the file's, comments and all.
        let plain = write("plain.toml", "# keep me\nname = \"p\"\n");
        assert_eq!(
            read_extended(&plain, &[]).unwrap(),
            "# keep me\nname = \"p\"\n"
        );
    }

    #[test]
    fn cycles_missing_bases_and_unknown_keys_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        write("a.toml", "extends = \"b.toml\"\n");
        let b = write("b.toml", "extends = \"a.toml\"\n");
        let e = read_extended(&b, &[]).unwrap_err();
        assert_eq!(e.field(), EXTENDS, "{e}");
        assert!(e.to_string().contains("extends itself"), "{e}");
        let missing = write("m.toml", "extends = \"nowhere.toml\"\n");
        let e = read_extended(&missing, &[]).unwrap_err();
        assert_eq!(e.field(), EXTENDS);
        // Files by name only: a service's client learns nothing of the server's layout.
        let dir_text = dir.path().display().to_string();
        for e in [e, read_extended(&b, &[]).unwrap_err()] {
            assert!(!e.to_string().contains(&dir_text), "{e}");
        }
        let number = write("n.toml", "extends = 3\n");
        assert_eq!(read_extended(&number, &[]).unwrap_err().field(), EXTENDS);
        write("base.toml", "name = \"a\"\n[inner]\nrows = 1\n");
        let unknown = write("u.toml", "extends = \"base.toml\"\n[inner]\ncolumns = 2\n");
        let text = read_extended(&unknown, &[]).unwrap();
        assert_eq!(parse::<Outer>(&text).unwrap_err().field(), "inner.columns");
    }
}
