//! A `.tlog` of MAVLink traffic, as QGroundControl and MAVProxy write it: records of an
//! 8-byte big-endian Unix time in microseconds followed by one raw frame, no header, both
//! directions. pymavlink reads it with `mavutil.mavlink_connection("x.tlog")`. Flushed at
//! least every [`FLUSH_PERIOD`], so a crash loses at most that much.

use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

pub use crate::logfile::FLUSH_PERIOD;
use crate::logfile::LogFile;

/// An open `.tlog`.
pub struct TlogWriter(LogFile);

/// Microseconds since the Unix epoch, now.
pub fn unix_us() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros() as u64)
}

impl TlogWriter {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        LogFile::create(path).map(Self)
    }

    /// Appends one frame stamped `unix_us`.
    pub fn record(&mut self, unix_us: u64, frame: &[u8]) -> std::io::Result<()> {
        self.0.record(&[&unix_us.to_be_bytes(), frame])
    }

    /// Writes out everything buffered.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.0.records()
    }
}
