//! Puts the git commit into `checkpoint::code_version()` (manifests say which code wrote them).
//! Outside a git checkout (a source tarball) the version says "unknown commit".

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for f in [".git/HEAD", ".git/index"] {
        println!("cargo:rerun-if-changed={}", root.join(f).display());
    }
    let out = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(&root)
        .output();
    if let Ok(o) = out
        && o.status.success()
    {
        let commit = String::from_utf8_lossy(&o.stdout).trim().to_string();
        println!("cargo:rustc-env=ACTUATE_GIT_COMMIT={commit}");
    }
}
