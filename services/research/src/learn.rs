//! `teleop learn`: the paper's human-agent joint learning as one command.
//!
//! Round 0 collects human-only episodes through the process group
//! (lockstep, the profile's operator), and the model `agent.mode` needs is
//! trained on them. Each later round (one per rung of the gamma ladder,
//! 0.25, 0.5, 0.75 by default) proposes the rung above the current gamma
//! (a rung held back is proposed again), checks on a short in-process
//! validation run that the operator with the current model at that gamma
//! succeeds about as often as at the current gamma and as alone (else it
//! holds gamma back, and says so), collects the round's episodes through the process
//! group with the current model at the chosen gamma, and retrains on the
//! successful episodes of every round so far (from scratch: the
//! normalisation is refitted to all the data). After each round the new
//! model is evaluated in process on held-out seeds: the operator's success
//! at the round's gamma, time per success, hand path per success and the
//! model's autonomous success.
//!
//! Everything stays in the output directory, `round-K/` per round (its
//! dataset, model and `report.json`), with `learn.json` and `learn.md`
//! over all rounds. A round is done once its report is written: a run
//! killed or interrupted earlier starts that round again, and a new run
//! on the same directory goes on after the last finished round.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail, ensure};
use shared_types::seeds;
use teleop_experiment::eval::{self, CellResult, EvalSpec};
use teleop_profile::{ClockModeSetting, OperatorSpec, Profile};
use teleop_recorder::Dataset;

use teleop_launcher::launch_profile;
use teleop_launcher::training::{TrainingData, model_kind, recipe_for_mode, train_and_save};

/// The validation runs' seed, which chooses whether gamma goes up: a tuning
/// seed, held out from collection and from the evaluation's test seed.
const VALIDATION_SEED: u64 = seeds::DEFAULT_TUNING_SEED + 1;
/// The evaluation after each round, which is reported: a test seed.
const EVALUATION_SEED: u64 = seeds::DEFAULT_TEST_SEED;

/// What to run.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct LearnArgs {
    /// The profile (task, rate, operator, `agent.mode`).
    #[arg(long, value_name = "PATH")]
    pub profile: PathBuf,
    /// Where the rounds go.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Episodes of the human-only round.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub human_episodes: u64,
    /// Episodes of each assisted round.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub round_episodes: u64,
    /// The gamma ladder, rising, each in (0, 1]; one assisted round per rung.
    #[arg(long, value_name = "G,G,..", value_delimiter = ',', default_values_t = [0.25, 0.5, 0.75], value_parser = parse_rung)]
    pub gammas: Vec<f32>,
    /// Episodes per cell of the validation before a gamma goes up.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub validation_episodes: u64,
    /// Episodes per cell of the evaluation after each round.
    #[arg(long, value_name = "N", default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    pub eval_episodes: u64,
    /// Training epochs (default: the model kind's).
    #[arg(long, value_name = "N", value_parser = teleop_launcher::args::at_least_one)]
    pub epochs: Option<usize>,
    /// How many standard errors of the validation's difference in successes
    /// hold gamma back: the proposed gamma is taken unless the operator
    /// succeeds fewer times there by more than this many standard errors of
    /// the difference of two counts of `--validation-episodes` (1.645: a
    /// one-sided 95% test; 0: any drop holds it).
    #[arg(long, value_name = "Z", default_value_t = DEFAULT_VALIDATION_Z, value_parser = parse_z)]
    pub validation_z: f64,
    /// The action each round retrains on: the command the robot executed
    /// (the blend, in assisted rounds) or the operator's own action.
    #[arg(long, value_enum, default_value_t = teleop_train::ActionLabel::Command)]
    pub label: teleop_train::ActionLabel,
}

/// A one-sided 95% test: a drop the validation's sample size cannot tell
/// from noise does not hold gamma back.
pub const DEFAULT_VALIDATION_Z: f64 = 1.645;

fn parse_z(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        Ok(v) => Err(format!("{v} is not a finite number >= 0")),
        Err(_) => Err(format!("{text:?} is not a number")),
    }
}

/// The drop in successes, out of `episodes` at each of two gammas, that is
/// within `z` standard errors of no difference: the standard error of the
/// difference of two binomial counts at their pooled rate, rounded down.
/// 10 episodes, z 1.645: 10 against 9 or 8 is noise, against 7 it is not.
pub fn noise_margin(now: u64, next: u64, episodes: u64, z: f64) -> u64 {
    if episodes == 0 {
        return 0;
    }
    let n = episodes as f64;
    let pooled = (now + next) as f64 / (2.0 * n);
    let se = (2.0 * n * pooled * (1.0 - pooled)).max(0.0).sqrt();
    (z * se).floor() as u64
}

