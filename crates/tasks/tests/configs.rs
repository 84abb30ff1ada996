//! Every scenario file in configs/ parses, validates and builds (training configs, which have
//! an `algorithm` line, are checked by the RL crate).

#[test]
fn every_config_builds() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        if text.lines().any(|l| l.starts_with("algorithm = ")) {
            continue;
        }
        let task = text
            .lines()
            .find_map(|l| l.strip_prefix("task = \""))
            .and_then(|l| l.split('"').next())
            .unwrap_or_else(|| panic!("{} has no task line", path.display()));
        let task = actuate_tasks::TaskKind::from_name(task).unwrap();
        let scenario = actuate_tasks::Scenario::from_toml(task, &text)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        scenario.build(0).unwrap();
        seen += 1;
    }
    assert!(
        seen >= 8,
        "expected the papers' scenarios in configs/, found {seen}"
    );
}
