//! Chaos against a running group: every service SIGKILLed and stalled
//! (SIGSTOP, then SIGCONT) at seeded random moments, then the run's
//! summary and dataset checked for what a user relies on: every service
//! back, no corrupt file, every episode the driver completed written, and
//! no command that is non-finite or outside the limits recorded as sent to
//! the robot. The short version is a CI test (`tests/tests/chaos.rs`), the
//! long one the `teleop-chaos` soak; both use this module.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::Value;
use shared_types::graph::{Process, Role};
use shared_types::{CommandSource, DriverKind};
use teleop_kinematics::panda::{DOF, Q_MAX, Q_MIN};
use teleop_profile::{DriverSetting, Profile};
use teleop_recorder::Dataset;

use crate::{Spawned, service_pid};

/// splitmix64: every schedule is seeded, so a failure can be replayed.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// The generator seeded `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next value.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A value in `lo..=hi`.
    pub fn between(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next_u64() % (hi.saturating_sub(lo) + 1)
    }

    /// Shuffles `items` (Fisher-Yates).
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            items.swap(i, (self.next_u64() % (i as u64 + 1)) as usize);
        }
    }
}

/// In which order the faults come.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Every service's kills and stalls shuffled (seeded), kills of one
    /// service [`Plan::same_service_kill_gap`] apart.
    Shuffled,
    /// Kills only, of these roles in turn (a role the group does not run
    /// is left out), one every [`Plan::gap_ms`]'s lower bound, as fast as
    /// a service's replacement allows: what a flaky machine does to a
    /// long collection run.
    Rotation(&'static [Role]),
}

/// Issue 30's pattern: the recorder every other kill, between the
/// operator, ik-blend and the clock.
pub const RECORDER_ROTATION: &[Role] = &[
    Role::Recorder,
    Role::Operator,
    Role::Recorder,
    Role::IkBlend,
    Role::Recorder,
    Role::Clock,
];

/// How much chaos, and how fast.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Seed of the order, the gaps and the stall lengths.
    pub seed: u64,
    /// In which order.
    pub order: Order,
    /// SIGKILLs per service ([`Order::Rotation`]: in all).
    pub kills: usize,
    /// Stalls per service.
    pub stalls: usize,
    /// Stall length, ms (inclusive range).
    pub stall_ms: (u64, u64),
    /// Wait between two faults, ms (inclusive range).
    pub gap_ms: (u64, u64),
    /// Two kills of one service are at least this far apart: the launcher's
    /// restart policy counts a death within 10 s of a start as flapping
    /// and gives up after 8 in a row, which is not what this tests.
    pub same_service_kill_gap: Duration,
}

impl Plan {
    /// The soak: 20 kills and 5 stalls of 0.5-2 s per service.
    pub fn soak(seed: u64) -> Self {
        Self {
            seed,
            order: Order::Shuffled,
            kills: 20,
            stalls: 5,
            stall_ms: (500, 2000),
            gap_ms: (300, 1200),
            same_service_kill_gap: Duration::from_secs(11),
        }
    }

    /// CI's short version: one kill and one stall per service.
    pub fn short(seed: u64) -> Self {
        Self {
            kills: 1,
            stalls: 1,
            gap_ms: (300, 800),
            ..Self::soak(seed)
        }
    }

    /// Issue 30's kill pattern: 20 kills, one every 2.5 s, in
    /// [`RECORDER_ROTATION`] (the recorder killed every 5 s), no stalls.
    pub fn rotation() -> Self {
        Self {
            seed: 0,
            order: Order::Rotation(RECORDER_ROTATION),
            kills: 20,
            stalls: 0,
            stall_ms: (0, 0),
            gap_ms: (2500, 2500),
            same_service_kill_gap: Duration::ZERO,
        }
    }

