//! A log file written through a buffer and flushed at least every [`FLUSH_PERIOD`] (and on
//! drop), so a crash loses at most that much: the writer under the `.tlog` and the journal.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// The longest a record waits in the buffer.
pub const FLUSH_PERIOD: Duration = Duration::from_secs(1);

/// An open log file.
pub struct LogFile {
    out: BufWriter<File>,
    last_flush: Instant,
    records: u64,
}

impl LogFile {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(Self { out: BufWriter::new(File::create(path)?), last_flush: Instant::now(), records: 0 })
    }

    /// Appends one record made of `parts`; flushes when the last flush is a period old.
    pub fn record(&mut self, parts: &[&[u8]]) -> std::io::Result<()> {
        for p in parts {
            self.out.write_all(p)?;
        }
        self.records += 1;
        if self.last_flush.elapsed() >= FLUSH_PERIOD {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes out everything buffered.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.last_flush = Instant::now();
        self.out.flush()
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }
}

impl Drop for LogFile {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}
