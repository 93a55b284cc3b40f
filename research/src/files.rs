//! Writing results without losing or corrupting them: every file is written to a temporary
//! file beside its destination (created with O_EXCL under a random name) and renamed over
//! it, so a reader sees the old file or the whole new one, never half; the rename replaces a
//! symlink planted at the destination instead of following it. Output paths are checked
//! before long work starts.

use std::io::Write;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use crate::{ResearchError, Result};

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

pub fn temp_beside(path: &Path) -> Result<tempfile::NamedTempFile> {
    let dir = dir_of(path);
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    tempfile::Builder::new()
        .prefix(".fofpid-")
        .suffix(&suffix)
        .tempfile_in(&dir)
        .map_err(|e| ResearchError::io("cannot create a file in", dir, os_error(e)))
}

/// The OS's error without what tempfile adds to it, the temporary file's random name
/// ("… at path \"/dir/.fofpid-m3WGNK.toml\""; its wrapper hides the OS error itself): the
/// directory is what the message names.
fn os_error(e: std::io::Error) -> std::io::Error {
    let text = e.to_string();
    match text.split_once(" at path \"") {
        Some((os, _)) => std::io::Error::new(e.kind(), os.to_string()),
        None => e,
    }
}

pub fn persist(tmp: tempfile::NamedTempFile, path: &Path) -> Result<()> {
    // Readable like a file made by `>`; the temporary file itself was private (0600).
    let _ = std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644));
    tmp.persist(path)
        .map_err(|e| ResearchError::io("cannot write", path, e.error))?;
    Ok(())
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = temp_beside(path)?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .map_err(|e| ResearchError::io("cannot write", tmp.path().to_path_buf(), e))?;
    persist(tmp, path)
}

/// Writes `bytes` to `path` atomically; if that fails, keeps them in a new private directory
/// under the system temp directory and says where in the error, so finished work is not lost.
pub fn write_or_rescue(path: &Path, bytes: &[u8]) -> Result<()> {
    let Err(first) = write_atomically(path, bytes) else {
        return Ok(());
    };
    let name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| "result".into());
    let kept = tempfile::Builder::new()
        .prefix("fofpid-rescue-")
        .tempdir()
        .map(|d| d.keep().join(name))
        .ok()
        .filter(|p| write_atomically(p, bytes).is_ok());
    Err(match kept {
        Some(p) => ResearchError::invalid(
            first.to_string(),
            format!("the result was kept in {}", p.display()),
        ),
        None => first,
    })
}

/// Writes `path` atomically with `render`, which gets the temporary path to write (for
/// writers that open the file themselves, such as the plotting backends). The temporary
/// path has the destination's extension.
pub fn write_via(path: &Path, render: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temp_beside(path)?;
    render(tmp.path())?;
    persist(tmp, path)
}

/// Fails now, rather than after the work, if `path` cannot be written: its directory must
/// exist and take a new file, and `path` must not be a directory.
pub fn check_writable(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(ResearchError::invalid(
            path.display().to_string(),
            "is a directory; give a file name",
        ));
    }
    drop(temp_beside(path)?);
    Ok(())
}

/// Fails now if `dir` cannot be made and written into.
pub fn check_dir_writable(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| ResearchError::io("cannot create", dir, e))?;
    check_writable(&dir.join("check.tmp"))
}
