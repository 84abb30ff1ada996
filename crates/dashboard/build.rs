//! Bundles the browser code (`web/`) into the binary: `npm ci` from the committed lockfile
//! (again only when the lockfile changes) and esbuild into content-hashed files, listed in
//! `$OUT_DIR/assets.rs` and embedded with `include_bytes!`.
//!
//! The work happens in a copy of `web/` under `$OUT_DIR` (a build script leaves the source
//! tree alone), so `node_modules` lives there, one per profile. Without Node.js and npm the
//! build warns and the pages are served without scripts (tables in place of charts);
//! `ACTUATE_DASHBOARD_BUILD=require` (CI sets it) makes that an error.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::{env, fs};

use sha2::{Digest, Sha256};

fn main() {
    let web = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap()).join("web");
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    for input in ["src", "package.json", "package-lock.json", ".npmrc"] {
        println!("cargo:rerun-if-changed={}", web.join(input).display());
    }
    println!("cargo:rerun-if-env-changed=ACTUATE_DASHBOARD_BUILD");
    let required = env::var("ACTUATE_DASHBOARD_BUILD").is_ok_and(|v| v == "require");
    let listing = match bundle(&web, &out) {
        Ok(listing) => listing,
        Err(why) if required => {
            panic!(
                "the dashboard's browser code was not built (ACTUATE_DASHBOARD_BUILD=require): {why}"
            )
        }
        Err(why) => {
            println!(
                "cargo:warning=the dashboard is built without its scripts (tables in place of charts): {why}"
            );
            "/// No browser code: the build had no npm.\npub static ASSETS: &[Asset] = &[];\n\
             /// axe-core's script, for the browser tests.\npub const AXE_CORE: Option<&str> = None;\n"
                .to_string()
        }
    };
    fs::write(out.join("assets.rs"), listing).unwrap();
}

/// Installs and bundles in `$OUT_DIR/web`; returns the Rust listing of the bundle's files.
fn bundle(web: &Path, out: &Path) -> Result<String, String> {
    let work = out.join("web");
    copy_tree(web, &work, &["node_modules"]).map_err(|e| format!("copying web/: {e}"))?;
    let lock = fs::read(web.join("package-lock.json"))
        .map_err(|e| format!("web/package-lock.json: {e}"))?;
    let stamp_path = work.join("node_modules/.actuate-lock-sha256");
    let stamp: String = Sha256::digest(&lock)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    if fs::read_to_string(&stamp_path).ok().as_deref() != Some(stamp.as_str()) {
        // --ignore-scripts: no package's install script runs (esbuild's only links its
        // platform binary, which the optional @esbuild/<platform> package holds).
        run(Command::new("npm")
            .args(["ci", "--ignore-scripts", "--no-audit", "--no-fund"])
            .current_dir(&work))?;
        fs::write(&stamp_path, &stamp).map_err(|e| e.to_string())?;
    }
    let assets = out.join("assets");
    let _ = fs::remove_dir_all(&assets);
    run(Command::new("node")
        .arg(work.join("node_modules/esbuild/bin/esbuild"))
        .args([
            "src/main.ts",
            "--bundle",
            "--minify",
            "--format=esm",
            "--target=es2020",
            "--legal-comments=none",
            "--entry-names=[name]-[hash]",
            "--log-level=warning",
        ])
        .arg(format!("--outdir={}", assets.display()))
        .current_dir(&work))?;
    let mut listing = String::new();
    let mut names: Vec<String> = fs::read_dir(&assets)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .collect();
    names.sort();
    let one = |ext: &str| names.iter().filter(|n| n.ends_with(ext)).count() == 1;
    if !one(".js") || !one(".css") {
        return Err(format!("esbuild wrote {names:?}, not one .js and one .css"));
    }
    writeln!(
        listing,
        "/// The bundle's files, content-hashed names.\npub static ASSETS: &[Asset] = &["
    )
    .unwrap();
    for name in &names {
        let path = assets.join(name);
        writeln!(
            listing,
            "    Asset {{ name: {name:?}, bytes: include_bytes!({:?}) }},",
            path.display().to_string()
        )
        .unwrap();
    }
    writeln!(listing, "];").unwrap();
    let axe = work.join("node_modules/axe-core/axe.min.js");
    writeln!(listing, "/// axe-core's script, for the browser tests.\npub const AXE_CORE: Option<&str> = Some({:?});", axe.display().to_string()).unwrap();
    Ok(listing)
}

fn run(cmd: &mut Command) -> Result<(), String> {
    let shown = format!("{cmd:?}");
    let status = cmd.status().map_err(|e| format!("{shown}: {e}"))?;
    status
        .success()
        .then_some(())
        .ok_or_else(|| format!("{shown}: {status}"))
}

/// Copies `from` into `to` (files that differ only, so mtimes of unchanged inputs stay),
/// skipping the directories named in `skip`.
fn copy_tree(from: &Path, to: &Path, skip: &[&str]) -> std::io::Result<()> {
    fs::create_dir_all(to)?;
    for entry in fs::read_dir(from)? {
        let entry = entry?;
        let name = entry.file_name();
        if skip.iter().any(|s| name == *s) {
            continue;
        }
        let (src, dst) = (entry.path(), to.join(&name));
        if entry.file_type()?.is_dir() {
            copy_tree(&src, &dst, skip)?;
        } else if fs::read(&dst).ok() != Some(fs::read(&src)?) {
            fs::copy(&src, &dst)?;
        }
    }
    Ok(())
}