/// What a round's collection cost the operator, over every episode it
/// collected (failures included) per success: the price of one
/// demonstration.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CollectionCost {
    /// Seconds of operating (simulated time in lockstep) per success.
    pub seconds_per_success: Option<f64>,
    /// Path of the operator's wrist (m) per success.
    pub hand_path_per_success_m: Option<f64>,
}

impl CollectionCost {
    /// The cost of collecting `episodes`.
    pub fn of(episodes: &[teleop_recorder::EpisodeRecord]) -> Self {
        let successes = episodes.iter().filter(|e| e.meta.success()).count();
        if successes == 0 {
            return Self::default();
        }
        let seconds: f64 = episodes
            .iter()
            .map(|e| e.len() as f64 / e.meta.rate_hz.max(f64::MIN_POSITIVE))
            .sum();
        let path: f64 = episodes.iter().map(|e| e.hand_path_m()).sum();
        Self {
            seconds_per_success: Some(seconds / successes as f64),
            hand_path_per_success_m: Some(path / successes as f64),
        }
    }
}

fn parse_rung(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(v) if v > 0.0 && shared_types::is_valid_gamma(v) => Ok(v),
        Ok(v) => Err(format!("{v} is not in (0, 1]")),
        Err(_) => Err(format!("{text:?} is not a number")),
    }
}

impl LearnArgs {
    /// Parses the arguments after `learn` (for tests; `teleop learn` parses
    /// through `teleop_cli`'s command line) and [checks](Self::check) them.
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self> {
        #[derive(clap::Parser)]
        struct Learn {
            #[command(flatten)]
            args: LearnArgs,
        }
        use clap::Parser as _;
        let parsed = Learn::try_parse_from(std::iter::once("learn".to_owned()).chain(args))?.args;
        parsed.check()?;
        Ok(parsed)
    }

    /// What clap cannot check alone: the ladder rises.
    pub fn check(&self) -> Result<()> {
        ensure!(
            self.gammas.windows(2).all(|w| w[0] < w[1]),
            "--gammas must rise"
        );
        Ok(())
    }
}

/// One finished round.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoundReport {
    /// Round number (0: human-only).
    pub round: usize,
    /// The gamma the ladder proposed.
    pub proposed_gamma: f32,
    /// The gamma the round collected at.
    pub gamma: f32,
    /// Why gamma did not go up, when it did not.
    pub held_back: Option<String>,
    /// Episodes collected, and of those succeeded.
    pub collected: u64,
    /// Collected episodes that succeeded.
    pub collected_successes: u64,
    /// What the round's collection cost per success.
    #[serde(default)]
    pub collection: CollectionCost,
    /// Successful episodes of all rounds so far, trained on.
    pub training_episodes: usize,
    /// Their (state, action) pairs.
    pub training_pairs: usize,
    /// Training wall time (s).
    pub train_s: f64,
    /// The action the round's pairs taught (`command` in rounds written
    /// before the option).
    #[serde(default)]
    pub label: String,
    /// The operator with the new model at the round's gamma, held-out seeds.
    pub assisted: CellResult,
    /// The new model alone, held-out seeds.
    pub autonomous: CellResult,
    /// The round's model file.
    pub model: PathBuf,
    /// The round's dataset.
    pub dataset: PathBuf,
}

fn round_dir(out: &Path, round: usize) -> PathBuf {
    out.join(format!("round-{round}"))
}

