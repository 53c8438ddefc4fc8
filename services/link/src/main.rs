//! `teleop-link`: carries a group's services between two hosts over zenoh,
//! with iceoryx2's link tunnel (the `iceoryx2-link-tunnel` crates).
//!
//! iceoryx2's own command line (`iox2-link-tunnel-zenoh` 0.10) runs a whole
//! discovery cycle, listing and parsing every local service's static
//! configuration, on each wake-up before it moves a sample: about 18 ms
//! per crossing with a group's 36 services. Here a wake-up (a stage's
//! notification, or the other host's data) only moves what is pending;
//! discovery, which opens and closes bridges as services come and go, runs
//! on its own interval. The launcher starts one per host (`[link]`), in the
//! run's directory, so it reads the run's `config/iceoryx2.toml`.

mod refusals;

use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_backend::{AllowList, WakeService};
use iceoryx2_link_tunnel::Tunnel;

/// The command line.
#[derive(Debug, Parser)]
#[command(
    version,
    about = "The two-host link of a teleop group: iceoryx2 services over zenoh, a sample moved on every wake-up, discovery on an interval."
)]
struct Cli {
    /// The zenoh configuration (JSON5): endpoints, TLS, access control.
    #[arg(long, value_name = "PATH")]
    zenoh_config: String,
    /// Bridge the services whose names match this pattern (`*`, `?`);
    /// repeatable; none: every service.
    #[arg(long, value_name = "PATTERN")]
    allow: Vec<String>,
    /// Also wake on this iceoryx2 event service (a crossing service's own
    /// notifications); repeatable.
    #[arg(long, value_name = "EVENT_SERVICE")]
    listener: Vec<String>,
    /// Notify this iceoryx2 event service after each round the other host's
    /// data started (a service that crosses to here): the link delivers a
    /// sample and its notification on separate bridges, and a stage woken
    /// by the notification before its sample arrived would sleep on with
    /// the sample in its inbox. Repeatable.
    #[arg(long, value_name = "EVENT_SERVICE")]
    notify: Vec<String>,
    /// How often discovery runs (ms): how soon a service that appears on
    /// either host is bridged.
    #[arg(long, value_name = "MS", default_value_t = 100)]
    discover_ms: u64,
    /// Also move what is pending this often (ms; 0: only on wake-ups and
    /// discovery): a bound on how long a sample waits when its wake-up
    /// was missed, which otherwise is until the next discovery.
    #[arg(long, value_name = "MS", default_value_t = 10)]
    poll_ms: u64,
}

type ZenohLink = Link<ipc::Service, Tunnel<ZenohCarrier>>;

/// What this link refused, for its last line.
static REFUSALS: refusals::Refusals = refusals::Refusals {
    connections: std::sync::atomic::AtomicU64::new(0),
    samples: std::sync::atomic::AtomicU64::new(0),
    said: std::sync::Mutex::new(None),
};

fn main() -> Result<()> {
    let cli = Cli::parse();
    {
        use tracing_subscriber::layer::SubscriberExt as _;
        let subscriber = tracing_subscriber::registry().with(refusals::Counting(&REFUSALS));
        tracing::subscriber::set_global_default(subscriber)
            .context("installing the counter of refusals")?;
    }
    anyhow::ensure!(
        (1..=60_000).contains(&cli.discover_ms),
        "--discover-ms must be in 1..=60000 ms, not {}",
        cli.discover_ms
    );
    anyhow::ensure!(
        cli.poll_ms <= 60_000,
        "--poll-ms must be in 0..=60000 ms, not {}",
        cli.poll_ms
    );
    let iceoryx = iceoryx2::config::Config::global_config();
    let zenoh_config = zenoh::Config::from_file(&cli.zenoh_config)
        .map_err(anyhow::Error::from_boxed)
        .with_context(|| format!("reading the zenoh configuration {}", cli.zenoh_config))?;
    let node = NodeBuilder::new()
        .config(iceoryx)
        .create::<ipc::Service>()
        .context("creating the link's iceoryx2 node")?;
    let carrier = ZenohCarrier::create(zenoh_config)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .context("opening the zenoh session")?;
    let mut link: ZenohLink = Link::new(node, Tunnel::new(carrier, iceoryx));
    if !cli.allow.is_empty() {
        let allow = AllowList::new(&cli.allow);
        link = link.with_filter(move |name: &ServiceName| allow.admits(name.as_str()));
    }
    let remote = link
        .listener()
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .context("listening for the other host's data")?;
    let locals = open_listeners(link.node(), &cli.listener)?;
    let notifiers = open_notifiers(link.node(), &cli.notify)?;
    run(
        &mut link,
        &remote,
        &locals,
        &notifiers,
        Duration::from_millis(cli.discover_ms),
        (cli.poll_ms > 0).then(|| Duration::from_millis(cli.poll_ms)),
    )
}

