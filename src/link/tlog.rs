//! A `.tlog` of MAVLink traffic, as QGroundControl and MAVProxy write it: records of an
//! 8-byte big-endian Unix time in microseconds followed by one raw frame, no header, both
//! directions. pymavlink reads it with `mavutil.mavlink_connection("x.tlog")`. Flushed at
//! least every [`FLUSH_PERIOD`], so a crash loses at most that much.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The longest a record waits in the buffer.
pub const FLUSH_PERIOD: Duration = Duration::from_secs(1);

/// An open `.tlog`.
pub struct TlogWriter {
    out: BufWriter<File>,
    last_flush: Instant,
    records: u64,
}

/// Microseconds since the Unix epoch, now.
pub fn unix_us() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros() as u64)
}

impl TlogWriter {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(Self { out: BufWriter::new(File::create(path)?), last_flush: Instant::now(), records: 0 })
    }

    /// Appends one frame stamped `unix_us`; flushes when the last flush is a period old.
    pub fn record(&mut self, unix_us: u64, frame: &[u8]) -> std::io::Result<()> {
        self.out.write_all(&unix_us.to_be_bytes())?;
        self.out.write_all(frame)?;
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

impl Drop for TlogWriter {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}