/// The reports of the rounds finished in `out`, in order (up to the first
/// missing one).
pub fn finished_rounds(out: &Path) -> Result<Vec<RoundReport>> {
    let mut reports = Vec::new();
    loop {
        let path = round_dir(out, reports.len()).join("report.json");
        if !path.is_file() {
            return Ok(reports);
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let report: RoundReport = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a round report", path.display()))?;
        reports.push(report);
    }
}

/// Runs (or resumes) the rounds of `args`; returns every round's report.
pub fn learn(args: &LearnArgs) -> Result<Vec<RoundReport>> {
    args.check()?;
    let profile = Profile::load(&args.profile)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut reports = finished_rounds(&args.out)?;
    // One lineage teaches one action: rounds retrained on another would
    // mix them without a word.
    if let Some(r) = reports.iter().find(|r| {
        let label = if r.label.is_empty() {
            "command"
        } else {
            &r.label
        };
        label != args.label.name()
    }) {
        bail!(
            "round {} in {} was trained with --label {}, not {}: give another --out, or the same --label",
            r.round,
            args.out.display(),
            if r.label.is_empty() {
                "command"
            } else {
                &r.label
            },
            args.label.name()
        );
    }
    let rounds = 1 + args.gammas.len();
    if !reports.is_empty() {
        eprintln!(
            "teleop learn: {} round(s) done earlier in {}; going on",
            reports.len(),
            args.out.display()
        );
    }
    let start = Instant::now();
    for round in reports.len()..rounds {
        check_not_interrupted(round)?;
        let proposed = next_gamma(&args.gammas, reports.last().map_or(0.0, |r| r.gamma));
        let report = run_round(args, &profile, round, proposed, reports.last())?;
        eprintln!(
            "teleop learn: round {round} done: gamma {:.2}, operator {:.0}% ({}/{}), agent alone {:.0}%",
            report.gamma,
            100.0 * report.assisted.success_rate,
            report.assisted.successes,
            report.assisted.episodes,
            100.0 * report.autonomous.success_rate
        );
        reports.push(report);
    }
    write_summary(&args.out, &reports)?;
    eprintln!(
        "teleop learn: {} rounds in {} ({:.0} s this run)",
        reports.len(),
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(reports)
}

/// One round: validate the proposed gamma, collect, retrain, evaluate.
fn run_round(
    args: &LearnArgs,
    profile: &Profile,
    round: usize,
    proposed: f32,
    last: Option<&RoundReport>,
) -> Result<RoundReport> {
    let dir = round_dir(&args.out, round);
    if dir.exists() {
        // A round that did not finish: start it again.
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let (gamma, held_back) = match last {
        None => (0.0, None),
        Some(last) => choose_gamma(args, profile, proposed, last)?,
    };
    if let Some(why) = &held_back {
        eprintln!("teleop learn: round {round}: gamma held at {gamma:.2}: {why}");
    }
    check_not_interrupted(round)?;

    // Collection through the process group.
    let episodes = if round == 0 {
        args.human_episodes
    } else {
        args.round_episodes
    };
    let dataset = dir.join("data");
    let mut p = profile.clone();
    p.clock.mode = ClockModeSetting::Lockstep;
    p.recorder.enabled = true;
    p.recorder.dataset = dataset.clone();
    p.episodes = episodes;
    p.seed = profile.seed.wrapping_add(round as u64);
    p.agent.gamma = gamma;
    p.agent.bootstrap_episodes = 0;
    p.agent.model = last.filter(|_| gamma > 0.0).map(|l| l.model.clone());
    eprintln!(
        "teleop learn: round {round}: collecting {episodes} episodes at gamma {gamma:.2} ({} operator, lockstep at {} Hz) into {}",
        p.operator.profile.name(),
        p.clock.rate_hz,
        dataset.display()
    );
    let summary = launch_profile(&p, None, true, None)
        .with_context(|| format!("round {round}: the collection run"))?;
    if !summary.ended.starts_with("completed") {
        bail!(
            "round {round}: the collection run {}; run the same command again to redo round {round}",
            summary.ended
        );
    }

    // Retraining on the successful episodes of every round so far.
    let task = profile.task;
    let mut successful = Vec::new();
    let mut collected_successes = 0;
    let mut collection = CollectionCost::default();
    for r in 0..=round {
        let records = Dataset::open(&round_dir(&args.out, r).join("data"))
            .and_then(|d| d.load_all())
            .with_context(|| format!("reading round {r}'s episodes"))?;
        if r == round {
            collection = CollectionCost::of(&records);
            collected_successes = records.iter().filter(|e| e.meta.success()).count() as u64;
        }
        successful.extend(records.into_iter().filter(|e| e.meta.success()));
    }
    if successful.is_empty() {
        bail!(
            "round {round}: no episode succeeded so far: nothing to learn from (a more skilled operator, or more episodes)"
        );
    }
    let recipe = recipe_for_mode(
        profile.agent.mode,
        task,
        profile.clock.rate_hz,
        profile.seed,
        args.epochs,
    );
    if args.label != teleop_train::ActionLabel::Command && recipe.conditions_on_previous_command() {
        bail!(
            "--label {} below 15 Hz: the agent reads the previous command, which training would then take from the operator's actions, not the executed ones (not supported)",
            args.label.name()
        );
    }
    let relabelled = args.label.apply(&mut successful);
    let data = TrainingData::new(&recipe, &successful, task)
        .with_context(|| format!("round {round}"))?
        .labelled(args.label);
    let pairs = data.pairs();
    let model = dir.join("model.safetensors");
    eprintln!(
        "teleop learn: round {round}: training {} on {} successful episodes ({} pairs{})",
        model_kind(profile.agent.mode),
        successful.len(),
        pairs.len(),
        match args.label {
            teleop_train::ActionLabel::Command => String::new(),
            label => format!(
                ", labelled {}: {relabelled} differ from the command",
                label.name()
            ),
        }
    );
    let trained =
        train_and_save(&recipe, &data, &model, true).with_context(|| format!("round {round}"))?;

    check_not_interrupted(round)?;
    // Evaluation of the new model on held-out seeds.
    let mut eval_profile = profile.clone();
    eval_profile.agent.model = Some(model.clone());
    let policy = teleop_profile::stages::policy(&eval_profile)?;
    let spec = EvalSpec {
        profile: eval_profile,
        policy: Some((policy, model.clone())),
        operators: vec![OperatorSpec::of_settings(&profile.operator)?],
        gammas: vec![gamma],
        autonomous: true,
        episodes: args.eval_episodes,
        seed: EVALUATION_SEED,
        allow_unrecorded_seeds: false,
    };
    let mut cells = eval::run(&spec, |_, _, _| {}, |_| {})?.into_iter();
    let (Some(assisted), Some(autonomous)) = (cells.next(), cells.next()) else {
        bail!("round {round}: the evaluation gave no cells");
    };
    let report = RoundReport {
        round,
        proposed_gamma: proposed,
        gamma,
        held_back,
        collected: summary.episodes.len() as u64,
        collected_successes,
        collection,
        training_episodes: successful.len(),
        training_pairs: pairs.len(),
        train_s: trained.elapsed.as_secs_f64(),
        label: args.label.name().to_owned(),
        assisted,
        autonomous,
        model,
        dataset,
    };
    let path = dir.join("report.json");
    let json = serde_json::to_string_pretty(&report).context("encoding the round report")?;
    // Written last: its presence is what makes the round finished.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, json).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(report)
}

/// The rung of the gamma ladder above `current` (the top one once there):
/// a gamma held back is proposed again next round, never skipped.
fn next_gamma(ladder: &[f32], current: f32) -> f32 {
    ladder
        .iter()
        .copied()
        .find(|g| *g > current)
        .or_else(|| ladder.last().copied())
        .unwrap_or(current)
}

/// Ends the run when Ctrl-C or SIGTERM came (noticed between the steps of
/// a round; a collection run stops at once by itself).
fn check_not_interrupted(round: usize) -> Result<()> {
    if teleop_runtime::ipc::stop_requested() {
        bail!("interrupted in round {round}; run the same command again to go on from there");
    }
    Ok(())
}

/// The gamma of the next round: `proposed`, unless the operator with the
/// current model does worse there than at the current gamma on the
/// validation seeds; then the current one, with the reason.
fn choose_gamma(
    args: &LearnArgs,
    profile: &Profile,
    proposed: f32,
    last: &RoundReport,
) -> Result<(f32, Option<String>)> {
    let current = last.gamma;
    if proposed <= current {
        return Ok((proposed, None));
    }
    let mut p = profile.clone();
    p.agent.model = Some(last.model.clone());
    let policy = teleop_profile::stages::policy(&p)?;
    let spec = EvalSpec {
        profile: p,
        policy: Some((policy, last.model.clone())),
        operators: vec![OperatorSpec::of_settings(&profile.operator)?],
        // Alone as well as at the current gamma: see `Validation::holds_back`.
        gammas: if current > 0.0 {
            vec![0.0, current, proposed]
        } else {
            vec![0.0, proposed]
        },
        autonomous: false,
        episodes: args.validation_episodes,
        seed: VALIDATION_SEED,
        allow_unrecorded_seeds: false,
    };
    let cells = eval::run(&spec, |_, _, _| {}, |_| {})?;
    let count = |gamma: f32| {
        cells
            .iter()
            .find(|c| c.gamma == gamma)
            .map(|c| c.successes)
            .with_context(|| format!("the validation gave no cell at gamma {gamma:.2}"))
    };
    let validation = Validation {
        alone: count(0.0)?,
        current: count(current)?,
        proposed: count(proposed)?,
        episodes: args.validation_episodes,
    };
    let n = validation.episodes;
    let at_current = if current > 0.0 {
        format!(", {}/{n} at gamma {current:.2}", validation.current)
    } else {
        String::new()
    };
    eprintln!(
        "teleop learn: validation: {}/{n} alone{at_current}, {}/{n} at gamma {proposed:.2}",
        validation.alone, validation.proposed
    );
    Ok(
        match validation.holds_back(current, proposed, args.validation_z) {
            Some(why) => (current, Some(why)),
            None => (proposed, None),
        },
    )
}

/// The operator's successes on the validation seeds, out of `episodes` a
/// cell: alone (gamma 0), at the current gamma and at the proposed one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Validation {
    /// Successes with gamma 0: the operator alone.
    pub alone: u64,
    /// Successes at the current gamma.
    pub current: u64,
    /// Successes at the proposed gamma.
    pub proposed: u64,
    /// Episodes per cell.
    pub episodes: u64,
}

impl Validation {
    /// Why the proposed gamma is held back, if it is: the operator does
    /// worse there, beyond the noise margin at `z`, than at the current
    /// gamma, or than alone. The second comparison stops a ratchet: each
    /// rung's drop within the noise of the rung below would otherwise add
    /// up, rung by rung, to a loss no single step shows.
    pub fn holds_back(&self, current: f32, proposed: f32, z: f64) -> Option<String> {
        let n = self.episodes;
        let worse = |base: u64| {
            let margin = noise_margin(base, self.proposed, n, z);
            (self.proposed + margin < base).then_some(margin)
        };
        let (base, margin, than) = if let Some(m) = worse(self.current) {
            (self.current, m, format!("at gamma {current:.2}"))
        } else if let Some(m) = worse(self.alone) {
            (self.alone, m, "alone (gamma 0)".to_owned())
        } else {
            return None;
        };
        Some(format!(
            "at gamma {proposed:.2} the operator succeeded {}/{n} validation episodes against {base}/{n} {than} (a drop of more than {margin}, the noise margin at z {z})",
            self.proposed
        ))
    }
}

/// `learn.json`, `learn.md` and the learning curve `learning.png` over
/// all rounds.
fn write_summary(out: &Path, reports: &[RoundReport]) -> Result<()> {
    let json = serde_json::to_string_pretty(reports).context("encoding the rounds")?;
    std::fs::write(out.join("learn.json"), json).context("writing learn.json")?;
    std::fs::write(out.join("learn.md"), to_markdown(reports)).context("writing learn.md")?;
    let curve = |label: &str, cell: fn(&RoundReport) -> &CellResult| teleop_plots::Series {
        label: label.to_owned(),
        points: reports
            .iter()
            .map(|r| (r.round as f64, cell(r).success_rate))
            .collect(),
        intervals: reports
            .iter()
            .map(|r| (r.round as f64, cell(r).ci95_low, cell(r).ci95_high))
            .collect(),
        scatter: Vec::new(),
    };
    let series = [
        curve("the operator at the round's gamma", |r| &r.assisted),
        curve("the agent alone", |r| &r.autonomous),
    ];
    let axes = teleop_plots::Axes {
        caption: "joint learning: success after each round".to_owned(),
        x: "round (0: human-only)".to_owned(),
        y: "success".to_owned(),
        y_range: Some((0.0, 1.0)),
    };
    teleop_plots::line_chart(&out.join("learning.png"), &axes, &series)?;
    Ok(())
}

/// The rounds as a markdown table.
pub fn to_markdown(reports: &[RoundReport]) -> String {
    let opt = |v: Option<f64>, d: usize| v.map_or("-".to_owned(), |v| format!("{v:.d$}"));
    let mut out = String::from(
        "| round | gamma | collected (succeeded) | collecting: s / success | collecting: hand path / success (m) | trained on | operator success | s / success | hand path / success (m) | agent alone |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        let gamma = match &r.held_back {
            Some(_) => format!("{:.2} (held; proposed {:.2})", r.gamma, r.proposed_gamma),
            None => format!("{:.2}", r.gamma),
        };
        let _ = writeln!(
            out,
            "| {} | {gamma} | {} ({}) | {} | {} | {} episodes | {:.0}% ({}/{}) | {} | {} | {:.0}% ({}/{}) |",
            r.round,
            r.collected,
            r.collected_successes,
            opt(r.collection.seconds_per_success, 2),
            opt(r.collection.hand_path_per_success_m, 3),
            r.training_episodes,
            100.0 * r.assisted.success_rate,
            r.assisted.successes,
            r.assisted.episodes,
            opt(r.assisted.seconds_per_success, 2),
            opt(r.assisted.hand_path_per_success_m, 3),
            100.0 * r.autonomous.success_rate,
            r.autonomous.successes,
            r.autonomous.episodes,
        );
    }
    let _ = writeln!(
        out,
        "\nEvaluated on {} run seed {EVALUATION_SEED}; gamma raised after a validation on {} run seed {VALIDATION_SEED}.",
        seeds::SeedSet::of(EVALUATION_SEED),
        seeds::SeedSet::of(VALIDATION_SEED)
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ladder_goes_up_one_rung_at_a_time_and_retries_a_held_one() {
        let ladder = [0.25, 0.5, 0.75];
        assert_eq!(next_gamma(&ladder, 0.0), 0.25);
        assert_eq!(next_gamma(&ladder, 0.25), 0.5);
        assert_eq!(next_gamma(&ladder, 0.75), 0.75);
    }

    #[test]
    fn the_validation_holds_gamma_only_on_a_drop_beyond_its_noise() {
        // Ten episodes a cell at z 1.645: one or two fewer is noise, three is not.
        assert_eq!(noise_margin(10, 9, 10, DEFAULT_VALIDATION_Z), 1);
        assert_eq!(noise_margin(10, 8, 10, DEFAULT_VALIDATION_Z), 2);
        assert_eq!(noise_margin(10, 7, 10, DEFAULT_VALIDATION_Z), 2);
        // Nothing to tell apart when both are perfect; z 0 is strict.
        assert_eq!(noise_margin(10, 10, 10, DEFAULT_VALIDATION_Z), 0);
        assert_eq!(noise_margin(6, 3, 10, 0.0), 0);
        // More episodes, a narrower margin as a share of them.
        assert!(noise_margin(90, 80, 100, DEFAULT_VALIDATION_Z) < 10);
        assert_eq!(noise_margin(0, 0, 0, DEFAULT_VALIDATION_Z), 0);
    }

    #[test]
    fn a_gamma_is_held_back_by_a_drop_from_the_rung_below_or_from_the_operator_alone() {
        let z = DEFAULT_VALIDATION_Z;
        let v = |alone, current, proposed| Validation {
            alone,
            current,
            proposed,
            episodes: 10,
        };
        // Within the noise of both: taken.
        assert_eq!(v(10, 10, 9).holds_back(0.25, 0.5, z), None);
        assert_eq!(v(10, 9, 8).holds_back(0.25, 0.5, z), None);
        // A drop beyond the noise from the rung below.
        let why = v(10, 10, 6).holds_back(0.25, 0.5, z).expect("held");
        assert!(
            why.contains("6/10") && why.contains("10/10 at gamma 0.25"),
            "{why}"
        );
        // Small steps that add up: each within the noise of the rung below,
        // but beyond it from the operator alone.
        let why = v(10, 8, 7).holds_back(0.5, 0.75, z).expect("held");
        assert!(why.contains("7/10") && why.contains("10/10 alone"), "{why}");
        // A gain is never held back, whatever the operator alone did.
        assert_eq!(v(2, 5, 6).holds_back(0.25, 0.5, z), None);
    }

    #[test]
    fn arguments_are_checked() {
        let parse = |a: &[&str]| LearnArgs::parse(a.iter().map(|s| s.to_string()));
        let ok = parse(&["--profile", "p.toml", "--out", "o"]).expect("defaults");
        assert_eq!((ok.human_episodes, ok.gammas.len()), (10, 3));
        for bad in [
            &["--out", "o"][..],
            &["--profile", "p", "--out", "o", "--gammas", "0.5,0.25"],
            &["--profile", "p", "--out", "o", "--gammas", "0"],
            &["--profile", "p", "--out", "o", "--human-episodes", "0"],
            &["--profile", "p", "--out", "o", "--rounds"],
            &["--profile", "p", "--out", "o", "--validation-z", "-1"],
        ] {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
    }
}