    /// The order of the faults against `victims`. Shuffled: seeded, kills
    /// of one service spread so that (at the shortest gaps) they are
    /// [`Plan::same_service_kill_gap`] apart; the injector waits where a
    /// slow restart made them closer.
    pub fn schedule(&self, victims: &[Process]) -> Vec<Event> {
        if let Order::Rotation(roles) = self.order {
            let turn: Vec<Process> = roles
                .iter()
                .filter_map(|r| victims.iter().copied().find(|p| p.role() == *r))
                .collect();
            return turn
                .iter()
                .cycle()
                .take(if turn.is_empty() { 0 } else { self.kills })
                .map(|&process| Event {
                    process,
                    fault: Fault::Kill,
                    gap: Duration::from_millis(self.gap_ms.0),
                })
                .collect();
        }
        let mut rng = SplitMix64::new(self.seed);
        let mut pool: Vec<Event> = Vec::new();
        for &process in victims {
            pool.extend((0..self.kills).map(|_| Event {
                process,
                fault: Fault::Kill,
                gap: Duration::ZERO,
            }));
            for _ in 0..self.stalls {
                let ms = rng.between(self.stall_ms.0, self.stall_ms.1);
                pool.push(Event {
                    process,
                    fault: Fault::Stall(Duration::from_millis(ms)),
                    gap: Duration::ZERO,
                });
            }
        }
        rng.shuffle(&mut pool);
        // Greedy: the first fault in the shuffled pool that may go now, on a
        // virtual clock advanced by the gaps and the stalls.
        let mut order = Vec::with_capacity(pool.len());
        let mut now = Duration::ZERO;
        let mut last_kill: BTreeMap<Process, Duration> = BTreeMap::new();
        // Gaps with nothing ready to go add up into the next fault's wait.
        let mut gap = Duration::ZERO;
        while !pool.is_empty() {
            let step = Duration::from_millis(rng.between(self.gap_ms.0, self.gap_ms.1));
            now += step;
            gap += step;
            let ready = |e: &Event| {
                e.fault != Fault::Kill
                    || last_kill
                        .get(&e.process)
                        .is_none_or(|t| now >= *t + self.same_service_kill_gap)
            };
            let Some(i) = pool.iter().position(ready) else {
                continue;
            };
            let mut event = pool.remove(i);
            event.gap = std::mem::take(&mut gap);
            match event.fault {
                Fault::Kill => {
                    last_kill.insert(event.process, now);
                }
                Fault::Stall(d) => now += d,
            }
            order.push(event);
        }
        order
    }
}

/// One fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// SIGKILL: the launcher restarts the service.
    Kill,
    /// SIGSTOP, then SIGCONT after this long.
    Stall(Duration),
}

/// A fault against one service, after a wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Event {
    /// The service.
    pub process: Process,
    /// What happens to it.
    pub fault: Fault,
    /// Wait before it.
    pub gap: Duration,
}

/// The services of the group `profile` starts (the launcher itself is not
/// a victim: without it the group stops by design).
pub fn victims(profile: &Profile) -> Vec<Process> {
    let driver = match profile.driver.kind {
        DriverSetting::Hardware => Process::driver(DriverKind::Hardware),
        DriverSetting::Sim => Process::driver(DriverKind::Sim),
    };
    profile
        .group_options()
        .roles()
        .into_iter()
        .map(|role| match role {
            Role::Driver => driver,
            other => other.processes()[0],
        })
        .collect()
}

/// What was done to each service, by role name (as in `summary.json`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Injected {
    /// SIGKILLs per service.
    pub kills: BTreeMap<&'static str, u64>,
    /// Stalls per service.
    pub stalls: BTreeMap<&'static str, u64>,
    /// Time spent stopped, all services.
    pub stalled: Duration,
    /// The slowest replacement (kill to its process running).
    pub slowest_restart: Duration,
}

