//! What a supervised run says on the terminal: the opening line, and the
//! status line's pacing.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use anyhow::Result;
use shared_types::graph::Role;
use teleop_profile::Profile;

use super::SuperviseOptions;
use crate::plan::driver_kind;

/// How often the status line is refreshed.
const STATUS_INTERVAL: Duration = Duration::from_millis(250);

/// Says what runs, where, before anything starts (and the console's
/// secret, when this host serves the console).
pub(super) fn announce(profile: &Profile, options: &SuperviseOptions) -> Result<()> {
    let link = &profile.link;
    eprintln!(
        "teleop: {} at {} Hz ({}), {} driver, operator {}, {} episodes, run dir {}, iceoryx2 prefix {}",
        profile.task,
        profile.clock.rate_hz,
        profile.clock.mode_name(),
        driver_kind(profile).name(),
        profile.operator.profile.name(),
        if profile.episodes > 0 {
            profile.episodes.to_string()
        } else {
            "unlimited".to_owned()
        },
        options.run_dir.display(),
        options.prefix
    );
    if profile.console.enabled && link.plays_here(Role::Console) {
        crate::console_secret::announce(profile, &options.run_dir)?;
    }
    if link.is_linked() {
        let elsewhere: Vec<&str> = profile.roles_elsewhere().iter().map(|r| r.name()).collect();
        eprintln!(
            "teleop: a group over two hosts: {} on the other host, linked {} {}",
            elsewhere.join(", "),
            match link.side {
                teleop_profile::LinkSide::Main => "listening on",
                teleop_profile::LinkSide::Remote => "to",
            },
            link.endpoint
        );
    }
    Ok(())
}

/// The status line's pacing: refreshed in place on a terminal, a plain
/// line every two seconds otherwise, nothing when quiet.
pub(super) struct StatusLine {
    pub(super) tty: bool,
    quiet: bool,
    last: Instant,
    last_plain: Instant,
}

impl StatusLine {
    /// A status line for stderr (on a terminal unless `quiet`).
    pub(super) fn new(quiet: bool) -> Self {
        Self {
            tty: std::io::stderr().is_terminal() && !quiet,
            quiet,
            last: Instant::now(),
            last_plain: Instant::now(),
        }
    }

    /// Whether a refresh is due (and marks it done).
    pub(super) fn due(&mut self) -> bool {
        let due = self.last.elapsed() >= STATUS_INTERVAL;
        if due {
            self.last = Instant::now();
        }
        due
    }

    /// Shows `line`: in place on a terminal, else every two seconds.
    pub(super) fn show(&mut self, line: String) {
        if self.tty {
            eprint!("\r\x1b[2K{line}");
            let _ = std::io::stderr().flush();
        } else if !self.quiet && self.last_plain.elapsed() >= Duration::from_secs(2) {
            eprintln!("{line}");
            self.last_plain = Instant::now();
        }
    }
}
