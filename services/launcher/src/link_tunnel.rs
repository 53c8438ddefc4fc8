//! The link tunnel of a group over two hosts (`[link]`): `teleop-link`
//! (services/link) or iceoryx2's own `iox2-link-tunnel-zenoh`, started in
//! the run directory so it reads the run's iceoryx2 configuration
//! (`config/iceoryx2.toml`: the run's prefix, root and the graph's service
//! limits) and carries the group's services to the other host over zenoh.
//!
//! It is woken by the other host's data and by the event service of every
//! service published here for a role there (`--listener`), so a message
//! crosses as soon as it is sent; discovery, and the services nobody
//! notifies (scene poses, status) when nothing else wakes it, wait for its
//! interval ([`DISCOVER_MS`] for teleop-link, [`POLL_MS`] for iceoryx2's).
//! Only `teleop/*` services cross. With `link.certificates` the hosts
//! authenticate each other over mutual TLS and each accepts from the other
//! only the samples of the services the other's roles publish (zenoh's
//! access control, by the certificates' common names).

use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use shared_types::graph::{Role, ServiceId};
use shared_types::services;
use teleop_profile::{IOX2_TUNNEL_PROGRAM, LinkSide, Profile};
use teleop_runtime::programs::find_program;

use crate::children::{die_with_launcher, poll_child, stop_child};
use crate::link_certs::{HostCertificates, common_name};

/// How often the tunnel looks for new services and unnotified samples (ms).
pub const POLL_MS: u64 = 50;

/// How often teleop-link runs discovery (ms), which also moves what no
/// wake-up announced. Measured at 20 Hz fixed rate over the veth pair: 50
/// ms gave 0 misses in 401 ticks and a tick->command p99 of 2.8 ms, 250 ms
/// gave 5 misses and a p99 of 64 ms (samples left for the next cycle).
pub const DISCOVER_MS: u64 = 50;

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
/// scouting, so the tunnel meets only the peer it is told about. With
/// `tls`, mutual TLS and the access control of [`access_control`].
pub fn zenoh_config(profile: &Profile, tls: Option<&HostCertificates>) -> Result<String> {
    let endpoint = json(&profile.link.endpoint);
    let (listen, connect) = match profile.link.side {
        LinkSide::Main => (endpoint.as_str(), ""),
        LinkSide::Remote => ("", endpoint.as_str()),
    };
    let mut text = format!(
        "{{\n  mode: \"peer\",\n  listen: {{ endpoints: [{listen}] }},\n  connect: {{ endpoints: [{connect}] }},\n  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},\n"
    );
    if let Some(files) = tls {
        let path = |p: &Path| json(&p.to_string_lossy());
        let (ca, cert, key) = (path(&files.ca), path(&files.cert), path(&files.key));
        text.push_str(&format!(
            "  transport: {{ link: {{ tls: {{\n    root_ca_certificate: {ca},\n    listen_certificate: {cert},\n    listen_private_key: {key},\n    connect_certificate: {cert},\n    connect_private_key: {key},\n    enable_mtls: true,\n    verify_name_on_connect: true,\n  }} }} }},\n"
        ));
        text.push_str(&access_control(profile)?);
    }
    text.push_str("}\n");
    Ok(text)
}

/// `text` as a JSON string, for the generated configuration.
fn json(text: &str) -> String {
    serde_json::to_string(text).unwrap_or_else(|_| "\"\"".to_owned())
}

/// The services whose samples this host accepts from the other: those a
/// role playing there publishes (the launcher plays on both).
pub fn accepted_from_other_host(profile: &Profile) -> Vec<&'static str> {
    let there = |r: Role| r == Role::Launcher || !profile.link.plays_here(r);
    ServiceId::ALL
        .iter()
        .map(|s| s.spec())
        .filter(|spec| there(spec.publisher) || spec.co_publishers.iter().any(|&r| there(r)))
        .map(|spec| spec.name)
        .collect()
}