/// Why injecting stopped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InjectError {
    /// A service was not running (not back from an earlier kill) in time.
    #[error("{0} was not running within {1:?}")]
    NotRunning(&'static str, Duration),
    /// A signal could not be sent.
    #[error("signalling {0} (pid {1}): {2}")]
    Signal(&'static str, i32, String),
}

/// How long a killed service may take to be running again (the launcher's
/// longest backoff is 5 s).
const BACK_WITHIN: Duration = Duration::from_secs(30);

fn signal(binary: &'static str, pid: i32, sig: libc::c_int) -> Result<(), InjectError> {
    // SAFETY: sending a signal to a process of the run under test, by pid.
    if unsafe { libc::kill(pid, sig) } == 0 {
        Ok(())
    } else {
        Err(InjectError::Signal(
            binary,
            pid,
            std::io::Error::last_os_error().to_string(),
        ))
    }
}

/// The pid of `binary` in the run of `prefix`, waiting until one other
/// than `not` runs.
fn running(prefix: &str, binary: &'static str, not: Option<i32>) -> Result<i32, InjectError> {
    let deadline = Instant::now() + BACK_WITHIN;
    loop {
        if let Some(pid) = service_pid(prefix, binary).filter(|p| Some(*p) != not) {
            return Ok(pid);
        }
        if Instant::now() > deadline {
            return Err(InjectError::NotRunning(binary, BACK_WITHIN));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Resumes a stopped process however the stall ends.
struct Resumer(i32);

impl Drop for Resumer {
    fn drop(&mut self) {
        // SAFETY: as in `signal`; SIGCONT to a process we stopped.
        unsafe { libc::kill(self.0, libc::SIGCONT) };
    }
}

/// Applies `events` to the run of iceoryx2 prefix `prefix`, in order;
/// `progress(i, event)` is called before each. Each kill waits for the
/// service's replacement before going on, so every fault hits a group that
/// is whole.
pub fn inject(
    prefix: &str,
    events: &[Event],
    same_service_kill_gap: Duration,
    mut progress: impl FnMut(usize, &Event),
) -> Result<Injected, InjectError> {
    let mut done = Injected::default();
    let mut last_kill: BTreeMap<Process, Instant> = BTreeMap::new();
    for (i, event) in events.iter().enumerate() {
        std::thread::sleep(event.gap);
        let binary = event.process.binary();
        let name = event.process.role().name();
        progress(i, event);
        match event.fault {
            Fault::Kill => {
                if let Some(t) = last_kill.get(&event.process) {
                    std::thread::sleep(
                        (*t + same_service_kill_gap).saturating_duration_since(Instant::now()),
                    );
                }
                let pid = running(prefix, binary, None)?;
                signal(binary, pid, libc::SIGKILL)?;
                let killed_at = Instant::now();
                last_kill.insert(event.process, killed_at);
                running(prefix, binary, Some(pid))?;
                done.slowest_restart = done.slowest_restart.max(killed_at.elapsed());
                *done.kills.entry(name).or_default() += 1;
            }
            Fault::Stall(d) => {
                let pid = running(prefix, binary, None)?;
                signal(binary, pid, libc::SIGSTOP)?;
                let resume = Resumer(pid);
                std::thread::sleep(d);
                drop(resume);
                done.stalled += d;
                *done.stalls.entry(name).or_default() += 1;
            }
        }
    }
    Ok(done)
}

/// What the run's summary and dataset say after the chaos.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// The run lasted (s).
    pub duration_s: f64,
    /// Services whose restarts differ from their kills: (name, kills,
    /// restarts).
    pub restarts_off: Vec<(String, u64, u64)>,
    /// The slowest recovery the launcher measured (ms).
    pub max_recovery_ms: f64,
    /// Episodes the driver completed (succeeded or timed out).
    pub completed: u64,
    /// Episodes the driver aborted (a driver kill).
    pub aborted: u64,
    /// Whether a killed driver resumes its episode (the simulation's
    /// replay log), so that no episode may be aborted.
    pub driver_resumes: bool,
    /// Episode files on disk.
    pub written: u64,
    /// Episode files that do not read back.
    pub corrupt: Vec<String>,
    /// Files in the dataset directory that are not episodes (left by a
    /// recorder that did not clean up).
    pub stray_files: Vec<String>,
    /// Completed episodes with no file, with the recorder's reason.
    pub unwritten: Vec<(u64, String)>,
    /// Rows checked.
    pub rows: u64,
    /// Rows the driver held in (no command applied).
    pub held_rows: u64,
    /// Rows written with a part the recorder never received (their gaps).
    pub gap_rows: u64,
    /// Rows whose command is non-finite or outside ik-blend's per-tick
    /// limits, or whose measured joints are outside the joint limits.
    pub out_of_limits: Vec<String>,
    /// The gripper width measured, lowest and highest (m): reported, not
    /// judged (the command's width step is).
    pub gripper_width_range: (f64, f64),
    /// Commands the driver refused (non-finite, wrong size, stale).
    pub rejected_commands: u64,
}

impl Report {
    /// What is wrong, one line each (empty: the run passed).
    pub fn violations(&self) -> Vec<String> {
        let mut v = Vec::new();
        for (name, kills, restarts) in &self.restarts_off {
            v.push(format!(
                "{name}: killed {kills} times, restarted {restarts}"
            ));
        }
        if self.driver_resumes && self.aborted > 0 {
            v.push(format!(
                "{} episodes aborted: a killed simulated driver resumes its episode",
                self.aborted
            ));
        }
        for f in &self.corrupt {
            v.push(format!("corrupt episode file: {f}"));
        }
        for f in &self.stray_files {
            v.push(format!("stray file in the dataset: {f}"));
        }
        for (episode, why) in &self.unwritten {
            v.push(format!("completed episode {episode} not written: {why}"));
        }
        v.extend(self.out_of_limits.iter().take(10).cloned());
        v
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:.0} s: {} completed, {} aborted, {} written, {} unwritten, {} corrupt; \
             {} rows, {} held, {} with gaps, {} out of limits (gripper measured {:.4}..{:.4} m); {} commands refused by the driver; \
             slowest recovery {:.0} ms",
            self.duration_s,
            self.completed,
            self.aborted,
            self.written,
            self.unwritten.len(),
            self.corrupt.len(),
            self.rows,
            self.held_rows,
            self.gap_rows,
            self.out_of_limits.len(),
            self.gripper_width_range.0,
            self.gripper_width_range.1,
            self.rejected_commands,
            self.max_recovery_ms
        )
    }
}

/// Why a run could not be checked.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The run directory or a file in it is missing or malformed.
    #[error("{0}")]
    Run(String),
}

