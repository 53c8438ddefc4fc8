//! `teleop report`: the paper's experiments (seed section III) as one
//! command that writes a markdown report with PNG figures.
//!
//! Per task (a lockstep profile each; the three gripper tasks by default)
//! it collects demonstration sets from the skilled and the unskilled
//! surrogate (the same number of successful episodes from each), trains
//! BC, BC-RNN and the diffusion agent on each (Table I) and the agent with
//! the other state-noise ratios (Table II), evaluates every model alone,
//! and the unskilled operator alone, with the diffusion assist and with BC
//! blending at each gamma (Fig. 1, Fig. 4: alignment over the episode and
//! the operator's phases) and both operators with and without the assist
//! (time per successful episode). On every task it also runs Table III
//! (the paper's is on its articulated task): 10 human-only episodes, then
//! 30 more human-only or 30 collected with the 10-episode agent at gamma
//! 0.25.
//!
//! Every evaluation runs on the held-out run seed of `teleop eval`. The
//! work is a set of jobs over files in the output directory ([`jobs`]),
//! run on a few threads; a run interrupted or killed goes on where it
//! stopped when started again with the same arguments.

pub mod jobs;
pub mod plan;
pub mod plots;
pub mod results;
pub mod tables;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail, ensure};
use teleop_profile::{ClockModeSetting, Profile};

use jobs::{Job, read_json, run_all};
use plan::{Sizes, TaskPlan, task_plan};
use results::TaskResults;

/// The profiles of the default report.
const DEFAULT_PROFILES: [&str; 3] = [
    "deploy/profiles/lockstep.toml",
    "deploy/profiles/lockstep-drawer.toml",
    "deploy/profiles/lockstep-cube-push.toml",
];

/// What to run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, clap::Args)]
pub struct ReportArgs {
    /// Where everything goes (resumable: a second run goes on from there).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// One profile per task.
    #[arg(long, value_name = "P,P,..", value_delimiter = ',', default_values = DEFAULT_PROFILES)]
    pub profiles: Vec<PathBuf>,
    /// Successful demonstrations per operator.
    #[arg(long, value_name = "N", default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..))]
    pub demos: u64,
    /// Evaluation episodes per cell.
    #[arg(long, value_name = "N", default_value_t = 40, value_parser = clap::value_parser!(u64).range(1..))]
    pub eval_episodes: u64,
    /// Table III's first human-only episodes.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub base_episodes: u64,
    /// Table III's further episodes.
    #[arg(long, value_name = "N", default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..))]
    pub extra_episodes: u64,
    /// Epochs of every model (default: each kind's).
    #[arg(long, value_name = "N", value_parser = teleop_launcher::args::at_least_one)]
    pub epochs: Option<usize>,
    /// The control rate of every task (default: each profile's).
    #[arg(long, value_name = "HZ", value_parser = positive_rate)]
    pub rate_hz: Option<f64>,
    /// Threads running jobs.
    #[serde(skip)]
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = teleop_launcher::args::at_least_one)]
    pub jobs: usize,
}

fn positive_rate(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(hz) if hz.is_finite() && hz > 0.0 => Ok(hz),
        Ok(_) => Err("must be positive".to_owned()),
        Err(_) => Err(format!("{text:?} is not a number")),
    }
}

impl ReportArgs {
    /// Parses the arguments after `report` (for tests; `teleop report`
    /// parses through `teleop_cli`'s command line).
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self> {
        #[derive(clap::Parser)]
        struct Report {
            #[command(flatten)]
            args: ReportArgs,
        }
        use clap::Parser as _;
        Ok(Report::try_parse_from(std::iter::once("report".to_owned()).chain(args))?.args)
    }

    fn sizes(&self) -> Sizes {
        Sizes {
            demos: self.demos,
            eval_episodes: self.eval_episodes,
            base_episodes: self.base_episodes,
            extra_episodes: self.extra_episodes,
            epochs: self.epochs,
        }
    }
}

/// The plans of `args`: each profile loaded, in lockstep at the rate
/// asked for; Table III on the articulated task.
fn plans(args: &ReportArgs) -> Result<Vec<TaskPlan>> {
    let mut plans: Vec<TaskPlan> = Vec::new();
    for path in &args.profiles {
        let mut profile = Profile::load(path)?;
        profile.clock.mode = ClockModeSetting::Lockstep;
        if let Some(hz) = args.rate_hz {
            profile.clock.rate_hz = hz;
        }
        profile
            .validate()
            .with_context(|| format!("{} for the report", path.display()))?;
        if plans.iter().any(|p| p.task == profile.task.spec().name) {
            bail!(
                "{}: a second profile for task {}: one per task",
                path.display(),
                profile.task
            );
        }
        plans.push(task_plan(profile, &args.sizes(), true));
    }
    ensure!(!plans.is_empty(), "no profile to report on");
    Ok(plans)
}

