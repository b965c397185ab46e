//! Where a recording goes: a file, written to `<path>.tmp` by [`Recorder::create`] and renamed
//! into place by [`Recorder::finish`] (removed when `finish` fails or the recorder is dropped
//! unfinished), or memory ([`Recorder::in_memory`], [`Recorder::finish_to_bytes`]); and the
//! target the MCAP writer writes to, which remembers the first I/O error.

use super::{Recorder, RecorderOptions};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{self, BufWriter, Cursor, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// Output target: a file or memory, remembering the first I/O error (the foxglove sink reports
// write errors of individual messages only as log warnings).
// ---------------------------------------------------------------------------------------------

pub(super) enum Sink {
    File(BufWriter<File>),
    Memory(Cursor<Vec<u8>>),
}

pub(super) struct Target {
    pub(super) sink: Sink,
    pub(super) error: Option<io::Error>,
}

impl Target {
    fn latch<T>(&mut self, r: io::Result<T>) -> io::Result<T> {
        if let Err(e) = &r
            && self.error.is_none()
        {
            self.error = Some(io::Error::new(e.kind(), e.to_string()));
        }
        r
    }
}

impl Write for Target {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let r = match &mut self.sink {
            Sink::File(f) => f.write(buf),
            Sink::Memory(m) => m.write(buf),
        };
        self.latch(r)
    }

    fn flush(&mut self) -> io::Result<()> {
        let r = match &mut self.sink {
            Sink::File(f) => f.flush(),
            Sink::Memory(m) => m.flush(),
        };
        self.latch(r)
    }
}

impl Seek for Target {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let r = match &mut self.sink {
            Sink::File(f) => f.seek(pos),
            Sink::Memory(m) => m.seek(pos),
        };
        self.latch(r)
    }
}

/// Where a finished recording goes.
pub(super) enum Dest {
    /// Written to `tmp`, renamed to `path` by `finish`.
    File { tmp: PathBuf, path: PathBuf },
    /// Kept in memory.
    Memory,
}

pub(super) fn io_err(e: impl std::fmt::Display) -> io::Error {
    io::Error::other(e.to_string())
}

impl Recorder {
    /// Record to the file `path` (through `<path>.tmp` in the same directory; an existing
    /// `path` is replaced by `finish`).
    pub fn create(path: &Path, opts: RecorderOptions) -> Result<Recorder> {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        // errors name the file the user asked for, not its temp file
        let file = File::create(&tmp).map_err(|source| Error::Output {
            path: path.to_path_buf(),
            source,
        })?;
        let dest = Dest::File {
            tmp: tmp.clone(),
            path: path.to_path_buf(),
        };
        Self::with_sink(Sink::File(BufWriter::new(file)), dest, opts).inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
    }

    /// Record into memory; [`Recorder::finish_to_bytes`] returns the file.
    pub fn in_memory(opts: RecorderOptions) -> Recorder {
        Self::with_sink(Sink::Memory(Cursor::new(Vec::new())), Dest::Memory, opts)
            .expect("an in-memory MCAP writer starts without I/O errors")
    }

    /// Write the buffered records, close the file and (for [`Recorder::create`]) rename it
    /// into place.
    pub fn finish(mut self) -> Result<()> {
        let r = self.finish_inner();
        match (r, &self.dest) {
            (Ok(Sink::File(w)), Dest::File { tmp, path }) => {
                let (tmp, path) = (tmp.clone(), path.clone());
                let sync = self.opts.sync;
                let done = w
                    .into_inner()
                    .map_err(|e| e.into_error())
                    .and_then(|f| if sync { f.sync_all() } else { Ok(()) })
                    .map_err(|source| Error::Output {
                        path: tmp.clone(),
                        source,
                    })
                    .and_then(|()| {
                        std::fs::rename(&tmp, &path).map_err(|source| Error::Output {
                            path: path.clone(),
                            source,
                        })
                    });
                if done.is_err() {
                    let _ = std::fs::remove_file(&tmp);
                }
                done
            }
            (Ok(_), _) => Ok(()),
            (Err(e), _) => {
                if let Dest::File { tmp, .. } = &self.dest {
                    let _ = std::fs::remove_file(tmp);
                }
                Err(e)
            }
        }
    }

    /// Finish an in-memory recording and return the MCAP file.
    pub fn finish_to_bytes(mut self) -> Result<Vec<u8>> {
        if !matches!(self.dest, Dest::Memory) {
            return Err(Error::Recorder(
                "recorder: finish_to_bytes needs a recorder from Recorder::in_memory".into(),
            ));
        }
        match self.finish_inner()? {
            Sink::Memory(c) => Ok(c.into_inner()),
            Sink::File(_) => Err(Error::Recorder("recorder: unexpected file sink".into())),
        }
    }

    fn finish_inner(&mut self) -> Result<Sink> {
        let path = match &self.dest {
            Dest::File { tmp, .. } => tmp.clone(),
            Dest::Memory => PathBuf::from("<memory>"),
        };
        if self.exec_started {
            // The records' times (first_contact_t, ...) count from the start of the
            // execution; on this recording's time axis the plan's replay comes first.
            let t = self.exec_offset_ns;
            let text = format!(
                "execution starts: t = 0 of the run's records is t = {:.6} s here (exec_start_s)",
                self.execution_offset_s()
            );
            self.push_event(t, crate::record::EventLevel::Info, &text);
            if let Some(h) = self.handle.as_ref() {
                let mut meta = std::collections::BTreeMap::new();
                meta.insert(
                    "exec_start_s".to_string(),
                    format!("{:.9}", self.execution_offset_s()),
                );
                h.write_metadata(crate::record::TIME_METADATA_NAME, meta)
                    .map_err(|e| Error::Recorder(format!("recorder: {e}")))?;
            }
        }
        let buffered = self.flush_buffered();
        let handle = self
            .handle
            .take()
            .ok_or_else(|| Error::Recorder("recorder: already finished".into()))?;
        let closed = handle.close();
        buffered?;
        let target = closed.map_err(|e| Error::Output {
            path: path.clone(),
            source: io_err(e),
        })?;
        if let Some(source) = target.error {
            return Err(Error::Output { path, source });
        }
        Ok(target.sink)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Some(handle) = self.handle.take() {
            // Not finished: close the writer, then remove what it wrote.
            drop(handle);
            if let Dest::File { tmp, .. } = &self.dest {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}
