//! The operator process with a person at the controls: woken by each
//! observation, it first takes every device sample that arrived (the
//! console's, and the UDP datagrams of external trackers), then answers
//! with the bridge's input for the tick.

use std::net::{SocketAddr, UdpSocket};

use anyhow::{Context, Result};
use shared_types::graph::Role;
use shared_types::{DeviceSample, Observation, OperatorInput, Stage, monotonic_ns};
use teleop_runtime::Inbox;
use teleop_runtime::ipc::{IpcContext, ServiceWaitSet, Spinner, new_waitset};
use teleop_runtime::{Throttle, warn_throttled};

use teleop_operator::device::DeviceBridge;
use teleop_operator::device::wire::{self, MAX_DEVICE_MESSAGE};

/// Waits for the next observations (their event wakes the bridge), and
/// marks the tick's pace when some came; `None` once the process is to
/// stop.
fn next_observations(
    spinner: &mut Spinner,
    waitset: &ServiceWaitSet,
    observations: &Inbox<Observation>,
) -> Result<Option<Vec<Observation>>> {
    if !spinner.wait(waitset, || observations.has_pending())? {
        return Ok(None);
    }
    observations.drain_events();
    let mut pending = Vec::new();
    observations.for_each(|o| pending.push(*o))?;
    if !pending.is_empty() {
        spinner.paced();
    }
    Ok(Some(pending))
}

/// The device id of an external tracker: one per sending address.
fn udp_device(from: SocketAddr) -> u32 {
    // Console devices count from 1; trackers from 2^31.
    let port = u32::from(from.port());
    0x8000_0000 | port
}

/// Runs `bridge` until SIGINT/SIGTERM, taking datagrams on `udp` when set.
pub fn run_device(
    ctx: &IpcContext,
    mut bridge: DeviceBridge,
    udp: Option<SocketAddr>,
) -> Result<()> {
    let observations = ctx.subscribe::<Observation>(Role::Operator)?;
    let samples = ctx.subscribe::<DeviceSample>(Role::Operator)?;
    let inputs = ctx.publish::<OperatorInput>(Role::Operator)?;
    let socket = match udp {
        Some(address) => {
            let s = UdpSocket::bind(address).with_context(|| {
                format!("the device bridge cannot listen on UDP {address} (set operator.device-udp, \"\" for none)")
            })?;
            s.set_nonblocking(true)
                .context("making the UDP socket non-blocking")?;
            tracing::info!(%address, "device bridge takes tracker datagrams");
            Some(s)
        }
        None => None,
    };
    let waitset = new_waitset().context("creating the operator's WaitSet")?;
    let _guard = waitset
        .attach_notification(observations.listener())
        .context("attaching observations")?;
    let mut dropped_warning = Throttle::per_second();
    let mut held_warning = Throttle::per_second();
    let mut udp_sequence = 0u64;
    let mut buf = vec![0u8; MAX_DEVICE_MESSAGE + 1];
    let mut spinner = ctx.spinner();
    loop {
        let Some(pending) = next_observations(&mut spinner, &waitset, &observations)? else {
            break;
        };
        if pending.is_empty() {
            continue;
        }
        let now = monotonic_ns();
        samples.for_each(|s| {
            if let Err(why) = bridge.on_sample(s, now) {
                warn_throttled!(dropped_warning, device = s.device, reason = ?why, "device sample dropped");
            }
        })?;
        while let Some(s) = &socket {
            let (n, from) = match s.recv_from(&mut buf) {
                Ok(got) => got,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) => {
                    warn_throttled!(dropped_warning, error = %e, "UDP receive failed");
                    break;
                }
            };
            udp_sequence += 1;
            let parsed = std::str::from_utf8(&buf[..n])
                .map_err(|e| wire::WireError::Malformed(e.to_string()))
                .and_then(|text| wire::parse(text, udp_device(from), udp_sequence, now));
            match parsed {
                Ok(sample) => {
                    if let Err(why) = bridge.on_sample(&sample, now) {
                        warn_throttled!(dropped_warning, %from, reason = ?why, "tracker sample dropped");
                    }
                }
                Err(e) => {
                    bridge.count_malformed();
                    warn_throttled!(dropped_warning, %from, error = %e, "tracker datagram dropped");
                }
            }
        }
        for obs in pending {
            let mut input = bridge.on_observation(&obs, monotonic_ns());
            if input.valid == 0 {
                warn_throttled!(
                    held_warning,
                    tick = obs.tick,
                    held = bridge.counters().held_ticks,
                    "no device drives: the robot holds"
                );
            }
            input.stamps.mark_now(Stage::OperatorInput);
            inputs.send(&input)?;
        }
    }
    let c = bridge.counters();
    let mean_age_ms = if c.used > 0 {
        c.age_sum_ns as f64 / c.used as f64 / 1e6
    } else {
        0.0
    };
    tracing::info!(
        accepted = c.accepted,
        dropped = ?c.dropped,
        held_ticks = c.held_ticks,
        used = c.used,
        mean_age_ms,
        max_age_ms = c.age_max_ns as f64 / 1e6,
        "operator (device bridge) stopped"
    );
    Ok(())
}