/// Refuses to go on in a directory made with other arguments (its
/// artefacts would not fit them); records the arguments of a new one.
fn check_arguments(args: &ReportArgs) -> Result<()> {
    let path = args.out.join("report-args.json");
    if path.is_file() {
        let earlier: ReportArgs = read_json(&path)?;
        let same = ReportArgs {
            jobs: args.jobs,
            out: args.out.clone(),
            ..earlier.clone()
        };
        if &same != args {
            bail!(
                "{} holds a report made with other arguments ({}); use another --out or delete it",
                args.out.display(),
                serde_json::to_string(&earlier)?
            );
        }
        return Ok(());
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    std::fs::write(&path, serde_json::to_string_pretty(args)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// Runs (or resumes) the report; returns the path of `report.md`.
pub fn report(args: &ReportArgs) -> Result<PathBuf> {
    let plans = plans(args)?;
    check_arguments(args)?;
    let jobs = Job::all(&plans);
    eprintln!(
        "teleop report: {} tasks, {} jobs on {} threads into {}",
        plans.len(),
        jobs.len(),
        args.jobs,
        args.out.display()
    );
    let start = Instant::now();
    run_all(&jobs, &args.out, &args.sizes(), args.jobs)?;
    let wall_s = start.elapsed().as_secs_f64();
    let results = plans
        .iter()
        .map(|p| TaskResults::read(p, &args.out))
        .collect::<Result<Vec<_>>>()?;
    plots::fig1(&args.out.join("fig1.png"), &results)?;
    plots::fig4(&args.out.join("fig4.png"), &results)?;
    plots::collection(&args.out.join("collection.png"), &results)?;
    let path = args.out.join("report.md");
    std::fs::write(&path, markdown(args, &results, wall_s))
        .with_context(|| format!("writing {}", path.display()))?;
    let json = serde_json::json!({ "arguments": args, "tasks": results });
    let json_path = args.out.join("report.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    eprintln!(
        "teleop report: done in {wall_s:.0} s; wrote {}",
        path.display()
    );
    Ok(path)
}

fn markdown(args: &ReportArgs, results: &[TaskResults], wall_s: f64) -> String {
    let mut out = String::from("# Experiment report\n\n");
    let _ = writeln!(
        out,
        "{} demonstrations per operator, {} evaluation episodes per cell on the held-out run seed {} ({} seeds), Table III with {} + {} episodes, epochs {}; {} threads; {wall_s:.0} s this run. Success is shown as rate (95% Wilson interval) and n.\n",
        args.demos,
        args.eval_episodes,
        jobs::REPORT_SEED,
        shared_types::seeds::SeedSet::of(jobs::REPORT_SEED),
        args.base_episodes,
        args.extra_episodes,
        args.epochs
            .map_or("each kind's default".to_owned(), |e| e.to_string()),
        args.jobs
    );
    let _ = writeln!(
        out,
        "## Table I: policies alone, trained on skilled or unskilled demonstrations\n\n{}",
        tables::table_i(results)
    );
    let _ = writeln!(
        out,
        "## Table II: the diffusion agent alone per state-noise ratio r\n\n{}",
        tables::table_ii(results)
    );
    let _ = writeln!(
        out,
        "## Table III: policies alone, trained on human-only or shared-control data\n\n{}",
        tables::table_iii(results)
    );
    let _ = writeln!(
        out,
        "## Fig. 1: the diffusion assist against BC blending (unskilled operator)\n\n![Fig. 1](fig1.png)\n\n{}",
        tables::fig1(results)
    );
    let _ = writeln!(
        out,
        "## Fig. 4: preference alignment (unskilled operator, diffusion assist)\n\n![Fig. 4](fig4.png)\n\n{}",
        tables::fig4(results)
    );
    let _ = writeln!(
        out,
        "## Assisted against human-only collection\n\n![collection](collection.png)\n\n{}",
        tables::collection(results)
    );
    let _ = writeln!(out, "## Data and training\n\n{}", tables::training(results));
    out
}
