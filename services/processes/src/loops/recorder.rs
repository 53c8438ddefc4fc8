//! The recorder process: drains every service of the graph on each wake,
//! hands finished episodes to a writer thread (disk I/O never stalls the
//! draining), and publishes its progress.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::thread;

use anyhow::{Context, Result};
use crossbeam_channel::{Receiver, Sender};
use shared_types::graph::{Role, ServiceId};
use shared_types::{
    AssistReply, Command, EpisodeEvent, HumanAction, Observation, OperatorInput, RecorderStatus,
};
use teleop_runtime::ipc::{IpcContext, new_waitset, wait_for_events};
use teleop_runtime::wakeup::Wakeup;

use teleop_dataset::{EpisodeRecord, write_episode};
use teleop_recorder::RecorderStage;
use teleop_recorder::assembler::{Discarded, EpisodeAssembler};
use teleop_recorder::journal::{Entry, Journal};
use teleop_recorder::progress::Progress;

enum Written {
    Ok(u64, PathBuf),
    Failed(u64, String),
}

fn spawn_writer(
    dir: PathBuf,
    episodes: Receiver<EpisodeRecord>,
    done: Sender<Written>,
    wakeup: Arc<Wakeup>,
) -> std::io::Result<thread::JoinHandle<()>> {
    thread::Builder::new()
        .name("episode-writer".into())
        .spawn(move || {
            for record in episodes {
                let episode = record.meta.episode;
                let result = match write_episode(&dir, &record) {
                    Ok(path) => Written::Ok(episode, path),
                    Err(e) => Written::Failed(episode, e.to_string()),
                };
                if done.send(result).is_err() {
                    break;
                }
                wakeup.wake();
            }
        })
}

/// An assembled episode goes to the writer; a discarded one is counted;
/// one an earlier recorder of the run wrote (its file is in `dir`: seen
/// again in the journal or the publishers' history) is skipped, whatever
/// was assembled of it this time. Returns whether the status changed
/// without a write.
fn hand_on(
    progress: &mut Progress,
    writer: &crossbeam_channel::Sender<EpisodeRecord>,
    dir: &Path,
    run_id: &str,
    event: EpisodeEvent,
    outcome: Result<EpisodeRecord, Discarded>,
) -> Result<bool> {
    if dir
        .join(teleop_dataset::episode_file_name(run_id, event.episode))
        .exists()
    {
        tracing::info!(
            episode = event.episode,
            "episode already written by an earlier recorder of the run: skipped"
        );
        progress.on_already_written(event.episode, event.tick);
        return Ok(true);
    }
    match outcome {
        Ok(record) => {
            // Not `tick - steps`: ticks a stalled driver missed are no rows.
            let first = record.ticks.first().copied().unwrap_or(event.tick);
            let gap_rows = record.rows_with_gaps() as u64;
            if gap_rows > 0 {
                tracing::info!(
                    episode = event.episode,
                    gap_rows,
                    "episode kept with rows whose parts never arrived (marked in its gaps)"
                );
            }
            progress.on_sent(event.episode, first, event.tick, gap_rows);
            writer
                .send(record)
                .context("the episode writer thread stopped")?;
            Ok(false)
        }
        Err(d) if d.aborted => {
            progress.on_aborted(d.episode, event.tick);
            tracing::info!(episode = d.episode, reason = %d.reason, "episode not recorded");
            Ok(true)
        }
        Err(d) => {
            progress.on_discarded(d.episode, event.tick, d.missing_rows);
            tracing::warn!(episode = d.episode, reason = %d.reason, "episode discarded");
            Ok(true)
        }
    }
}

