//! `teleop`: start the process group from a profile (`teleop run`) or
//! check a profile (`teleop check`).

use anyhow::Result;
use teleop_launcher::{LaunchArgs, launch};
use teleop_runtime::Profile;

fn main() -> Result<()> {
    match LaunchArgs::parse(std::env::args().skip(1))? {
        LaunchArgs::SetGamma { prefix, gamma } => {
            let tick = teleop_launcher::run::set_gamma(&prefix, gamma)?;
            eprintln!("gamma {gamma} in force under {prefix} from tick {tick}");
            Ok(())
        }
        LaunchArgs::Check { profile } => {
            let p = Profile::load(&profile)?;
            print!("{}", p.to_toml_string());
            eprintln!("{}: valid", profile.display());
            Ok(())
        }
        LaunchArgs::Run {
            profile,
            overrides,
            prefix,
            quiet,
            duration,
        } => {
            let summary = launch(&profile, &overrides, prefix, quiet, duration)?;
            println!("{}", summary.report());
            if summary.ended.starts_with("failed") {
                std::process::exit(1);
            }
            Ok(())
        }
    }
}
