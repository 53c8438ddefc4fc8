//! The console process: the group side reads what it shows and sends the
//! controls the pages ask for; the web side runs on its own thread. The
//! console is outside the loop: it only polls what the group publishes,
//! so nothing waits for it and its death disturbs nothing.

use std::path::Path;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use shared_types::graph::Process;
use shared_types::{
    Command, ControlUpdate, DeviceSample, EpisodeEvent, GroupStatus, HumanAction, Observation,
    RunControl, ScenePoses, SceneShapes, monotonic_ns,
};
use teleop_runtime::ipc::stop_requested;
use teleop_runtime::{IpcContext, Outbox};
use tokio::sync::watch;

use teleop_console::auth::{Login, SECRET_FILE, Secret};
use teleop_console::controls::Control;
use teleop_console::server::{Shared, serve};
use teleop_console::settings::ConsoleSettings;
use teleop_console::tls;
use teleop_console::view::ConsoleView;

/// How often the group side reads what arrived at most (a few ms of a
/// 1 kHz loop fit the console's buffers); a page's control wakes it at once.
const POLL: Duration = Duration::from_millis(4);

/// Where the console's controls go.
struct ControlOutboxes {
    gamma: Outbox<ControlUpdate>,
    devices: Outbox<DeviceSample>,
    run: Outbox<RunControl>,
}

/// Sends control `c` from a page to the group.
fn apply(c: Control, out: &ControlOutboxes, shared: &Shared) -> Result<()> {
    let applied = || {
        shared
            .view
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .control_applied();
    };
    match c {
        Control::SetGamma(gamma) => {
            out.gamma.send(&ControlUpdate {
                sequence: monotonic_ns(),
                gamma,
                _reserved: 0,
            })?;
            tracing::info!(gamma, "gamma set from the console");
            applied();
        }
        Control::Run(action) => {
            out.run.send(&RunControl {
                sequence: monotonic_ns(),
                action: action as u32,
                _reserved: 0,
            })?;
            tracing::info!(action = action.name(), "run control from the console");
            applied();
        }
        // The operator's bridge checks the values and counts.
        Control::Device(sample) => out.devices.publish(&sample)?,
    }
    Ok(())
}

/// The login of `settings`: the secret of `console.secret-file`, else the
/// one the launcher left in the run directory.
fn login(settings: &ConsoleSettings, run_dir: Option<&Path>) -> Result<Option<Login>> {
    if !settings.login {
        return Ok(None);
    }
    let path = match (&settings.secret_file, run_dir) {
        (Some(file), _) => file.clone(),
        (None, Some(dir)) => dir.join(SECRET_FILE),
        (None, None) => anyhow::bail!(
            "console.login needs a secret: start the console with `teleop run` (it makes one per run) or set console.secret-file"
        ),
    };
    Ok(Some(Login::new(Secret::read(&path)?)))
}

/// Runs the console until SIGINT/SIGTERM: binds `settings.bind` first (a
/// clear error when it cannot), then serves the page and polls the group.
/// With `console.login`, the secret is read from `console.secret-file` or
/// `run_dir`'s `console-secret`.
pub fn run(ctx: &IpcContext, settings: &ConsoleSettings, run_dir: Option<&Path>) -> Result<()> {
    let address = settings.address()?;
    let login = login(settings, run_dir)?;
    let tls = match settings.certificate()? {
        Some(source) => Some(tls::server_config(&source, address)?),
        None => None,
    };
    let listener = std::net::TcpListener::bind(address).with_context(|| {
        format!(
            "the console cannot listen on {address} (another console running? set console.bind)"
        )
    })?;
    let me = Process::Console.role();
    let shapes = ctx.subscribe::<SceneShapes>(me)?;
    let poses = ctx.subscribe::<ScenePoses>(me)?;
    let status = ctx.subscribe::<GroupStatus>(me)?;
    let human = ctx.subscribe::<HumanAction>(me)?;
    let commands = ctx.subscribe::<Command>(me)?;
    let episodes = ctx.subscribe::<EpisodeEvent>(me)?;
    let observations = ctx.subscribe::<Observation>(me)?;
    let outboxes = ControlOutboxes {
        gamma: ctx.publish::<ControlUpdate>(me)?,
        devices: ctx.publish::<DeviceSample>(me)?,
        run: ctx.publish::<RunControl>(me)?,
    };

    let (controls_tx, controls_rx) = mpsc::channel::<Control>();
    let (stop_tx, stop_rx) = watch::channel(false);
    let shared = Arc::new(Shared {
        view: Mutex::new(ConsoleView::new()),
        controls: Mutex::new(controls_tx),
        frame_period: Duration::from_secs_f64(1.0 / settings.frame_rate_hz),
        stop: stop_rx,
        login,
        tls: tls.is_some(),
    });
    let scheme = if tls.is_some() { "https" } else { "http" };
    let web = {
        let shared = Arc::clone(&shared);
        std::thread::Builder::new()
            .name("console-web".to_owned())
            .spawn(move || serve(listener, shared, tls))
            .context("starting the console's web thread")?
    };
    tracing::info!(
        url = %format!("{scheme}://{address}/"),
        login = settings.login,
        "console serving"
    );

    while !stop_requested() && !web.is_finished() {
        {
            let mut view = shared.view.lock().unwrap_or_else(|e| e.into_inner());
            shapes.for_each(|s| view.on_shapes(s))?;
            if let Some(p) = poses.latest()? {
                view.on_poses(&p);
            }
            if let Some(s) = status.latest()? {
                view.on_status(&s);
            }
            human.for_each(|h| view.on_human_action(h))?;
            let now = monotonic_ns();
            commands.for_each(|c| view.on_command(c, now))?;
            episodes.for_each(|e| view.on_episode_event(e))?;
            if let Some(o) = observations.latest()? {
                view.on_observation(&o);
            }
        }
        // Controls go out as soon as they come: the wait for the next read
        // of the group is a wait on the pages' controls.
        let mut arrived: Vec<Control> = controls_rx.try_iter().collect();
        match controls_rx.recv_timeout(POLL) {
            Ok(c) => arrived.push(c),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            // Every sender is gone: the web side ended.
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        for c in arrived {
            apply(c, &outboxes, &shared)?;
        }
    }
    let _ = stop_tx.send(true);
    if let Some(login) = &shared.login {
        let r = login.refusals();
        tracing::info!(
            wrong_secret = r.wrong_secret,
            slowed = r.slowed,
            no_session = r.no_session,
            "console login refused"
        );
    }
    match web.join() {
        Ok(result) => result.context("the console's web server failed"),
        Err(_) => anyhow::bail!("the console's web thread panicked"),
    }
}
