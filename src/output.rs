//! Writing output files atomically: a temporary file in the same directory, then a rename,
//! so that an interrupted or failed run never leaves a corrupt file where a good one was.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary name used for `path` while it is being written.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Write `bytes` to `path` atomically.
///
/// A testing hook: with `APF_ARM_FAULT=abort-before-rename:NAME` in the environment, the
/// process aborts after the temporary file of an output named `NAME` is written and before
/// the rename, leaving what a crash there leaves (the tests show that nothing is lost).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_path(path);
    let res = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        if let Ok(fault) = std::env::var("APF_ARM_FAULT")
            && fault
                .strip_prefix("abort-before-rename:")
                .map(std::ffi::OsStr::new)
                == path.file_name()
        {
            std::process::abort();
        }
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        Error::Output {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// Remove the temporary files that interrupted writes of `path` left (any process's).
pub fn remove_stale_temps(path: &Path) {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else {
        return;
    };
    let prefix = format!(".{}.", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    }) else {
        return;
    };
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if n.starts_with(&prefix) && n.ends_with(".tmp") {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Create `dir` (and parents) or fail with an output error naming it.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Output {
        path: dir.to_path_buf(),
        source,
    })?;
    // Check that it is writable now rather than after an hour of work.
    let probe = dir.join(format!(".apf-arm-write-test.{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|source| Error::Output {
        path: dir.to_path_buf(),
        source,
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Remove the file or directory `p` (a symbolic link itself, not what it points to), if
/// there is one; an output error naming it otherwise.
pub fn remove_path(p: &Path) -> Result<()> {
    let res = match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(p),
        Ok(_) => std::fs::remove_file(p),
        Err(_) => return Ok(()),
    };
    res.map_err(|source| Error::Output {
        path: p.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_a_failed_write_leaves_the_old_file() {
        let dir = std::env::temp_dir().join(format!("apf-arm-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.json");
        write_atomic(&f, b"one").unwrap();
        write_atomic(&f, b"two").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"two");
        // A destination inside a missing directory fails and leaves nothing behind.
        let bad = dir.join("missing").join("b.json");
        let e = write_atomic(&bad, b"x").unwrap_err();
        assert!(matches!(e, Error::Output { .. }), "{e:?}");
        assert!(e.to_string().contains("b.json"));
        assert_eq!(std::fs::read(&f).unwrap(), b"two");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }
}
