//! The link tunnel of a group over two hosts (`[link]`): iceoryx2's own
//! `iox2-link-tunnel-zenoh`, started in the run directory so it reads the
//! run's iceoryx2 configuration (`config/iceoryx2.toml`: the run's prefix,
//! root and the graph's service limits) and carries the group's services
//! to the other host over zenoh.
//!
//! It is woken by the other host's data (`--reactive`) and by the event
//! service of every service published here for a role there
//! (`--listener`), so a message crosses as soon as it is sent; it also
//! polls every [`POLL_MS`] for discovery and for the services nobody
//! notifies (scene poses, status). Only `teleop/*` services cross.

use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use shared_types::graph::{Role, ServiceId};
use shared_types::services;
use teleop_profile::{LinkSide, Profile};

use crate::children::{die_with_launcher, poll_child, stop_child};

/// How often the tunnel looks for new services and unnotified samples (ms).
pub const POLL_MS: u64 = 50;

/// The running tunnel.
#[derive(Debug)]
pub struct LinkTunnel {
    child: Child,
    exited: Option<ExitStatus>,
    /// Its log file.
    pub log: PathBuf,
}

/// The zenoh configuration of this host's side: the main host listens on
/// the endpoint, the other connects to it; no multicast or gossip
/// scouting, so the tunnel meets only the peer it is told about.
pub fn zenoh_config(profile: &Profile) -> String {
    let endpoint = serde_json::to_string(&profile.link.endpoint).unwrap_or_default();
    let (listen, connect) = match profile.link.side {
        LinkSide::Main => (endpoint.as_str(), ""),
        LinkSide::Remote => ("", endpoint.as_str()),
    };
    format!(
        "{{\n  mode: \"peer\",\n  listen: {{ endpoints: [{listen}] }},\n  connect: {{ endpoints: [{connect}] }},\n  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},\n}}\n"
    )
}

/// The event services whose notifications must wake the tunnel: those of
/// the services a role here publishes (and notifies) for a role on the
/// other host.
pub fn wake_listeners(profile: &Profile) -> Vec<String> {
    let roles = profile.group_options().roles();
    let here = |r: Role| profile.link.plays_here(r);
    let in_group_elsewhere = |r: Role| !here(r) && (roles.contains(&r) || !r.is_stage());
    ServiceId::ALL
        .iter()
        .map(|s| s.spec())
        .filter(|spec| spec.notifies)
        .filter(|spec| {
            let published_here =
                here(spec.publisher) || spec.co_publishers.iter().any(|&r| here(r));
            published_here
                && spec
                    .subscribers
                    .iter()
                    .any(|sub| in_group_elsewhere(sub.role))
        })
        .map(|spec| services::event_of(spec.name))
        .collect()
}

/// Finds `program`: a path as given, a bare name on `PATH` or in cargo's
/// bin directory (where `cargo install` puts it).
pub fn find_program(program: &Path) -> Option<PathBuf> {
    if program.components().count() > 1 {
        return program.is_file().then(|| program.to_owned());
    }
    let cargo_bin = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))
        .map(|d| d.join("bin"));
    std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .chain(cargo_bin)
        .map(|dir| dir.join(program))
        .find(|candidate| candidate.is_file())
}

impl LinkTunnel {
    /// Writes the zenoh configuration into `run_dir` and starts the tunnel
    /// there, its output in `run_dir/logs/link-tunnel.log`.
    pub fn start(profile: &Profile, run_dir: &Path) -> Result<Self> {
        let Some(program) = find_program(&profile.link.tunnel) else {
            bail!(
                "the link tunnel {:?} (link.tunnel) was not found on PATH or in ~/.cargo/bin; install it with \
                 `cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0 --locked`",
                profile.link.tunnel
            );
        };
        let link_dir = run_dir.join("link");
        std::fs::create_dir_all(&link_dir)
            .with_context(|| format!("creating {}", link_dir.display()))?;
        let config = link_dir.join("zenoh.json5");
        std::fs::write(&config, zenoh_config(profile))
            .with_context(|| format!("writing {}", config.display()))?;
        let logs = run_dir.join("logs");
        std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
        let log = logs.join("link-tunnel.log");
        let out =
            std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
        let err = out.try_clone().context("duplicating the tunnel's log")?;
        let mut command = Command::new(&program);
        command
            .current_dir(run_dir)
            .arg("--zenoh-config")
            .arg(&config)
            .arg("--reactive")
            .arg("--poll")
            .arg(POLL_MS.to_string())
            .arg("--allow")
            .arg("teleop/*");
        for listener in wake_listeners(profile) {
            command.arg("--listener").arg(listener);
        }
        command
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0);
        die_with_launcher(&mut command);
        let child = command
            .spawn()
            .with_context(|| format!("starting the link tunnel {}", program.display()))?;
        tracing::info!(pid = child.id(), program = %program.display(), "link tunnel started");
        Ok(Self {
            child,
            exited: None,
            log,
        })
    }

    /// The exit status, once it has exited (reaps it).
    pub fn poll_exit(&mut self) -> Option<ExitStatus> {
        poll_child(&mut self.child, &mut self.exited)
    }

    /// Stops it (SIGTERM, then SIGKILL after `grace`) and reaps it.
    pub fn stop(&mut self, grace: Duration) {
        stop_child(&mut self.child, &mut self.exited, grace);
    }
}

impl Drop for LinkTunnel {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(2));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linked(side: LinkSide) -> Profile {
        let mut p = Profile::default();
        p.link.remote = vec!["driver".to_owned()];
        p.link.side = side;
        p.link.endpoint = "tcp/10.77.0.1:7447".to_owned();
        p
    }

    #[test]
    fn the_main_host_listens_and_the_other_connects() {
        let main = zenoh_config(&linked(LinkSide::Main));
        assert!(main.contains("listen: { endpoints: [\"tcp/10.77.0.1:7447\"] }"));
        assert!(main.contains("connect: { endpoints: [] }"));
        let remote = zenoh_config(&linked(LinkSide::Remote));
        assert!(remote.contains("connect: { endpoints: [\"tcp/10.77.0.1:7447\"] }"));
        assert!(remote.contains("multicast: { enabled: false }"));
    }

    #[test]
    fn the_tunnel_wakes_for_what_crosses_from_here() {
        let main = wake_listeners(&linked(LinkSide::Main));
        // The clock's ticks and ik-blend's commands go to the driver there.
        assert!(main.contains(&services::event_of(services::TICK)));
        assert!(main.contains(&services::event_of(services::COMMAND)));
        // Observations come from there.
        assert!(!main.contains(&services::event_of(services::OBSERVATION)));
        let robot = wake_listeners(&linked(LinkSide::Remote));
        assert!(robot.contains(&services::event_of(services::OBSERVATION)));
        assert!(robot.contains(&services::event_of(services::COMMAND_RECEIPT)));
        assert!(!robot.contains(&services::event_of(services::TICK)));
    }

    #[test]
    fn a_missing_tunnel_is_an_error_that_says_how_to_install_it() {
        let mut p = linked(LinkSide::Main);
        p.link.tunnel = PathBuf::from("/nonexistent/iox2-link-tunnel-zenoh");
        let dir = tempfile::tempdir().expect("temporary directory");
        let e = LinkTunnel::start(&p, dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("cargo install iceoryx2-integrations-zenoh-link-tunnel-cli"),
            "{e}"
        );
    }
}