/// The event service named `name`, opened or created with its defaults.
fn event_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    let service_name = ServiceName::new(name)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .with_context(|| format!("{name:?} is not a service name"))?;
    node.service_builder(&service_name)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .with_context(|| format!("opening the event service {name:?}"))
}

/// A notifier on each event service named on the command line.
fn open_notifiers(
    node: &Node<ipc::Service>,
    names: &[String],
) -> Result<Vec<iceoryx2::port::notifier::Notifier<ipc::Service>>> {
    names
        .iter()
        .map(|name| {
            event_service(node, name)?
                .notifier_builder()
                .create()
                .map_err(|e| anyhow::anyhow!("{e:?}"))
                .with_context(|| format!("a notifier on {name:?}"))
        })
        .collect()
}

/// The event services named on the command line, each with a listener.
fn open_listeners(
    node: &Node<ipc::Service>,
    names: &[String],
) -> Result<Vec<Listener<ipc::Service>>> {
    names
        .iter()
        .map(|name| {
            event_service(node, name)?
                .listener_builder()
                .create()
                .map_err(|e| anyhow::anyhow!("{e:?}"))
                .with_context(|| format!("a listener on {name:?}"))
        })
        .collect()
}

/// Until SIGINT/SIGTERM: every wake-up, and every `poll` when given,
/// moves what is pending; discovery runs at `discover` and first of all.
fn run(
    link: &mut ZenohLink,
    remote: &Listener<WakeService>,
    locals: &[Listener<ipc::Service>],
    notifiers: &[iceoryx2::port::notifier::Notifier<ipc::Service>],
    discover: Duration,
    poll: Option<Duration>,
) -> Result<()> {
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .context("creating the link's wait set")?;
    let interval = waitset
        .attach_interval(discover)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .context("attaching the discovery interval")?;
    let polling = poll
        .map(|p| {
            waitset
                .attach_interval(p)
                .map_err(|e| anyhow::anyhow!("{e:?}"))
                .context("attaching the poll interval")
        })
        .transpose()?;
    let from_remote = waitset
        .attach_notification(remote)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .context("attaching the other host's wake-ups")?;
    let mut wakes = Vec::new();
    for l in locals {
        wakes.push(
            waitset
                .attach_notification(l)
                .map_err(|e| anyhow::anyhow!("{e:?}"))
                .context("attaching a --listener")?,
        );
    }
    eprintln!(
        "teleop-link: started, discovery every {} ms, {}, {} local wake-up service(s), {} to notify",
        discover.as_millis(),
        poll.map_or("no polling".to_owned(), |p| format!(
            "polled every {} ms",
            p.as_millis()
        )),
        locals.len(),
        notifiers.len()
    );
    let mut polls = 0u64;
    spin(link, true);
    waitset
        .wait_and_process(|id| {
            // Consume the wake-ups, so the next one is a new one; the other
            // host's, whichever attachment woke this round, say that its
            // data is moved in this round (a poll round that consumed it
            // must notify too, or the stage sleeps on until its own poll).
            let mut remote_data = id.has_event_from(&from_remote);
            let _ = remote.try_wait(|_| remote_data = true);
            for l in locals {
                let _ = l.try_wait(|_| {});
            }
            spin(link, id.has_event_from(&interval));
            if polling.as_ref().is_some_and(|p| id.has_event_from(p)) {
                polls += 1;
            }
            if remote_data {
                // Now that the samples are in the inboxes, wake their stages.
                for n in notifiers {
                    let _ = n.notify();
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .context("the link's wait set failed")?;
    drop(wakes);
    drop(from_remote);
    drop(polling);
    eprintln!(
        "teleop-link: stopped; refused connections={} samples={}; {polls} polls; cpu {}",
        REFUSALS.connections.load(Ordering::Relaxed),
        REFUSALS.samples.load(Ordering::Relaxed),
        cpu_seconds().map_or("unknown".to_owned(), |s| format!("{s:.2} s"))
    );
    Ok(())
}

/// One round: discovery when `discover`, then every pending sample and
/// notification in both directions.
fn spin(link: &mut ZenohLink, discover: bool) {
    if discover && let Err(e) = link.discover() {
        eprintln!("teleop-link: discovery failed: {e:?}");
    }
    if let Err(e) = link.propagate() {
        eprintln!("teleop-link: propagation failed: {e:?}");
    }
}

/// This process's user + system CPU time (s), from `/proc/self/stat`
/// (clock ticks of 1/100 s, the kernel's USER_HZ on Linux).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (which may hold spaces), from the
    // state (field 3): utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i - 3)?.parse::<u64>().ok();
    Some((ticks(14)? + ticks(15)?) as f64 / 100.0)
}
