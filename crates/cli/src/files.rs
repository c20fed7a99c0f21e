//! Writing outputs without losing a user's data: a file that is not streamed is written to a
//! temporary name beside its destination and renamed when complete, and an existing file is
//! replaced only when the user asked for it (`--force`, or a command that edits that file).

use anyhow::{bail, Context, Result};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// `s` quoted and cut to a length fit for an error message.
pub use diversign_core::text::quoted as shorten;

/// The temporary name `path` is written under before it is renamed into place.
fn temp_name(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Fails when `path` exists and `replace` is false.
pub fn check_new(path: &Path, replace: bool) -> Result<()> {
    if !replace && path.exists() {
        bail!("{} already exists; add --force to overwrite it", path.display());
    }
    Ok(())
}

/// Makes `dir` ready to receive a command's output files: created if missing; an existing folder
/// must be empty unless `replace` (then the files the command writes replace theirs, nothing else
/// is touched).
pub fn out_dir(dir: &Path, replace: bool) -> Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            bail!("{} is a file, not a folder", dir.display());
        }
        let first = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?.next();
        if let (Some(e), false) = (first, replace) {
            let name = e.map(|e| e.file_name().to_string_lossy().into_owned()).unwrap_or_default();
            bail!(
                "{} is not empty (it holds {name}); give a new folder, or add --force to replace the files this command writes",
                dir.display()
            );
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

/// Writes `bytes` to `path` through a temporary file and a rename; refuses to replace an existing
/// file unless `replace`.
pub fn write_new(path: &Path, bytes: &[u8], replace: bool) -> Result<()> {
    check_new(path, replace)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let tmp = temp_name(path);
    let result = (|| -> Result<()> {
        let mut f = std::fs::File::create(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
        f.write_all(bytes).with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all().with_context(|| format!("writing {}", tmp.display()))?;
        // Checked again just before the rename: another process may have made the file meanwhile.
        check_new(path, replace)?;
        std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_to_replace_without_leave_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("ds-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.txt");
        write_new(&p, b"one", false).unwrap();
        let e = write_new(&p, b"two", false).unwrap_err().to_string();
        assert!(e.contains("already exists; add --force"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"one");
        write_new(&p, b"two", true).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).collect();
        assert_eq!(left.len(), 1, "no temporary file left behind");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn long_values_are_cut() {
        assert_eq!(shorten("abc"), "\"abc\"");
        let s = shorten(&"x".repeat(10_000_000));
        assert!(s.len() < 120 && s.ends_with("(10000000 characters)"), "{s}");
    }
}