/// Records the episodes `assembler` assembles into `dataset` until
/// SIGINT/SIGTERM, then writes every episode that had finished before it
/// stops.
pub fn run(ctx: &IpcContext, assembler: EpisodeAssembler, dataset: &Path) -> Result<()> {
    let mut stage = RecorderStage::new(assembler);
    // Its subscriptions as the graph declares them (buffer depth, which
    // ones wake it). Episode events first: the clock counts the recorder's
    // data subscriptions before it starts, and this one then already exists.
    let me = Role::Recorder;
    let events = ctx.subscribe::<EpisodeEvent>(me)?;
    let observations = ctx.subscribe::<Observation>(me)?;
    let inputs = ctx.subscribe::<OperatorInput>(me)?;
    let human_actions = ctx.subscribe::<HumanAction>(me)?;
    let commands = ctx.subscribe::<Command>(me)?;
    let replies = ctx.subscribe::<AssistReply>(me)?;
    let status_out = ctx.publish::<RecorderStatus>(me)?;

    let waitset = new_waitset().context("creating the recorder's WaitSet")?;
    let listeners = [
        (ServiceId::Command, commands.listener()),
        (ServiceId::EpisodeEvent, events.listener()),
        (ServiceId::Observation, observations.listener()),
        (ServiceId::OperatorInput, inputs.listener()),
        (ServiceId::HumanAction, human_actions.listener()),
        (ServiceId::AssistReply, replies.listener()),
    ];
    let mut _wake_guards = Vec::new();
    let mut waking = Vec::new();
    for (service, listener) in listeners {
        if service.spec().subscription(me).is_some_and(|s| s.wakes) {
            waking.push(listener);
            _wake_guards.push(
                waitset
                    .attach_notification(listener)
                    .with_context(|| format!("attaching {service}"))?,
            );
        }
    }

    // The writer thread wakes the loop after each episode it wrote, so the
    // progress goes out even when no more ticks come.
    let written_wakeup = Arc::new(Wakeup::new().context("creating the writer's wake-up")?);
    let _written_guard = waitset
        .attach_notification(written_wakeup.as_ref())
        .context("attaching the writer's wake-up")?;
    let (episode_tx, episode_rx) = crossbeam_channel::unbounded();
    let (done_tx, done_rx) = crossbeam_channel::unbounded();
    let dir = dataset.to_owned();
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("creating the dataset directory {}", dir.display()))?;
    let run_id = stage.assembler().run_id().to_owned();
    let unfinished = teleop_dataset::remove_unfinished(&dir, &run_id)
        .context("removing unfinished episode files")?;
    if unfinished > 0 {
        tracing::warn!(
            unfinished,
            "removed episode files a killed recorder left half-written"
        );
    }
    let writer = spawn_writer(dir.clone(), episode_rx, done_tx, written_wakeup.clone())
        .context("spawning the episode writer thread")?;
    let journal_path = Journal::path(&dir, &run_id);
    let (journal, replay) = Journal::open(&journal_path)
        .with_context(|| format!("opening the journal {}", journal_path.display()))?;
    if replay.cut_bytes > 0 {
        tracing::warn!(
            bytes = replay.cut_bytes,
            "cut a torn or unreadable tail off the journal"
        );
    }
    let mut progress = Progress::new(journal);
    if !replay.entries.is_empty() {
        // A recorder of this run was killed: rebuild what it had.
        let taken = replay.entries.len();
        let ended: Vec<_> = replay
            .entries
            .iter()
            .filter_map(|entry| stage.feed(entry))
            .collect();
        for (event, outcome) in ended {
            hand_on(&mut progress, &episode_tx, &dir, &run_id, event, outcome)?;
        }
        tracing::info!(
            messages = taken,
            in_progress = stage.assembler().in_progress(),
            "resumed from the journal of the recorder before"
        );
    }
    // Subscribed and ready: say so at once, so the launcher sees a
    // replacement recorder back before it has written anything.
    status_out.send(&progress.status)?;

    // `changed`: the caller already changed the status (a discard).
    let publish_progress =
        |progress: &mut Progress, block: bool, mut changed: bool| -> Result<()> {
            let mut handle = |w: Written| match w {
                Written::Ok(episode, path) => {
                    progress.on_written(episode, true);
                    tracing::info!(episode, path = %path.display(), "episode written");
                }
                Written::Failed(episode, error) => {
                    progress.on_written(episode, false);
                    tracing::error!(episode, %error, "episode could not be written");
                }
            };
            if block {
                for w in done_rx.iter() {
                    handle(w);
                    changed = true;
                }
            } else {
                while let Ok(w) = done_rx.try_recv() {
                    handle(w);
                    changed = true;
                }
            }
            progress.compact_journal()?;
            if changed {
                status_out.send(&progress.status)?;
            }
            Ok(())
        };

    let mut entries = Vec::new();
    loop {
        let stop = !wait_for_events(&waitset, None)?;
        for listener in &waking {
            // As Inbox::drain_events: a broken listener shows in the receive.
            let _ = listener.try_wait(|_| {});
        }
        written_wakeup.take();
        // Order matters. The queues are taken against the order of the
        // loop — episode events, commands, the agent's replies, human
        // actions, operator inputs, observations — and fed to the assembler
        // along it. Each message
        // taken was sent after the messages it depends on, so those are
        // taken in this wake too: an episode's end comes after the command
        // of its last tick, a command after its tick's observation. (Taking
        // them along the loop let a command that came in between find its
        // observation not taken yet, and discard a complete episode.)
        let mut ended = Vec::new();
        events.for_each(|e| ended.push(*e))?;
        let (mut cmds, mut reps, mut humans, mut ins, mut obs) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        commands.for_each(|c| cmds.push(*c))?;
        replies.for_each(|r| reps.push(*r))?;
        human_actions.for_each(|h| humans.push(*h))?;
        inputs.for_each(|i| ins.push(*i))?;
        observations.for_each(|o| obs.push(*o))?;
        entries.clear();
        entries.extend(obs.iter().map(|o| Entry::Observation(*o)));
        entries.extend(ins.iter().map(|i| Entry::OperatorInput(*i)));
        entries.extend(humans.iter().map(|h| Entry::HumanAction(*h)));
        entries.extend(reps.iter().map(|r| Entry::AssistReply(*r)));
        entries.extend(cmds.iter().map(|c| Entry::Command(*c)));
        entries.extend(ended.iter().map(|e| Entry::Event(*e)));
        // Journaled before it is fed, in the order fed: a replay feeds the
        // same sequence through the same function.
        progress.journal(entries.iter().copied())?;
        let mut discarded = false;
        for entry in &entries {
            if let Some((event, outcome)) = stage.feed(entry) {
                discarded |= hand_on(&mut progress, &episode_tx, &dir, &run_id, event, outcome)?;
            }
        }
        publish_progress(&mut progress, false, discarded)?;
        if stop {
            break;
        }
    }
    let in_progress = stage.assembler().in_progress();
    if in_progress > 0 {
        // Not completed, so not discarded: the driver never ended them.
        tracing::info!(
            in_progress,
            "episodes in progress at shutdown are not written"
        );
    }
    drop(episode_tx);
    publish_progress(&mut progress, true, false)?;
    writer
        .join()
        .map_err(|_| anyhow::anyhow!("the episode writer thread panicked"))?;
    status_out.send(&progress.status)?;
    tracing::info!(
        written = progress.status.episodes_written,
        discarded = progress.status.episodes_discarded,
        skipped = progress.status.episodes_skipped,
        rows_with_gaps = progress.status.rows_with_gaps,
        "recorder stopped"
    );
    progress.finish().context("removing the journal")?;
    Ok(())
}
