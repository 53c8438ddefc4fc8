//! The console's login for a run: a fresh secret in the run directory
//! (owner-only), and the one line that tells the person where to open the
//! console and with what.

use std::path::Path;

use anyhow::{Context, Result};
use teleop_console::auth::{SECRET_FILE, Secret};
use teleop_profile::Profile;

/// Tells the person where the console of `profile` is; with a login and no
/// `console.secret-file`, first makes this run's secret in `run_dir`.
pub fn announce(profile: &Profile, run_dir: &Path) -> Result<()> {
    let console = &profile.console;
    let scheme = if console.tls { "https" } else { "http" };
    let url = format!("{scheme}://{}/", console.bind);
    if !console.login {
        eprintln!("teleop: console at {url} (open it in a browser)");
        return Ok(());
    }
    if console.secret_file.is_some() {
        eprintln!("teleop: console at {url}, with the secret of console.secret-file");
        return Ok(());
    }
    let path = run_dir.join(SECRET_FILE);
    // One secret per run: a reused run directory gets a new one.
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing the old {}", path.display()));
        }
        _ => {}
    }
    let secret = Secret::generate();
    secret.write_owner_only(&path)?;
    eprintln!(
        "teleop: console at {url}, secret {} (also in {}, readable by you only)",
        secret.expose(),
        path.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_with_a_login_gets_a_fresh_owner_only_secret() {
        let dir = tempfile::tempdir().expect("dir");
        let mut profile = Profile::default();
        profile.console.enabled = true;
        profile.console.login = true;
        announce(&profile, dir.path()).expect("announced");
        let path = dir.path().join(SECRET_FILE);
        let first = Secret::read(&path).expect("a secret");
        announce(&profile, dir.path()).expect("again");
        assert_ne!(Secret::read(&path).expect("a secret"), first, "one per run");
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&path).expect("meta").permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
    }
}
