//! The sha256 of a checkpoint: a checkpoint is a directory (weights, manifest, optimiser and
//! RNG state), so the digest covers every regular file under it in sorted path order, each as
//! its relative path, a NUL, its length as 8 little-endian bytes, then its bytes. Renaming,
//! adding, removing or changing any file changes the digest.

use std::io::Read;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::StoreError;

/// The sha256 (lower-case hex) and total size in bytes of the checkpoint at `path` (a
/// directory, or a single file).
pub fn checkpoint_digest(path: &Path) -> Result<(String, u64), StoreError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| StoreError::Io { path, source }
    };
    let mut files = Vec::new();
    if path.is_dir() {
        collect_files(path, path, &mut files)?;
    } else {
        std::fs::metadata(path).map_err(io(path))?;
        files.push((PathBuf::new(), path.to_path_buf()));
    }
    files.sort();
    let mut hasher = Sha256::new();
    let mut total = 0u64;
    let mut buffer = vec![0u8; 1 << 16];
    for (relative, full) in &files {
        let mut file = std::fs::File::open(full).map_err(io(full))?;
        let len = file.metadata().map_err(io(full))?.len();
        hasher.update(relative.to_string_lossy().as_bytes());
        hasher.update([0]);
        hasher.update(len.to_le_bytes());
        loop {
            let n = file.read(&mut buffer).map_err(io(full))?;
            if n == 0 {
                break;
            }
            hasher.update(&buffer[..n]);
        }
        total += len;
    }
    let hex = hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    Ok((hex, total))
}

fn collect_files(
    root: &Path,
    dir: &Path,
    out: &mut Vec<(PathBuf, PathBuf)>,
) -> Result<(), StoreError> {
    let io = |source| StoreError::Io {
        path: dir.to_path_buf(),
        source,
    };
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.is_dir() {
            collect_files(root, &path, out)?;
        } else if path.is_file() {
            let relative = path.strip_prefix(root).unwrap_or(&path).to_path_buf();
            out.push((relative, path));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_covers_names_and_contents_and_is_independent_of_creation_order() {
        let a = tempfile::tempdir().unwrap();
        std::fs::write(a.path().join("model.safetensors"), b"weights").unwrap();
        std::fs::create_dir(a.path().join("state")).unwrap();
        std::fs::write(a.path().join("state/rng.json"), b"{}").unwrap();
        let (hash, bytes) = checkpoint_digest(a.path()).unwrap();
        assert_eq!((hash.len(), bytes), (64, 9));

        let b = tempfile::tempdir().unwrap();
        std::fs::create_dir(b.path().join("state")).unwrap();
        std::fs::write(b.path().join("state/rng.json"), b"{}").unwrap();
        std::fs::write(b.path().join("model.safetensors"), b"weights").unwrap();
        assert_eq!(checkpoint_digest(b.path()).unwrap().0, hash);

        std::fs::write(b.path().join("model.safetensors"), b"weighTs").unwrap();
        assert_ne!(checkpoint_digest(b.path()).unwrap().0, hash);
        std::fs::write(b.path().join("model.safetensors"), b"weights").unwrap();
        std::fs::rename(
            b.path().join("state/rng.json"),
            b.path().join("state/rng2.json"),
        )
        .unwrap();
        assert_ne!(checkpoint_digest(b.path()).unwrap().0, hash);
    }

    #[test]
    fn a_missing_path_is_an_io_error_naming_it() {
        let error = checkpoint_digest(Path::new("/nonexistent/ckpt")).unwrap_err();
        assert!(
            error.to_string().starts_with("/nonexistent/ckpt"),
            "{error}"
        );
    }
}
