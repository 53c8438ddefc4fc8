//! The launcher's command line.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use shared_types::DriverKind;
use teleop_profile::{ClockModeSetting, OperatorSkill, Profile};

/// Usage text.
pub const USAGE: &str = "\
usage: teleop run --profile PATH [options]
       teleop check --profile PATH
       teleop set-gamma --prefix NAME GAMMA    change gamma of a running group
       teleop swap-driver --prefix NAME sim|hardware
                                               replace the running group's driver
       teleop control --prefix NAME pause|resume|reset|skip
                                               pause or resume the running group's clock,
                                               or end its episode and start it again
                                               (reset) or the next one (skip)
       teleop eval --profile PATH [--model PATH] [--operators ..] [--gammas ..]
                   [--autonomous] [--episodes N] [--seed N] [--out DIR]
                                               success, effort and alignment per cell
       teleop learn --profile PATH --out DIR [--human-episodes N] [--round-episodes N]
                    [--gammas ..] [--validation-episodes N] [--eval-episodes N] [--epochs N]
                                               joint-learning rounds of rising gamma (resumable)
       teleop report --out DIR [--profiles P,..] [--demos N] [--eval-episodes N]
                     [--base-episodes N] [--extra-episodes N] [--epochs N] [--rate-hz HZ] [--jobs N]
                                               the paper's Tables I-III, Figs. 1 and 4 (resumable)

run options (each overrides the profile):
  --episodes N          stop after N episodes (0: until Ctrl-C)
  --seed N              run seed
  --operator NAME       skilled | unskilled
  --mode NAME           fixed-rate | lockstep
  --rate-hz HZ          tick rate
  --dataset DIR         dataset directory
  --gamma G             control ratio in [0, 1]
  --model PATH          agent model file
  --bootstrap-episodes N  human-only episodes to collect and train on when
                        the model file is missing (0: the model must exist)
  --no-agent            human-only: no model, no assist, gamma 0
  --runs-dir DIR        parent of the run directory
  --duration-s SECONDS  stop after this long of ticking (0: no limit)
  --prefix NAME         iceoryx2 prefix of the run (default: unique per run)
  --quiet               no live status line, only the final summary";

