//! One IPC hop between two real processes: the project's typed message path
//! (an `Observation`, 672 bytes, through `Outbox`/`Inbox` and a WaitSet, as
//! every service does it) next to a raw iceoryx2 event ping-pong
//! (notifier -> blocking listener), measured in the same run in
//! interleaved blocks, with the ratio of medians printed.
//!
//! `teleop-bench-ipc [--round-trips N] [--blocks B]`
//!
//! Controls printed beside them: the raw ping-pong through a WaitSet, the
//! typed path with a blocking listener, and the raw ping-pong with 10 us of
//! work per leg (on VMs whose idle governor polls briefly before halting, a
//! leg longer than that window pays a halted-vCPU wake-up).
//!
//! One hop is half a round trip. The echo peer is this same binary,
//! started with `--echo typed|raw PREFIX`.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use iceoryx2::prelude::*;
use shared_types::{Observation, Stage, monotonic_ns};
use teleop_benches::{histogram, percentiles_us};
use teleop_runtime::ipc::{
    HopEcho, HopProbe, IpcContext, ServiceWaitSet, new_waitset, remove_run_resources, run_config,
    wait_for_events,
};

const RAW_PING: &str = "bench/raw_ping";
const RAW_PONG: &str = "bench/raw_pong";

fn raw_event(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    node.service_builder(&ServiceName::new(name).map_err(|e| anyhow::anyhow!("{e:?}"))?)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("opening event {name}: {e:?}"))
}

fn raw_node(prefix: &str, name: &str) -> Result<Node<ipc::Service>> {
    let config = run_config(prefix)?;
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| anyhow::anyhow!("{e:?}"))?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("creating node: {e:?}"))
}

/// Waits for the next ping: through a WaitSet (as the services do) or by
/// blocking on the listener itself. False when asked to stop.
fn await_ping(
    waitset: Option<&ServiceWaitSet>,
    listener: &iceoryx2::port::listener::Listener<ipc::Service>,
    node: &Node<ipc::Service>,
) -> Result<bool> {
    match waitset {
        Some(ws) => Ok(wait_for_events(ws, None)?),
        None => {
            if listener
                .timed_wait(|_| {}, Duration::from_millis(100))
                .is_err()
            {
                // Interrupted by the stop signal.
                return Ok(false);
            }
            // Checked after the wait returns, never before a reply is sent.
            Ok(node.wait(Duration::ZERO).is_ok())
        }
    }
}

/// The typed echo peer: answers every ping with the same message.
fn echo_typed(prefix: &str, use_waitset: bool) -> Result<()> {
    let ctx = IpcContext::new("echo", prefix)?;
    let HopEcho { ping, pong } = ctx.hop_echo()?;
    let waitset = new_waitset()?;
    let _g = waitset
        .attach_notification(ping.listener())
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    loop {
        let mut replied = false;
        while let Some(mut msg) = ping.receive()? {
            msg.stamps.mark_now(Stage::Observation);
            pong.send(&msg)?;
            replied = true;
        }
        if !replied && !await_ping(use_waitset.then_some(&waitset), ping.listener(), ctx.node())? {
            return Ok(());
        }
        ping.drain_events();
    }
}

/// The raw echo peer: answers every notification with one, after
/// `work_ns` of busy work (the control for the idle-state cliff).
fn echo_raw(prefix: &str, use_waitset: bool, work_ns: u64) -> Result<()> {
    let node = raw_node(prefix, "echo")?;
    let listener = raw_event(&node, RAW_PING)?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let notifier = raw_event(&node, RAW_PONG)?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let waitset = new_waitset()?;
    let _g = waitset
        .attach_notification(&listener)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    loop {
        let mut n = 0;
        if use_waitset {
            if !wait_for_events(&waitset, None)? {
                return Ok(());
            }
            let _ = listener.try_wait(|_| n += 1);
        } else {
            if listener
                .timed_wait(|_| n += 1, Duration::from_millis(100))
                .is_err()
            {
                // Interrupted by the stop signal.
                return Ok(());
            }
        }
        let t = monotonic_ns();
        while n > 0 && monotonic_ns() - t < work_ns {
            core::hint::spin_loop();
        }
        for _ in 0..n {
            notifier.notify().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        }
        if !use_waitset && node.wait(Duration::ZERO).is_err() {
            return Ok(());
        }
    }
}

/// The echo peer: answers every ping until terminated.
fn echo(mode: &str, prefix: &str, work_ns: u64) -> Result<()> {
    match mode {
        "typed" => echo_typed(prefix, true),
        "typed-listener" => echo_typed(prefix, false),
        "raw-waitset" => echo_raw(prefix, true, work_ns),
        "raw" => echo_raw(prefix, false, work_ns),
        other => bail!("unknown echo mode {other:?}"),
    }
}

fn spawn_echo(mode: &str, prefix: &str, work_ns: u64) -> Result<Child> {
    let exe = std::env::current_exe().context("locating the bench executable")?;
    Command::new(exe)
        .args(["--echo", mode, prefix, &work_ns.to_string()])
        .stdin(Stdio::null())
        .spawn()
        .context("starting the echo peer")
}

/// Stops the echo peer with SIGTERM (so it removes its iceoryx2 node) and
/// reaps it.
fn stop(mut child: Child) {
    // SAFETY: signalling our own, not yet reaped child by pid.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let _ = child.wait();
}

