//! Reading input files so that no input can hang or flood a run: every file the tool reads
//! (scenario, URDF, mesh, study settings, trial records) must be a regular file (symlinks
//! resolved) no larger than a cap for its kind, checked on the opened file before a byte is
//! read. A FIFO, a device, a socket or a directory is refused at once, naming what it is;
//! an oversized file is refused naming its size and the cap.
//!
//! The file is opened non-blocking (on Unix), so that even a FIFO swapped in after a check
//! cannot block the open; the type and size are then checked on the opened file itself.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// What kind of input a file is, which sets its size cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A file people write or a tool writes as text: scenario, URDF, SRDF, `study.json`,
    /// `summary.json` (16 MiB).
    Text,
    /// A triangle mesh, OBJ or STL (256 MiB).
    Mesh,
    /// A study's trial records, `trials.jsonl` or the journal (16 GiB).
    Records,
}

impl InputKind {
    /// The size cap, bytes.
    pub fn cap(self) -> u64 {
        match self {
            InputKind::Text => 16 << 20,
            InputKind::Mesh => 256 << 20,
            InputKind::Records => 16 << 30,
        }
    }

    /// What the cap is for, in messages.
    fn what(self) -> &'static str {
        match self {
            InputKind::Text => "text input files",
            InputKind::Mesh => "mesh files",
            InputKind::Records => "trial records",
        }
    }
}

/// A human-readable byte count (`16 MiB`).
fn bytes(n: u64) -> String {
    match n {
        n if n >= 1 << 30 && n % (1 << 30) == 0 => format!("{} GiB", n >> 30),
        n if n >= 1 << 20 && n % (1 << 20) == 0 => format!("{} MiB", n >> 20),
        n => format!("{n} bytes"),
    }
}

fn refused(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

/// Open `path` for reading without blocking on a special file.
fn open(path: &Path) -> io::Result<File> {
    let mut o = std::fs::OpenOptions::new();
    o.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.custom_flags(libc::O_NONBLOCK);
    }
    o.open(path)
}

/// Why a file that is not a regular file is refused.
fn not_regular(md: &std::fs::Metadata) -> String {
    let what = if md.is_dir() {
        "a directory"
    } else {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            let t = md.file_type();
            if t.is_fifo() {
                "a FIFO (named pipe)"
            } else if t.is_char_device() {
                "a character device"
            } else if t.is_block_device() {
                "a block device"
            } else if t.is_socket() {
                "a socket"
            } else {
                "not a regular file"
            }
        }
        #[cfg(not(unix))]
        {
            "not a regular file"
        }
    };
    format!("not a regular file: {what}")
}

/// The bytes of the input file `path` of `kind`, or why it is refused (its OS error, not a
/// regular file, over the cap).
pub fn read(path: &Path, kind: InputKind) -> io::Result<Vec<u8>> {
    // a directory cannot be opened for reading everywhere: look before opening
    let md = std::fs::metadata(path)?;
    if !md.is_file() {
        return Err(refused(not_regular(&md)));
    }
    let f = open(path)?;
    let md = f.metadata()?;
    if !md.is_file() {
        return Err(refused(not_regular(&md)));
    }
    let cap = kind.cap();
    if md.len() > cap {
        return Err(refused(format!(
            "{} bytes, over the {} cap for {}",
            md.len(),
            bytes(cap),
            kind.what()
        )));
    }
    let mut out = Vec::with_capacity(md.len() as usize);
    f.take(cap + 1).read_to_end(&mut out)?;
    if out.len() as u64 > cap {
        return Err(refused(format!(
            "grew over the {} cap for {} while being read",
            bytes(cap),
            kind.what()
        )));
    }
    Ok(out)
}

/// The text of the input file `path` of `kind` (UTF-8), or why it is refused.
pub fn read_to_string(path: &Path, kind: InputKind) -> io::Result<String> {
    String::from_utf8(read(path, kind)?)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_and_oversized_files_are_refused_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let ok = dir.path().join("a.toml");
        std::fs::write(&ok, "x = 1").unwrap();
        assert_eq!(read_to_string(&ok, InputKind::Text).unwrap(), "x = 1");
        let e = read(dir.path(), InputKind::Text).unwrap_err().to_string();
        assert!(e.contains("a directory"), "{e}");
        #[cfg(unix)]
        {
            let link = dir.path().join("zero.obj");
            std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
            let t = std::time::Instant::now();
            let e = read(&link, InputKind::Mesh).unwrap_err().to_string();
            assert!(e.contains("a character device"), "{e}");
            assert!(t.elapsed().as_secs_f64() < 1.0);
            let fifo = dir.path().join("pipe.toml");
            let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
            // SAFETY: a valid NUL-terminated path.
            assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
            let t = std::time::Instant::now();
            let e = read(&fifo, InputKind::Text).unwrap_err().to_string();
            assert!(e.contains("a FIFO"), "{e}");
            assert!(t.elapsed().as_secs_f64() < 1.0);
        }
        let big = dir.path().join("big.toml");
        let f = File::create(&big).unwrap();
        f.set_len(InputKind::Text.cap() + 1).unwrap();
        let e = read(&big, InputKind::Text).unwrap_err().to_string();
        assert!(
            e.contains("over the 16 MiB cap for text input files"),
            "{e}"
        );
        let e = read(&dir.path().join("missing.toml"), InputKind::Text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("os error"), "{e}");
    }
}
