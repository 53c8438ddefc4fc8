//! Logging for every process: tracing to the console and to
//! `<run dir>/logs/<process>.log`.
//!
//! The console shows warnings and errors by default (`TELEOP_LOG` overrides,
//! with `tracing-subscriber`'s filter syntax) so the launcher's status line
//! stays readable; the file gets everything at `info` and above. Lines about
//! a tick carry a `tick` field.

use std::fs::File;
use std::path::Path;
use std::sync::Mutex;

use tracing_subscriber::EnvFilter;
use tracing_subscriber::filter::LevelFilter;
use tracing_subscriber::prelude::*;

/// Environment variable with the console filter.
pub const CONSOLE_FILTER_ENV: &str = "TELEOP_LOG";

/// Installs the global subscriber for process `process`. With `run_dir`, a
/// log file is opened in `run_dir/logs/`. Returns the log file's path.
pub fn init(
    process: &str,
    run_dir: Option<&Path>,
    default_console: &str,
) -> std::io::Result<Option<std::path::PathBuf>> {
    let console_filter = EnvFilter::try_from_env(CONSOLE_FILTER_ENV)
        .unwrap_or_else(|_| EnvFilter::new(default_console));
    let console = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_filter(console_filter);
    let (file_layer, path) = match run_dir {
        Some(dir) => {
            let logs = dir.join("logs");
            std::fs::create_dir_all(&logs)?;
            let path = logs.join(format!("{process}.log"));
            let file = File::options().create(true).append(true).open(&path)?;
            let layer = tracing_subscriber::fmt::layer()
                .with_writer(Mutex::new(file))
                .with_ansi(false)
                .with_filter(LevelFilter::INFO);
            (Some(layer), Some(path))
        }
        None => (None, None),
    };
    // A second init in the same process (tests) keeps the first subscriber.
    let _ = tracing_subscriber::registry()
        .with(console)
        .with(file_layer)
        .try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    Ok(path)
}