/// zenoh's access control for this host: the other host (known by its
/// certificate's common name) may take part in discovery and subscribe to
/// anything of the link's, and may put samples only on the channels of
/// [`accepted_from_other_host`]; anything else it sends is dropped.
pub fn access_control(profile: &Profile) -> Result<String> {
    let other = match profile.link.side {
        LinkSide::Main => LinkSide::Remote,
        LinkSide::Remote => LinkSide::Main,
    };
    let mut keys = Vec::new();
    for name in accepted_from_other_host(profile) {
        let pair = teleop_runtime::ipc::link_keys::channel_keys(name, &services::event_of(name))
            .map_err(anyhow::Error::msg)?;
        keys.extend(pair);
    }
    let keys = keys.iter().map(|k| json(k)).collect::<Vec<_>>().join(", ");
    Ok(format!(
        "  access_control: {{\n    enabled: true,\n    default_permission: \"deny\",\n    rules: [\n\
         \x20     {{ id: \"discovery\", permission: \"allow\", flows: [\"ingress\", \"egress\"],\n\
         \x20       messages: [\"declare_subscriber\", \"declare_queryable\", \"query\", \"reply\", \"liveliness_token\", \"liveliness_query\", \"declare_liveliness_subscriber\"],\n\
         \x20       key_exprs: [\"iox2/v1/**\"] }},\n\
         \x20     {{ id: \"samples-out\", permission: \"allow\", flows: [\"egress\"], messages: [\"put\", \"delete\"], key_exprs: [\"iox2/v1/channel/**\"] }},\n\
         \x20     {{ id: \"withdrawals\", permission: \"allow\", flows: [\"ingress\", \"egress\"], messages: [\"delete\"], key_exprs: [\"iox2/v1/offer/**\"] }},\n\
         \x20     {{ id: \"samples-in\", permission: \"allow\", flows: [\"ingress\"], messages: [\"put\", \"delete\"], key_exprs: [{keys}] }},\n\
         \x20   ],\n    subjects: [ {{ id: \"other-host\", cert_common_names: [\"{}\"] }} ],\n\
         \x20   policies: [ {{ rules: [\"discovery\", \"samples-out\", \"withdrawals\", \"samples-in\"], subjects: [\"other-host\"] }} ],\n  }},\n",
        common_name(other)
    ))
}

/// The program's own arguments: `teleop-link`'s (it also notifies
/// `notify` after a crossing), or iceoryx2's tunnel's.
fn program_args(
    program: &Path,
    config: &Path,
    listeners: Vec<String>,
    notify: Vec<String>,
) -> Vec<String> {
    let mut args = vec![
        "--zenoh-config".to_owned(),
        config.to_string_lossy().into_owned(),
        "--allow".to_owned(),
        "teleop/*".to_owned(),
    ];
    if program
        .file_name()
        .is_some_and(|n| n == IOX2_TUNNEL_PROGRAM)
    {
        args.extend([
            "--reactive".to_owned(),
            "--poll".to_owned(),
            POLL_MS.to_string(),
        ]);
    } else {
        args.extend(["--discover-ms".to_owned(), DISCOVER_MS.to_string()]);
        for n in notify {
            args.extend(["--notify".to_owned(), n]);
        }
    }
    for l in listeners {
        args.extend(["--listener".to_owned(), l]);
    }
    args
}

/// The event services of the notifying services that a role `from` plays
/// publishes for a role `to` plays.
fn crossing_events(from: impl Fn(Role) -> bool, to: impl Fn(Role) -> bool) -> Vec<String> {
    ServiceId::ALL
        .iter()
        .map(|s| s.spec())
        .filter(|spec| spec.notifies)
        .filter(|spec| {
            (from(spec.publisher) || spec.co_publishers.iter().any(|&r| from(r)))
                && spec.subscribers.iter().any(|sub| to(sub.role))
        })
        .map(|spec| services::event_of(spec.name))
        .collect()
}

/// Whether `role` plays on the other host: a stage of the group, or a
/// role outside the stages (the tools, the console's page).
fn elsewhere(profile: &Profile) -> impl Fn(Role) -> bool {
    let roles = profile.group_options().roles();
    move |r: Role| !profile.link.plays_here(r) && (roles.contains(&r) || !r.is_stage())
}

/// The event services whose notifications must wake the tunnel: those of
/// the services a role here publishes (and notifies) for a role on the
/// other host.
pub fn wake_listeners(profile: &Profile) -> Vec<String> {
    crossing_events(|r| profile.link.plays_here(r), elsewhere(profile))
}

/// The event services the link notifies after the other host's samples
/// arrived: those of the services a role there publishes (and notifies)
/// for a role here, so a stage woken finds its sample.
pub fn notify_after_crossing(profile: &Profile) -> Vec<String> {
    crossing_events(elsewhere(profile), |r| profile.link.plays_here(r))
}

