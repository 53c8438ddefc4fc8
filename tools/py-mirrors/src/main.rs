//! `teleop-py-mirrors`: writes (or, with `--check`, compares) the Python
//! client's ctypes mirrors of every message.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Parser;

/// Generates clients/python/teleop_client/messages.py (the ctypes mirrors of
/// every message, enum, constant, service and task) from shared-types.
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    /// Where to write the module (default: the workspace's
    /// clients/python/teleop_client/messages.py); `-` for standard output.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Compare instead of writing: exit 1 when the file differs.
    #[arg(long)]
    check: bool,
}

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run(Cli::parse()))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let text = teleop_py_mirrors::generate().context("shared-types cannot be mirrored")?;
    let path = cli.out.unwrap_or_else(teleop_py_mirrors::default_output);
    if path.as_os_str() == "-" {
        print!("{text}");
        return Ok(());
    }
    if cli.check {
        let current = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        if current != text {
            bail!(
                "{} is not what shared-types generates: run `{}` to regenerate",
                path.display(),
                teleop_py_mirrors::REGENERATE
            );
        }
        return Ok(());
    }
    std::fs::write(&path, &text).with_context(|| format!("writing {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
