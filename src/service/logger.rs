//! The logging task: the control task hands it MAVLink frames (for the `.tlog`) and journal
//! entries through a bounded channel ([`LOG_CAPACITY`]) without ever waiting on a disk; it
//! writes them and flushes at least every [`FLUSH_PERIOD`]. A full channel drops the record
//! and counts it; a write error stops the logging (and is reported at the end), never the
//! flight.

use std::path::Path;

use tokio::sync::mpsc;

use super::journal::{Entry, FLUSH_PERIOD, Journal};
use crate::link::tlog::TlogWriter;

/// Records that may wait for the logging task (~25 s of a two-vehicle team at 100 Hz).
pub const LOG_CAPACITY: usize = 8192;

/// What the control task logs.
#[derive(Debug)]
pub enum LogRecord {
    /// Frames for the `.tlog`: (Unix µs, raw frame), in time order.
    Frames(Vec<(u64, Vec<u8>)>),
    /// A journal line.
    Entry(Entry),
}

/// What the logging task wrote.
#[derive(Debug, Clone, Default)]
pub struct LogCounts {
    /// Frames in the `.tlog`.
    pub tlog_records: u64,
    /// Lines in the journal.
    pub journal_lines: u64,
    /// Records dropped because the channel was full.
    pub dropped: u64,
    /// The write error that stopped the logging, if one did.
    pub error: Option<String>,
}

/// The control task's end of the logging task.
pub struct Logger {
    tx: Option<mpsc::Sender<LogRecord>>,
    task: Option<tokio::task::JoinHandle<LogCounts>>,
    dropped: u64,
    /// Whether a journal is written.
    pub journal: bool,
    /// Whether a `.tlog` is written.
    pub tlog: bool,
}

impl Logger {
    /// Creates the files (an error here is the caller's) and starts the task, on `runtime`
    /// (the caller's when None); with neither file, a logger that discards.
    pub fn spawn(
        tlog: Option<&Path>,
        journal: Option<&Path>,
        runtime: Option<&tokio::runtime::Handle>,
    ) -> std::io::Result<Self> {
        let mut t = tlog.map(TlogWriter::create).transpose()?;
        let mut j = journal.map(Journal::create).transpose()?;
        let (on_tlog, on_journal) = (t.is_some(), j.is_some());
        if !(on_tlog || on_journal) {
            return Ok(Self { tx: None, task: None, dropped: 0, journal: false, tlog: false });
        }
        let (tx, mut rx) = mpsc::channel::<LogRecord>(LOG_CAPACITY);
        let work = async move {
            let mut counts = LogCounts::default();
            let mut flush = tokio::time::interval(FLUSH_PERIOD);
            let result: std::io::Result<()> = async {
                loop {
                    tokio::select! {
                        record = rx.recv() => match record {
                            Some(LogRecord::Frames(frames)) => {
                                if let Some(w) = &mut t {
                                    for (us, f) in frames {
                                        w.record(us, &f)?;
                                    }
                                }
                            }
                            Some(LogRecord::Entry(e)) => {
                                if let Some(w) = &mut j {
                                    w.write(&e)?;
                                }
                            }
                            None => break,
                        },
                        _ = flush.tick() => {
                            if let Some(w) = &mut t { w.flush()?; }
                            if let Some(w) = &mut j { w.flush()?; }
                        }
                    }
                }
                if let Some(w) = &mut t {
                    w.flush()?;
                }
                if let Some(w) = &mut j {
                    w.flush()?;
                }
                Ok(())
            }
            .await;
            counts.error = result.err().map(|e| e.to_string());
            counts.tlog_records = t.as_ref().map_or(0, TlogWriter::records);
            counts.journal_lines = j.as_ref().map_or(0, Journal::lines);
            counts
        };
        let task = match runtime {
            Some(rt) => rt.spawn(work),
            None => tokio::spawn(work),
        };
        Ok(Self { tx: Some(tx), task: Some(task), dropped: 0, journal: on_journal, tlog: on_tlog })
    }

    /// Hands `record` over without waiting (dropped, and counted, when the channel is full).
    pub fn send(&mut self, record: LogRecord) {
        if let Some(tx) = &self.tx {
            if tx.try_send(record).is_err() {
                self.dropped += 1;
            }
        }
    }

    /// A journal line.
    pub fn entry(&mut self, e: Entry) {
        if self.journal {
            self.send(LogRecord::Entry(e));
        }
    }

    /// Closes the channel and waits for everything to be written and flushed.
    pub async fn finish(mut self) -> LogCounts {
        self.tx = None;
        let mut counts = match self.task.take() {
            Some(task) => task.await.unwrap_or_else(|e| LogCounts { error: Some(e.to_string()), ..Default::default() }),
            None => LogCounts::default(),
        };
        counts.dropped += self.dropped;
        counts
    }
}