fn run_error(what: impl fmt::Display) -> CheckError {
    CheckError::Run(what.to_string())
}

/// The latest run directory under `runs_dir` that holds `file` (run ids
/// start with the time in hex, so they sort by start).
fn latest_run_with(runs_dir: &Path, file: &str) -> Result<PathBuf, CheckError> {
    std::fs::read_dir(runs_dir)
        .map_err(|e| run_error(format!("{}: {e}", runs_dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(file).exists())
        .max()
        .ok_or_else(|| run_error(format!("no run with {file} in {}", runs_dir.display())))
}

/// The latest finished run (with its `summary.json`) under `runs_dir`.
pub fn latest_run(runs_dir: &Path) -> Result<PathBuf, CheckError> {
    latest_run_with(runs_dir, "summary.json")
}

/// Checks the run in `run_dir` (its `summary.json`, `profile.toml` and
/// recorder log) and the dataset `dataset` against `injected`.
pub fn check(run_dir: &Path, dataset: &Path, injected: &Injected) -> Result<Report, CheckError> {
    let text = std::fs::read_to_string(run_dir.join("summary.json")).map_err(run_error)?;
    let summary: Value = serde_json::from_str(&text).map_err(run_error)?;
    let profile = Profile::load(&run_dir.join("profile.toml")).map_err(run_error)?;
    let mut report = Report {
        gripper_width_range: (f64::INFINITY, f64::NEG_INFINITY),
        duration_s: summary["duration_s"].as_f64().unwrap_or(0.0),
        rejected_commands: summary["rejected_commands"].as_u64().unwrap_or(0),
        driver_resumes: profile.driver.kind == DriverSetting::Sim,
        ..Report::default()
    };

    for record in summary["services"].as_array().into_iter().flatten() {
        let name = record["name"].as_str().unwrap_or_default().to_owned();
        let restarts = record["restarts"].as_u64().unwrap_or(0);
        let kills = injected.kills.get(name.as_str()).copied().unwrap_or(0);
        if restarts != kills {
            report.restarts_off.push((name, kills, restarts));
        }
        for ms in record["recovery_ms"].as_array().into_iter().flatten() {
            report.max_recovery_ms = report.max_recovery_ms.max(ms.as_f64().unwrap_or(0.0));
        }
    }

    let episodes = summary["episodes"].as_array().cloned().unwrap_or_default();
    let done: Vec<u64> = episodes
        .iter()
        .filter(|e| e["outcome"] != "aborted")
        .filter_map(|e| e["episode"].as_u64())
        .collect();
    report.completed = done.len() as u64;
    report.aborted = episodes.len() as u64 - report.completed;

    let data = Dataset::open(dataset).map_err(run_error)?;
    let listed: Vec<&PathBuf> = data.files().iter().collect();
    if let Ok(entries) = std::fs::read_dir(dataset) {
        for entry in entries.filter_map(Result::ok) {
            let path = entry.path();
            if !listed.contains(&&path) {
                report.stray_files.push(path.display().to_string());
            }
        }
    }
    let limits = profile.ik_blend.limits(profile.tick_period_s());
    let mut on_disk = Vec::new();
    for i in 0..data.len() {
        let record = match data.load(i) {
            Ok(r) => r,
            Err(e) => {
                report
                    .corrupt
                    .push(format!("{}: {e}", data.files()[i].display()));
                continue;
            }
        };
        report.written += 1;
        report.gap_rows += record.rows_with_gaps() as u64;
        on_disk.push(record.meta.episode);
        for t in 0..record.len() {
            report.rows += 1;
            if record.command_sources.get(t) == Some(&(CommandSource::Held as u32)) {
                report.held_rows += 1;
            }
            let c = record.command(t);
            let within = c.iter().all(|v| v.is_finite())
                && c.iter()
                    .take(DOF)
                    .zip(&limits.max_joint_step)
                    .all(|(v, max)| v.abs() <= max * (1.0 + 1e-5))
                && c.get(DOF)
                    .is_none_or(|g| g.abs() <= limits.max_gripper_step * (1.0 + 1e-5));
            let d = record.robot_state_dim;
            let Some(state) = record.robot_states.get(t * d..t * d + d) else {
                report.out_of_limits.push(format!(
                    "episode {}: row {t} has no robot state",
                    record.meta.episode
                ));
                continue;
            };
            // The joints as measured (the solver may overshoot a limit a
            // little under load).
            let arm_within = state[..DOF]
                .iter()
                .zip(Q_MIN.iter().zip(&Q_MAX))
                .all(|(q, (lo, hi))| (lo - 0.05..=hi + 0.05).contains(&f64::from(*q)));
            let width = f64::from(state[DOF]);
            report.gripper_width_range = (
                report.gripper_width_range.0.min(width),
                report.gripper_width_range.1.max(width),
            );
            if !(within && arm_within) {
                report.out_of_limits.push(format!(
                    "episode {} tick {}: command {c:?}, arm {state:?}",
                    record.meta.episode,
                    record.ticks.get(t).copied().unwrap_or_default()
                ));
            }
        }
    }
    let log = std::fs::read_to_string(run_dir.join("logs/recorder.log")).unwrap_or_default();
    for episode in done {
        if !on_disk.contains(&episode) {
            let needle = format!("episode={episode} ");
            let why = log
                .lines()
                .find(|l| l.contains("discarded") && l.contains(&needle))
                .unwrap_or("no discard logged")
                .to_owned();
            report.unwritten.push((episode, why));
        }
    }
    Ok(report)
}

/// A profile the chaos runs under (on `deploy/profiles/default.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Case {
    /// Its name in reports.
    pub name: &'static str,
    /// Control rate (fixed-rate).
    pub rate_hz: u32,
    /// The assist at gamma 0.5 (else human-only).
    pub assist: bool,
}

/// 100 Hz without the agent, 20 Hz with the assist, and 20 Hz without.
pub const CASES: [Case; 3] = [
    Case {
        name: "100hz",
        rate_hz: 100,
        assist: false,
    },
    Case {
        name: "20hz-assist",
        rate_hz: 20,
        assist: true,
    },
    Case {
        name: "20hz",
        rate_hz: 20,
        assist: false,
    },
];

/// Episodes of a chaos run time out after this long (simulated s): a
/// driver is killed every 10-15 s, so 30 s episodes (the default profile's,
/// which a small agent mostly runs into) would hardly ever complete.
pub const EPISODE_TIMEOUT_S: f64 = 8.0;

impl Case {
    /// Writes the case's profile into `dir`: the default profile with
    /// episodes of [`EPISODE_TIMEOUT_S`]. Returns its path.
    pub fn write_profile(&self, dir: &Path) -> std::io::Result<PathBuf> {
        let default = crate::workspace_root().join("deploy/profiles/default.toml");
        let mut profile = Profile::load(&default).map_err(std::io::Error::other)?;
        profile.driver.episode_timeout_s = EPISODE_TIMEOUT_S;
        let path = dir.join(format!("chaos-{}.toml", self.name));
        std::fs::write(&path, profile.to_toml_string())?;
        Ok(path)
    }

    /// The deploy script's options for this case (`model`: the agent's
    /// file, for the assist case).
    pub fn args(&self, model: Option<&Path>) -> Vec<String> {
        let mut args = vec![
            "--rate-hz".to_owned(),
            self.rate_hz.to_string(),
            "--episodes".to_owned(),
            "0".to_owned(),
        ];
        match (self.assist, model) {
            (true, Some(model)) => args.extend([
                "--gamma".to_owned(),
                "0.5".to_owned(),
                "--model".to_owned(),
                model.display().to_string(),
            ]),
            _ => args.push("--no-agent".to_owned()),
        }
        args
    }
}

/// Why a chaos run failed before its checks.
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// The group did not start or write its first episode.
    #[error("the group did not start: {0}")]
    Start(String),
    /// Injecting a fault failed.
    #[error(transparent)]
    Inject(#[from] InjectError),
    /// The loop wrote no episode after the last fault.
    #[error("no episode written within {0:?} after the last fault")]
    NoProgress(Duration),
    /// A service was not running at the end.
    #[error("{0} is not running after the faults")]
    NotBack(&'static str),
    /// The launcher failed or did not stop on SIGINT.
    #[error("the launcher: {0}")]
    Exit(String),
    /// The run could not be checked.
    #[error(transparent)]
    Check(#[from] CheckError),
}

/// What a chaos run did and found.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The faults applied.
    pub injected: Injected,
    /// The checks.
    pub report: Report,
    /// The run directory.
    pub run_dir: PathBuf,
}

/// Where a chaos run puts things.
#[derive(Debug, Clone)]
pub struct Soak<'a> {
    /// iceoryx2 prefix of the run (the group's processes are found by it).
    pub prefix: &'a str,
    /// The launcher's runs directory.
    pub runs_dir: &'a Path,
    /// The dataset.
    pub dataset: &'a Path,
    /// The faults.
    pub plan: &'a Plan,
    /// How long the loop may take to write an episode: the first one, and
    /// one after the last fault.
    pub episode_within: Duration,
}

fn episodes_on_disk(dataset: &Path) -> usize {
    Dataset::open(dataset).map_or(0, |d| d.len())
}

/// Waits until `dataset` holds more than `n` episodes; false after `limit`.
fn wait_for_episode(dataset: &Path, n: usize, limit: Duration) -> bool {
    let deadline = Instant::now() + limit;
    while episodes_on_disk(dataset) <= n {
        if Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    true
}

/// Starts `group` (the deploy script or launcher with the soak's prefix,
/// runs dir and dataset), waits for its first episode, applies the plan,
/// waits for one more episode, stops it with SIGINT and checks the run.
/// `progress` hears each fault before it happens.
pub fn run(
    mut group: std::process::Command,
    soak: &Soak<'_>,
    progress: impl FnMut(usize, &Event),
) -> Result<Outcome, SoakError> {
    // Whatever fails, the guard stops the group rather than leave it running.
    let mut child = Spawned::start_with(&mut group);
    let injected = faults_then_stop(&mut child, soak, progress)?;
    let run_dir = latest_run(soak.runs_dir)?;
    let report = check(&run_dir, soak.dataset, &injected)?;
    Ok(Outcome {
        injected,
        report,
        run_dir,
    })
}

fn faults_then_stop(
    child: &mut Spawned,
    soak: &Soak<'_>,
    progress: impl FnMut(usize, &Event),
) -> Result<Injected, SoakError> {
    if !wait_for_episode(soak.dataset, 0, soak.episode_within) {
        return Err(SoakError::Start(format!(
            "no episode written within {:?}",
            soak.episode_within
        )));
    }
    // The run directory holds the effective profile: its group is the
    // victims.
    let run_dir = latest_run_with(soak.runs_dir, "profile.toml")
        .map_err(|e| SoakError::Start(e.to_string()))?;
    let profile = Profile::load(&run_dir.join("profile.toml"))
        .map_err(|e| SoakError::Start(e.to_string()))?;
    let victims = victims(&profile);
    let events = soak.plan.schedule(&victims);
    let injected = inject(
        soak.prefix,
        &events,
        soak.plan.same_service_kill_gap,
        progress,
    )?;
    let after = episodes_on_disk(soak.dataset);
    if !wait_for_episode(soak.dataset, after, soak.episode_within) {
        return Err(SoakError::NoProgress(soak.episode_within));
    }
    for process in &victims {
        if service_pid(soak.prefix, process.binary()).is_none() {
            return Err(SoakError::NotBack(process.binary()));
        }
    }
    child.signal(libc::SIGINT);
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        match child.try_wait() {
            Some(status) if status.success() => return Ok(injected),
            Some(status) => return Err(SoakError::Exit(status.to_string())),
            None if Instant::now() > deadline => {
                return Err(SoakError::Exit(
                    "did not stop within 60 s of SIGINT".to_owned(),
                ));
            }
            None => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GROUP: [Process; 3] = [Process::Clock, Process::Operator, Process::Recorder];

    #[test]
    fn a_schedule_has_every_fault_once_and_is_reproducible() {
        let plan = Plan::soak(7);
        let a = plan.schedule(&GROUP);
        assert_eq!(a, plan.schedule(&GROUP));
        assert_ne!(a, Plan::soak(8).schedule(&GROUP));
        assert_eq!(a.len(), GROUP.len() * (plan.kills + plan.stalls));
        for p in GROUP {
            let kills = a
                .iter()
                .filter(|e| e.process == p && e.fault == Fault::Kill);
            assert_eq!(kills.count(), plan.kills);
        }
        for e in &a {
            if let Fault::Stall(d) = e.fault {
                assert!((500..=2000).contains(&(d.as_millis() as u64)), "{d:?}");
            }
        }
    }

    #[test]
    fn a_rotation_kills_the_roles_in_turn_every_gap() {
        let plan = Plan::rotation();
        let events = plan.schedule(&GROUP);
        assert_eq!(events.len(), 20);
        // ik-blend is not in GROUP: left out of the turn.
        let names: Vec<Process> = events.iter().take(6).map(|e| e.process).collect();
        use Process::{Clock, Operator, Recorder};
        assert_eq!(
            names,
            [Recorder, Operator, Recorder, Recorder, Clock, Recorder]
        );
        assert!(
            events
                .iter()
                .all(|e| e.fault == Fault::Kill && e.gap == Duration::from_millis(2500))
        );
    }

    #[test]
    fn kills_of_one_service_are_spread_by_the_restart_policy_gap() {
        let plan = Plan::soak(3);
        let mut now = Duration::ZERO;
        let mut last: BTreeMap<Process, Duration> = BTreeMap::new();
        for e in plan.schedule(&GROUP) {
            now += e.gap;
            if e.fault == Fault::Kill {
                if let Some(t) = last.insert(e.process, now) {
                    assert!(now - t >= plan.same_service_kill_gap, "{e:?} at {now:?}");
                }
            } else if let Fault::Stall(d) = e.fault {
                now += d;
            }
        }
    }
}