impl LinkTunnel {
    /// Writes the zenoh configuration into `run_dir` and starts the tunnel
    /// there, its output in `run_dir/logs/link-tunnel.log`.
    pub fn start(profile: &Profile, run_dir: &Path) -> Result<Self> {
        let Some(program) = find_program(&profile.link.tunnel) else {
            bail!(
                "the link tunnel {:?} (link.tunnel) was not found on PATH or in ~/.cargo/bin; install it with \
                 `cargo install --locked --path services/link` (tests/run.sh does), or name iceoryx2's own \
                 ({IOX2_TUNNEL_PROGRAM}: `cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0 --locked`)",
                profile.link.tunnel
            );
        };
        let tls = match &profile.link.certificates {
            Some(dir) => Some(HostCertificates::of(dir, profile.link.side)?),
            None => None,
        };
        let link_dir = run_dir.join("link");
        std::fs::create_dir_all(&link_dir)
            .with_context(|| format!("creating {}", link_dir.display()))?;
        let config = link_dir.join("zenoh.json5");
        std::fs::write(&config, zenoh_config(profile, tls.as_ref())?)
            .with_context(|| format!("writing {}", config.display()))?;
        let logs = run_dir.join("logs");
        std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
        let log = logs.join("link-tunnel.log");
        // Appended: a restarted tunnel's lines follow its predecessor's.
        let out = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .with_context(|| format!("opening {}", log.display()))?;
        let err = out.try_clone().context("duplicating the tunnel's log")?;
        let mut command = Command::new(&program);
        command
            .current_dir(run_dir)
            .args(program_args(
                &program,
                &config,
                wake_listeners(profile),
                notify_after_crossing(profile),
            ))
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
        let main = zenoh_config(&linked(LinkSide::Main), None).expect("config");
        assert!(main.contains("listen: { endpoints: [\"tcp/10.77.0.1:7447\"] }"));
        assert!(main.contains("connect: { endpoints: [] }"));
        assert!(!main.contains("tls"), "{main}");
        let remote = zenoh_config(&linked(LinkSide::Remote), None).expect("config");
        assert!(remote.contains("connect: { endpoints: [\"tcp/10.77.0.1:7447\"] }"));
        assert!(remote.contains("multicast: { enabled: false }"));
    }

    #[test]
    fn with_certificates_each_host_accepts_only_what_the_other_hosts_roles_publish() {
        let dir = tempfile::tempdir().expect("dir");
        crate::link_certs::generate(dir.path(), &["10.77.0.1".to_owned()]).expect("certs");
        let mut main = linked(LinkSide::Main);
        main.link.certificates = Some(dir.path().to_owned());
        let files = HostCertificates::of(dir.path(), LinkSide::Main).expect("files");
        let text = zenoh_config(&main, Some(&files)).expect("config");
        assert!(
            text.contains("enable_mtls: true") && text.contains("main.key"),
            "{text}"
        );
        assert!(
            text.contains("cert_common_names: [\"teleop-link-remote\"]"),
            "{text}"
        );
        // The main host takes the driver's observations from the robot's
        // host, never commands or ticks.
        let accepted = accepted_from_other_host(&main);
        assert!(accepted.contains(&services::OBSERVATION), "{accepted:?}");
        assert!(!accepted.contains(&services::COMMAND) && !accepted.contains(&services::TICK));
        let key = |name| {
            teleop_runtime::ipc::link_keys::channel_keys(name, &services::event_of(name))
                .expect("keys")
        };
        let [observation, _] = key(services::OBSERVATION);
        let [command, _] = key(services::COMMAND);
        assert!(
            text.contains(&observation) && !text.contains(&command),
            "{text}"
        );
        // And the robot's host the other way round.
        let mut robot = linked(LinkSide::Remote);
        robot.link.certificates = Some(dir.path().to_owned());
        let accepted = accepted_from_other_host(&robot);
        assert!(
            accepted.contains(&services::COMMAND) && !accepted.contains(&services::OBSERVATION)
        );
    }

    #[test]
    fn each_program_gets_its_own_arguments() {
        let config = Path::new("link/zenoh.json5");
        let ours = program_args(
            Path::new("teleop-link"),
            config,
            vec!["teleop/tick/event".to_owned()],
            vec!["teleop/observation/event".to_owned()],
        );
        assert!(
            ours.contains(&"--discover-ms".to_owned()) && !ours.contains(&"--reactive".to_owned())
        );
        assert!(ours.ends_with(&["--listener".to_owned(), "teleop/tick/event".to_owned()]));
        let theirs = program_args(
            Path::new("/x/iox2-link-tunnel-zenoh"),
            config,
            Vec::new(),
            vec!["teleop/observation/event".to_owned()],
        );
        assert!(!theirs.contains(&"--notify".to_owned()));
        assert!(theirs.contains(&"--reactive".to_owned()) && theirs.contains(&"--poll".to_owned()));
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
        // And after a crossing, the link wakes what crossed to here.
        let woken = notify_after_crossing(&linked(LinkSide::Remote));
        assert!(woken.contains(&services::event_of(services::TICK)));
        assert!(woken.contains(&services::event_of(services::COMMAND)));
        assert!(!woken.contains(&services::event_of(services::OBSERVATION)));
    }

    #[test]
    fn a_missing_tunnel_is_an_error_that_says_how_to_install_it() {
        let mut p = linked(LinkSide::Main);
        p.link.tunnel = PathBuf::from("/nonexistent/iox2-link-tunnel-zenoh");
        let dir = tempfile::tempdir().expect("temporary directory");
        let e = LinkTunnel::start(&p, dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("cargo install --locked --path services/link"),
            "{e}"
        );
    }
}