fn typed_block(
    prefix: &str,
    n: usize,
    hist: &mut hdrhistogram::Histogram<u64>,
    waitset_mode: bool,
) -> Result<()> {
    let ctx = IpcContext::new("bench", prefix)?;
    let HopProbe { ping, pong } = ctx.hop_probe()?;
    let child = spawn_echo(
        if waitset_mode {
            "typed"
        } else {
            "typed-listener"
        },
        prefix,
        0,
    )?;
    while ping.subscribers() == 0 || pong.publishers() == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    let waitset = new_waitset()?;
    let _g = waitset
        .attach_notification(pong.listener())
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut msg = Observation::default();
    msg.set_values(&[0.5; 27]);
    for i in 0..(n + n / 10) {
        msg.tick = i as u64;
        let t0 = monotonic_ns();
        msg.stamps.mark(Stage::Tick, t0);
        ping.send(&msg)?;
        let mut got = false;
        while !got {
            if waitset_mode {
                wait_for_events(&waitset, Some(Duration::from_secs(1)))?;
                pong.drain_events();
            } else {
                pong.listener()
                    .timed_wait(|_| {}, Duration::from_secs(1))
                    .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            }
            while let Some(reply) = pong.receive()? {
                got |= reply.tick == i as u64;
            }
        }
        let rtt = monotonic_ns() - t0;
        if i >= n / 10 {
            hist.saturating_record(rtt / 2);
        }
    }
    stop(child);
    Ok(())
}

fn raw_block(
    prefix: &str,
    n: usize,
    hist: &mut hdrhistogram::Histogram<u64>,
    waitset_mode: bool,
    work_ns: u64,
) -> Result<()> {
    let node = raw_node(prefix, "bench")?;
    let ping_service = raw_event(&node, RAW_PING)?;
    let notifier = ping_service
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let listener = raw_event(&node, RAW_PONG)?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let child = spawn_echo(
        if waitset_mode { "raw-waitset" } else { "raw" },
        prefix,
        work_ns,
    )?;
    let waitset = new_waitset()?;
    let _g = waitset
        .attach_notification(&listener)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    while ping_service.dynamic_config().number_of_listeners() == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(20));
    for i in 0..(n + n / 10) {
        let t0 = monotonic_ns();
        notifier.notify().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let mut got = 0;
        while got == 0 {
            if waitset_mode {
                wait_for_events(&waitset, Some(Duration::from_secs(1)))?;
                let _ = listener.try_wait(|_| got += 1);
            } else {
                listener
                    .timed_wait(|_| got += 1, Duration::from_secs(1))
                    .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            }
        }
        let rtt = monotonic_ns() - t0;
        if i >= n / 10 {
            hist.saturating_record(rtt / 2);
        }
    }
    stop(child);
    Ok(())
}

/// One IPC hop between two real processes, the typed path against raw
/// iceoryx2 events.
#[derive(Debug, clap::Parser)]
#[command(name = "teleop-bench-ipc", version)]
struct Cli {
    /// Round trips in all, over the blocks.
    #[arg(long, value_name = "N", default_value_t = 20_000)]
    round_trips: usize,
    /// Interleaved blocks of each kind.
    #[arg(long, value_name = "B", default_value_t = 5)]
    blocks: usize,
    /// Internal: be the echo peer (MODE PREFIX [WORK_NS]).
    #[arg(long, hide = true, num_args = 2..=3, value_names = ["MODE", "PREFIX", "WORK_NS"])]
    echo: Vec<String>,
}

fn main() -> std::process::ExitCode {
    use clap::Parser as _;
    teleop_runtime::cli::exit_code(run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    if let [mode, prefix, rest @ ..] = cli.echo.as_slice() {
        let work_ns = rest.first().and_then(|w| w.parse().ok()).unwrap_or(0);
        return echo(mode, prefix, work_ns);
    }
    let (round_trips, blocks) = (cli.round_trips, cli.blocks);
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let per_block = (round_trips / blocks.max(1)).max(100);
    let mut typed = histogram();
    let mut raw = histogram();
    let mut typed_listener = histogram();
    let mut raw_waitset = histogram();
    let mut raw_work = histogram();
    for b in 0..blocks {
        let prefix = format!("tlpbench{}_{b}_", std::process::id());
        raw_block(&format!("{prefix}r"), per_block, &mut raw, false, 0)?;
        typed_block(&format!("{prefix}t"), per_block, &mut typed, true)?;
        raw_block(&format!("{prefix}rw"), per_block, &mut raw_waitset, true, 0)?;
        typed_block(
            &format!("{prefix}tl"),
            per_block,
            &mut typed_listener,
            false,
        )?;
        raw_block(
            &format!("{prefix}rk"),
            per_block,
            &mut raw_work,
            false,
            10_000,
        )?;
        for p in ["r", "t", "rw", "tl", "rk"] {
            let _ = remove_run_resources(&format!("{prefix}{p}"));
        }
    }
    println!(
        "one IPC hop between two processes (half a round trip), {} round trips each, {blocks} interleaved blocks",
        per_block * blocks
    );
    println!(
        "  raw iceoryx2 event ping-pong        {}",
        percentiles_us(&raw)
    );
    println!(
        "  typed Observation (672 B) + WaitSet {}",
        percentiles_us(&typed)
    );
    println!("controls:");
    println!(
        "  raw event + WaitSet                 {}",
        percentiles_us(&raw_waitset)
    );
    println!(
        "  typed + blocking listener           {}",
        percentiles_us(&typed_listener)
    );
    println!(
        "  raw event + 10 us work per leg      {}",
        percentiles_us(&raw_work)
    );
    let ratio = typed.value_at_quantile(0.5) as f64 / raw.value_at_quantile(0.5) as f64;
    println!("  ratio of medians typed / raw: {ratio:.2} (budget <= 1.3, goal <= 1.1)");
    println!(
        "  note: a leg that takes longer than the guest's idle-poll window wakes a halted vCPU; compare\n  the typed path with the raw + work control, not only with the bare raw ping-pong (README)."
    );
    Ok(())
}