/// Profile fields the command line can override.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--episodes`.
    pub episodes: Option<u64>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--operator`.
    pub operator: Option<OperatorSkill>,
    /// `--mode`.
    pub mode: Option<ClockModeSetting>,
    /// `--rate-hz`.
    pub rate_hz: Option<f64>,
    /// `--dataset`.
    pub dataset: Option<PathBuf>,
    /// `--runs-dir`.
    pub runs_dir: Option<PathBuf>,
    /// `--gamma`.
    pub gamma: Option<f32>,
    /// `--model`.
    pub model: Option<PathBuf>,
    /// `--bootstrap-episodes`.
    pub bootstrap_episodes: Option<u64>,
    /// `--no-agent` (applied after the agent options).
    pub no_agent: bool,
}

impl Overrides {
    /// Applies the overrides and re-validates.
    pub fn apply(&self, profile: &mut Profile) -> Result<()> {
        if let Some(v) = self.episodes {
            profile.episodes = v;
        }
        if let Some(v) = self.seed {
            profile.seed = v;
        }
        if let Some(v) = self.operator {
            profile.operator.profile = v;
        }
        if let Some(v) = self.mode {
            profile.clock.mode = v;
        }
        if let Some(v) = self.rate_hz {
            profile.clock.rate_hz = v;
        }
        if let Some(v) = &self.dataset {
            profile.recorder.dataset = v.clone();
        }
        if let Some(v) = &self.runs_dir {
            profile.logging.runs_dir = v.clone();
        }
        if let Some(v) = self.gamma {
            profile.agent.gamma = v;
        }
        if let Some(v) = &self.model {
            profile.agent.model = Some(v.clone());
        }
        if let Some(v) = self.bootstrap_episodes {
            profile.agent.bootstrap_episodes = v;
        }
        if self.no_agent {
            profile.agent.model = None;
            profile.agent.bootstrap_episodes = 0;
            profile.agent.gamma = 0.0;
        }
        profile
            .validate()
            .context("after applying the command-line overrides")?;
        Ok(())
    }
}

/// The value of option `name` as a count of at least 1.
pub fn count(value: &str, name: &str) -> Result<u64> {
    let n: u64 = value
        .parse()
        .with_context(|| format!("{name} takes a count, got {value:?}"))?;
    anyhow::ensure!(n > 0, "{name} must be at least 1");
    Ok(n)
}

/// A parsed `teleop` command line.
#[derive(Debug, Clone, PartialEq)]
pub enum LaunchArgs {
    /// Run the joint-learning rounds (`teleop learn`).
    Learn(crate::learn::LearnArgs),
    /// Run the paper's experiments into a report (`teleop report`).
    Report(crate::report::ReportArgs),
    /// Evaluate a policy or shared-control mode in process
    /// (`teleop_experiment::eval_cli`).
    Eval {
        /// The arguments after `eval`.
        args: Vec<String>,
    },
    /// Start the group.
    Run {
        /// The profile file.
        profile: PathBuf,
        /// Overrides of its fields.
        overrides: Overrides,
        /// iceoryx2 prefix, if given.
        prefix: Option<String>,
        /// Stop after this long of ticking.
        duration: Option<std::time::Duration>,
        /// No live status line.
        quiet: bool,
    },
    /// Validate a profile and print it resolved.
    Check {
        /// The profile file.
        profile: PathBuf,
    },
    /// Change gamma of the running group under an iceoryx2 prefix.
    SetGamma {
        /// The run's iceoryx2 prefix (printed by `teleop run`).
        prefix: String,
        /// The new control ratio.
        gamma: f32,
    },
    /// Pause, resume, reset or skip in the running group under an
    /// iceoryx2 prefix.
    Control {
        /// The run's iceoryx2 prefix (printed by `teleop run`).
        prefix: String,
        /// What to do.
        action: shared_types::RunAction,
    },
    /// Replace the driver of the running group under an iceoryx2 prefix.
    SwapDriver {
        /// The run's iceoryx2 prefix (printed by `teleop run`).
        prefix: String,
        /// The driver kind to run from now on.
        driver: DriverKind,
    },
}

impl LaunchArgs {
    /// Parses the arguments after the program name.
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self> {
        let mut args = args.into_iter();
        let command = args
            .next()
            .with_context(|| format!("missing command\n{USAGE}"))?;
        if command == "set-gamma" {
            return Self::parse_set_gamma(args);
        }
        if command == "swap-driver" {
            return Self::parse_swap_driver(args);
        }
        if command == "control" {
            return Self::parse_control(args);
        }
        if command == "learn" {
            return Ok(LaunchArgs::Learn(crate::learn::LearnArgs::parse(args)?));
        }
        if command == "report" {
            return Ok(LaunchArgs::Report(crate::report::ReportArgs::parse(args)?));
        }
        if command == "eval" {
            return Ok(LaunchArgs::Eval {
                args: args.collect(),
            });
        }
        let mut profile = None;
        let mut overrides = Overrides::default();
        let mut prefix = None;
        let mut quiet = false;
        let mut duration = None;
        while let Some(arg) = args.next() {
            let mut value = || {
                args.next()
                    .with_context(|| format!("{arg} needs a value\n{USAGE}"))
            };
            match arg.as_str() {
                "--profile" => profile = Some(PathBuf::from(value()?)),
                "--episodes" => {
                    overrides.episodes = Some(value()?.parse().context("--episodes takes a count")?)
                }
                "--seed" => {
                    overrides.seed = Some(value()?.parse().context("--seed takes an integer")?)
                }
                "--operator" => {
                    overrides.operator = Some(match value()?.as_str() {
                        "skilled" => OperatorSkill::Skilled,
                        "unskilled" => OperatorSkill::Unskilled,
                        other => {
                            bail!("--operator: unknown profile {other:?} (skilled, unskilled)")
                        }
                    })
                }
                "--mode" => {
                    overrides.mode = Some(match value()?.as_str() {
                        "fixed-rate" => ClockModeSetting::FixedRate,
                        "lockstep" => ClockModeSetting::Lockstep,
                        other => bail!("--mode: unknown mode {other:?} (fixed-rate, lockstep)"),
                    })
                }
                "--rate-hz" => {
                    overrides.rate_hz = Some(value()?.parse().context("--rate-hz takes a number")?)
                }
                "--dataset" => overrides.dataset = Some(PathBuf::from(value()?)),
                "--runs-dir" => overrides.runs_dir = Some(PathBuf::from(value()?)),
                "--gamma" => {
                    overrides.gamma = Some(value()?.parse().context("--gamma takes a number")?)
                }
                "--model" => overrides.model = Some(PathBuf::from(value()?)),
                "--bootstrap-episodes" => {
                    overrides.bootstrap_episodes = Some(
                        value()?
                            .parse()
                            .context("--bootstrap-episodes takes a count")?,
                    )
                }
                "--no-agent" => overrides.no_agent = true,
                "--prefix" => prefix = Some(value()?),
                "--duration-s" => {
                    let s: f64 = value()?.parse().context("--duration-s takes seconds")?;
                    if !(s.is_finite() && s >= 0.0) {
                        bail!("--duration-s must be a non-negative number of seconds");
                    }
                    duration = (s > 0.0).then(|| std::time::Duration::from_secs_f64(s));
                }
                "--quiet" => quiet = true,
                "-h" | "--help" => bail!("{USAGE}"),
                other => bail!("unknown argument {other:?}\n{USAGE}"),
            }
        }
        let profile = profile.with_context(|| format!("missing --profile\n{USAGE}"))?;
        match command.as_str() {
            "run" => Ok(LaunchArgs::Run {
                profile,
                overrides,
                prefix,
                quiet,
                duration,
            }),
            "check" => Ok(LaunchArgs::Check { profile }),
            other => bail!("unknown command {other:?}\n{USAGE}"),
        }
    }

    /// `--prefix NAME VALUE` (in any order) of the commands that steer a
    /// running group.
    fn prefix_and_value(
        command: &str,
        what: &str,
        mut args: impl Iterator<Item = String>,
    ) -> Result<(String, String)> {
        let mut prefix = None;
        let mut value = None;
        while let Some(arg) = args.next() {
            if arg == "--prefix" {
                prefix = Some(
                    args.next()
                        .with_context(|| format!("--prefix needs a value\n{USAGE}"))?,
                );
            } else if value.is_none() {
                value = Some(arg);
            } else {
                bail!("{command}: unexpected argument {arg:?}\n{USAGE}");
            }
        }
        Ok((
            prefix.with_context(|| format!("{command} needs --prefix\n{USAGE}"))?,
            value.with_context(|| format!("{command} needs {what}\n{USAGE}"))?,
        ))
    }

    fn parse_set_gamma(args: impl Iterator<Item = String>) -> Result<Self> {
        let (prefix, value) = Self::prefix_and_value("set-gamma", "a gamma", args)?;
        let gamma: f32 = value
            .parse()
            .with_context(|| format!("set-gamma: {value:?} is not a number\n{USAGE}"))?;
        if !shared_types::is_valid_gamma(gamma) {
            bail!("set-gamma: gamma {gamma} is outside [0, 1]");
        }
        Ok(LaunchArgs::SetGamma { prefix, gamma })
    }

    fn parse_control(args: impl Iterator<Item = String>) -> Result<Self> {
        let (prefix, value) =
            Self::prefix_and_value("control", "an action (pause, resume, reset, skip)", args)?;
        use shared_types::RunAction;
        let action = [
            RunAction::Pause,
            RunAction::Resume,
            RunAction::ResetEpisode,
            RunAction::SkipEpisode,
        ]
        .into_iter()
        .find(|a| a.name() == value)
        .with_context(|| {
            format!("control: unknown action {value:?} (pause, resume, reset, skip)\n{USAGE}")
        })?;
        Ok(LaunchArgs::Control { prefix, action })
    }

    fn parse_swap_driver(args: impl Iterator<Item = String>) -> Result<Self> {
        let (prefix, value) =
            Self::prefix_and_value("swap-driver", "a driver (sim, hardware)", args)?;
        let driver = match value.as_str() {
            "sim" => DriverKind::Sim,
            "hardware" => DriverKind::Hardware,
            other => bail!("swap-driver: unknown driver {other:?} (sim, hardware)\n{USAGE}"),
        };
        Ok(LaunchArgs::SwapDriver { prefix, driver })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<LaunchArgs> {
        LaunchArgs::parse(s.split_whitespace().map(String::from))
    }

    #[test]
    fn run_with_overrides() {
        let a =
            parse("run --profile p.toml --episodes 3 --operator unskilled --mode lockstep --quiet")
                .expect("ok");
        let LaunchArgs::Run {
            profile,
            overrides,
            quiet,
            ..
        } = a
        else {
            panic!("not run")
        };
        assert_eq!(profile, PathBuf::from("p.toml"));
        assert_eq!(overrides.episodes, Some(3));
        assert_eq!(overrides.operator, Some(OperatorSkill::Unskilled));
        assert!(quiet);
        let mut p = Profile::default();
        overrides.apply(&mut p).expect("valid");
        assert_eq!((p.episodes, p.clock.mode), (3, ClockModeSetting::Lockstep));
    }

    #[test]
    fn set_gamma_takes_a_prefix_and_a_ratio() {
        let a = parse("set-gamma --prefix tlp1_ 0.5").expect("ok");
        assert_eq!(
            a,
            LaunchArgs::SetGamma {
                prefix: "tlp1_".into(),
                gamma: 0.5
            }
        );
        for bad in [
            "set-gamma 0.5",
            "set-gamma --prefix p",
            "set-gamma --prefix p 1.5",
            "set-gamma --prefix p x",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn control_takes_a_prefix_and_an_action() {
        assert_eq!(
            parse("control --prefix p reset").expect("ok"),
            LaunchArgs::Control {
                prefix: "p".into(),
                action: shared_types::RunAction::ResetEpisode
            }
        );
        for bad in [
            "control --prefix p",
            "control pause",
            "control --prefix p stop",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn agent_options_and_no_agent() {
        let LaunchArgs::Run { overrides, .. } =
            parse("run --profile p --gamma 0.25 --model m.safetensors --bootstrap-episodes 7")
                .expect("ok")
        else {
            panic!("not run")
        };
        let mut p = Profile::default();
        overrides.apply(&mut p).expect("valid");
        assert_eq!(p.agent.gamma, 0.25);
        assert_eq!(p.agent.bootstrap_episodes, 7);
        assert_eq!(p.agent.model, Some(PathBuf::from("m.safetensors")));
        let LaunchArgs::Run { overrides, .. } =
            parse("run --profile p --model m.safetensors --no-agent").expect("ok")
        else {
            panic!("not run")
        };
        overrides.apply(&mut p).expect("valid");
        assert_eq!((p.agent.model, p.agent.bootstrap_episodes), (None, 0));
        let LaunchArgs::Run { overrides, .. } = parse("run --profile p --gamma 2").expect("ok")
        else {
            panic!("not run")
        };
        let e = overrides.apply(&mut Profile::default()).expect_err("range");
        assert!(format!("{e:#}").contains("agent.gamma"), "{e:#}");
    }

    #[test]
    fn swap_driver_takes_a_prefix_and_a_driver_kind() {
        assert_eq!(
            parse("swap-driver --prefix tlp1_ hardware").expect("ok"),
            LaunchArgs::SwapDriver {
                prefix: "tlp1_".into(),
                driver: DriverKind::Hardware
            }
        );
        for bad in [
            "swap-driver sim",
            "swap-driver --prefix p",
            "swap-driver --prefix p mars",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn bad_arguments_are_named() {
        for (line, needle) in [
            ("run", "missing --profile"),
            ("fly --profile p", "unknown command"),
            ("run --profile p --episodes x", "--episodes"),
            ("run --profile p --operator expert", "expert"),
            ("run --profile p --bogus", "--bogus"),
        ] {
            let e = parse(line).expect_err(line);
            assert!(format!("{e:#}").contains(needle), "{line}: {e:#}");
        }
        let mut p = Profile::default();
        let e = Overrides {
            rate_hz: Some(5000.0),
            ..Overrides::default()
        }
        .apply(&mut p)
        .expect_err("range");
        assert!(format!("{e:#}").contains("clock.rate-hz"), "{e:#}");
    }
}
