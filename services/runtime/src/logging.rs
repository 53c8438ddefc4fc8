//! Logging for every process: tracing to the console and to
//! `<run dir>/logs/<process>.log`.
//!
//! The console shows warnings and errors by default (`TELEOP_LOG` overrides,
//! with `tracing-subscriber`'s filter syntax) so the launcher's status line
//! stays readable; the file gets everything at `info` and above. Lines about
//! a tick carry a `tick` field.
//!
//! The file is written by a background thread fed through a bounded
//! crossbeam channel: a stage's event loop never blocks on the disk (an
//! append can wait behind another process's fsync for milliseconds). When
//! the channel is full a line is dropped and counted instead.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;

use crossbeam_channel::{Sender, TrySendError};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::filter::LevelFilter;
use tracing_subscriber::fmt::MakeWriter;
use tracing_subscriber::prelude::*;

/// Environment variable with the run directory (set by the launcher).
pub const RUN_DIR_ENV: &str = "TELEOP_RUN_DIR";

/// `[logging]`: where the per-run directories go.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct LoggingSettings {
    /// Parent of the per-run directories (logs, status).
    pub runs_dir: PathBuf,
}

impl Default for LoggingSettings {
    fn default() -> Self {
        Self {
            runs_dir: PathBuf::from("runs"),
        }
    }
}

/// Lines the file writer may lag behind before lines are dropped.
const QUEUE_LINES: usize = 4096;

/// Hands formatted lines to the file writer thread without blocking.
#[derive(Debug, Clone)]
pub struct NonBlockingFile {
    lines: Sender<Vec<u8>>,
    dropped: Arc<AtomicU64>,
}

/// One event's bytes, sent as a whole when the formatter is done with it.
#[derive(Debug)]
pub struct LineBuffer {
    buffer: Vec<u8>,
    target: NonBlockingFile,
}

impl Write for LineBuffer {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.buffer.extend_from_slice(bytes);
        Ok(bytes.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for LineBuffer {
    fn drop(&mut self) {
        let line = std::mem::take(&mut self.buffer);
        if let Err(TrySendError::Full(_)) = self.target.lines.try_send(line) {
            self.target.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl<'a> MakeWriter<'a> for NonBlockingFile {
    type Writer = LineBuffer;

    fn make_writer(&'a self) -> Self::Writer {
        LineBuffer {
            buffer: Vec::with_capacity(256),
            target: self.clone(),
        }
    }
}

/// Keeps the file writer alive; dropping it writes what is queued and
/// joins the writer thread. Hold it until the end of `main`.
#[derive(Debug, Default)]
pub struct LogGuard {
    writer: Option<(NonBlockingFile, JoinHandle<()>)>,
    /// Where the log file is, if there is one.
    pub path: Option<std::path::PathBuf>,
}

impl LogGuard {
    /// Lines dropped because the writer lagged.
    pub fn dropped(&self) -> u64 {
        self.writer
            .as_ref()
            .map_or(0, |(w, _)| w.dropped.load(Ordering::Relaxed))
    }
}

impl Drop for LogGuard {
    fn drop(&mut self) {
        if let Some((writer, thread)) = self.writer.take() {
            // The subscriber keeps a clone of the sender; an empty line tells
            // the thread to finish once it has written everything before it.
            let _ = writer.lines.send(Vec::new());
            let _ = thread.join();
        }
    }
}

fn spawn_file_writer(file: File) -> std::io::Result<(NonBlockingFile, JoinHandle<()>)> {
    let (tx, rx) = crossbeam_channel::bounded::<Vec<u8>>(QUEUE_LINES);
    let dropped = Arc::new(AtomicU64::new(0));
    let thread = std::thread::Builder::new()
        .name("log-writer".into())
        .spawn(move || {
            let mut out = std::io::BufWriter::new(file);
            while let Ok(line) = rx.recv() {
                if line.is_empty() {
                    break;
                }
                let _ = out.write_all(&line);
                if rx.is_empty() {
                    let _ = out.flush();
                }
            }
            let _ = out.flush();
        })?;
    Ok((NonBlockingFile { lines: tx, dropped }, thread))
}

/// Environment variable with the console filter.
pub const CONSOLE_FILTER_ENV: &str = "TELEOP_LOG";

/// Installs the global subscriber for process `process`. With `run_dir`, a
/// log file is opened in `run_dir/logs/`; keep the returned guard alive so
/// its last lines are written.
pub fn init(
    process: &str,
    run_dir: Option<&Path>,
    default_console: &str,
) -> std::io::Result<LogGuard> {
    let console_filter = EnvFilter::try_from_env(CONSOLE_FILTER_ENV)
        .unwrap_or_else(|_| EnvFilter::new(default_console));
    let console = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_filter(console_filter);
    let mut guard = LogGuard::default();
    let file_layer = match run_dir {
        Some(dir) => {
            let logs = dir.join("logs");
            std::fs::create_dir_all(&logs)?;
            let path = logs.join(format!("{process}.log"));
            let file = File::options().create(true).append(true).open(&path)?;
            let (writer, thread) = spawn_file_writer(file)?;
            let layer = tracing_subscriber::fmt::layer()
                .with_writer(writer.clone())
                .with_ansi(false)
                .with_filter(LevelFilter::INFO);
            guard.writer = Some((writer, thread));
            guard.path = Some(path);
            Some(layer)
        }
        None => None,
    };
    // A second init in the same process (tests) keeps the first subscriber.
    let _ = tracing_subscriber::registry()
        .with(console)
        .with(file_layer)
        .try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    Ok(guard)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_reach_the_file_in_order_and_the_guard_flushes() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("x.log");
        let file = File::create(&path).expect("file");
        let (writer, thread) = spawn_file_writer(file).expect("writer");
        let guard = LogGuard {
            writer: Some((writer.clone(), thread)),
            path: Some(path.clone()),
        };
        for i in 0..100 {
            let mut w = writer.make_writer();
            writeln!(w, "line {i}").expect("write");
        }
        drop(writer);
        assert_eq!(guard.dropped(), 0);
        drop(guard);
        let text = std::fs::read_to_string(&path).expect("read");
        let lines: Vec<_> = text.lines().collect();
        assert_eq!(lines.len(), 100);
        assert_eq!(lines[99], "line 99");
    }
}
