//! Where a helper program the group starts lives (the link tunnel, `ip`):
//! one lookup for the launcher and the benches.

use std::path::{Path, PathBuf};

/// `program` as found: a path as given when it has a directory, else the
/// first on `PATH` or in cargo's bin directory (where `cargo install` puts
/// it).
pub fn find_program(program: &Path) -> Option<PathBuf> {
    if program.components().count() > 1 {
        return program.is_file().then(|| program.to_owned());
    }
    std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .chain(cargo_bin())
        .map(|dir| dir.join(program))
        .find(|candidate| candidate.is_file())
}

/// Cargo's bin directory: `$CARGO_HOME/bin`, else `~/.cargo/bin`.
pub fn cargo_bin() -> Option<PathBuf> {
    std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))
        .map(|d| d.join("bin"))
}
