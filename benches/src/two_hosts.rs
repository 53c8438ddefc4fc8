//! Two hosts on one machine, for the pipeline bench's two-host case and the
//! two-host tests: two network namespaces joined by a veth pair (the main
//! host at 10.77.x.1, the robot's at 10.77.x.2), commands run inside one,
//! the link's certificates and the `[link]` section that spreads a profile
//! over them, the driver on the robot's host. Both namespaces share the
//! machine's CLOCK_MONOTONIC, so stage stamps of the two hosts compare
//! directly (on two real machines they would not).
//!
//! Making the namespaces needs root (CAP_NET_ADMIN) and `ip` (iproute2);
//! the link needs `teleop-link` in cargo's bin directory (`tests/run.sh`
//! installs it).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

use anyhow::{Context, Result, bail};
use shared_types::Stage;
use shared_types::graph::Role;

/// The roles the linked profile plays on the robot's host.
pub const REMOTE_ROLES: [Role; 1] = [Role::Driver];

/// The environment variable that names another tunnel program for the
/// two-host tests (`iox2-link-tunnel-zenoh`, iceoryx2's own, to measure
/// against teleop-link).
pub const TUNNEL_ENV: &str = "TELEOP_LINK_TUNNEL";

/// The port the main host's link listens on (in its own namespace).
const LINK_PORT: u16 = 7447;

/// Pairs of hosts made by this process so far (names unique per process).
static PAIRS: AtomicU32 = AtomicU32::new(0);

/// Two network namespaces joined by a veth pair: the main host and the
/// robot's. Dropping it kills what still runs in them and removes both
/// (and with them the pair).
#[derive(Debug)]
pub struct Hosts {
    /// The main host's namespace.
    pub main: String,
    /// The robot host's namespace.
    pub robot: String,
    /// The main host's address on the pair (its link listens there).
    pub main_address: String,
    /// The robot's end of the veth pair (in its namespace): set it down to
    /// cut the network.
    pub veth_robot: String,
}

impl Hosts {
    /// Makes a fresh pair, named after this process (`tlh_m<pid>_<n>`,
    /// `tlh_r<pid>_<n>`). What was made before a failing step is removed.
    pub fn create() -> Result<Self> {
        let n = PAIRS.fetch_add(1, Ordering::Relaxed);
        let id = std::process::id();
        let (main, robot) = (format!("tlh_m{id}_{n}"), format!("tlh_r{id}_{n}"));
        // Interface names have at most 15 bytes.
        let (veth_main, veth_robot) = (format!("tlm{id}{n}"), format!("tlr{id}{n}"));
        let subnet = (id * 2 + n) % 250;
        // Made before the first `ip`, so a failed step drops (removes) it.
        let hosts = Self {
            main: main.clone(),
            robot: robot.clone(),
            main_address: format!("10.77.{subnet}.1"),
            veth_robot: veth_robot.clone(),
        };
        ip(&["netns", "add", &main])?;
        ip(&["netns", "add", &robot])?;
        ip(&[
            "link",
            "add",
            &veth_main,
            "netns",
            &main,
            "type",
            "veth",
            "peer",
            "name",
            &veth_robot,
            "netns",
            &robot,
        ])?;
        for (ns, dev, address) in [
            (&main, &veth_main, format!("10.77.{subnet}.1/30")),
            (&robot, &veth_robot, format!("10.77.{subnet}.2/30")),
        ] {
            ip(&["-n", ns, "addr", "add", &address, "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(hosts)
    }

    /// `command` (its program, arguments, environment and directory) run
    /// inside namespace `ns` by `ip netns exec`, which execs it: the child's
    /// pid is the program's. Its stdio is not copied (a `Command` does not
    /// say what it was given): set it on the result.
    pub fn inside(ns: &str, command: &Command) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(command.get_program());
        c.args(command.get_args());
        for (key, value) in command.get_envs() {
            if let Some(value) = value {
                c.env(key, value);
            }
        }
        if let Some(dir) = command.get_current_dir() {
            c.current_dir(dir);
        }
        c
    }

    /// The endpoint the main host's link listens on.
    pub fn endpoint(&self) -> String {
        format!("tls/{}:{LINK_PORT}", self.main_address)
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // What a failed run left in them (processes outlive their
        // namespace's name), then the namespaces: deleting one deletes its
        // end of the veth pair, and the pair.
        for ns in [&self.main, &self.robot] {
            if let Ok(out) = Command::new("ip").args(["netns", "pids", ns]).output() {
                for pid in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                    if let Ok(pid) = pid.parse::<libc::pid_t>() {
                        // SAFETY: kill(2) on a pid `ip` listed in our namespace.
                        unsafe { libc::kill(pid, libc::SIGKILL) };
                    }
                }
            }
        }
        for ns in [&self.main, &self.robot] {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
    }
}

/// Runs `ip ARGS`; its stderr in the error when it fails.
pub fn ip(args: &[&str]) -> Result<()> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .context("running ip (iproute2)")?;
    if !out.status.success() {
        bail!(
            "ip {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

/// Checks that this process can make [`Hosts`]: it runs as root and `ip`
/// is on `PATH`.
pub fn check_can_create() -> Result<()> {
    // SAFETY: geteuid(2) cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        bail!("two hosts need root: the network namespaces and the veth pair need CAP_NET_ADMIN");
    }
    if find_program(Path::new("ip")).is_none() {
        bail!("two hosts need `ip`, which is not on PATH (Debian's iproute2)");
    }
    Ok(())
}

use teleop_runtime::programs::cargo_bin;
pub use teleop_runtime::programs::find_program;

/// teleop-link as `tests/run.sh` installs it, in cargo's bin directory.
pub fn installed_link_program() -> Result<PathBuf> {
    let path = cargo_bin()
        .context("neither CARGO_HOME nor HOME is set: cannot find teleop-link")?
        .join("teleop-link");
    if !path.is_file() {
        bail!(
            "teleop-link is not installed at {} (tests/run.sh installs it: cargo install --locked --path services/link)",
            path.display()
        );
    }
    Ok(path)
}

/// The tunnel program [`TUNNEL_ENV`] names, if it is set (else the
/// profile's default, teleop-link).
pub fn tunnel_from_env() -> Option<PathBuf> {
    std::env::var_os(TUNNEL_ENV).map(PathBuf::from)
}

/// Makes the link's certificates for a main host at `address` with
/// `teleop link-certs` (`teleop` the launcher binary) into
/// `dir/link-certs`; that directory.
pub fn link_certificates(teleop: &Path, dir: &Path, address: &str) -> Result<PathBuf> {
    let out = dir.join("link-certs");
    let made = Command::new(teleop)
        .args(["link-certs", "--out"])
        .arg(&out)
        .args(["--main-address", address])
        .output()
        .with_context(|| format!("running {} link-certs", teleop.display()))?;
    if !made.status.success() {
        bail!(
            "{} link-certs failed ({}): {}",
            teleop.display(),
            made.status,
            String::from_utf8_lossy(&made.stderr).trim()
        );
    }
    Ok(out)
}

/// The `[link]` section of a profile over [`Hosts`]: the driver on the
/// robot's host (`remote = ["driver"]`, on a line of its own), the main
/// host's link listening at `address` over mutual TLS with `certificates`,
/// and `tunnel` when given (else the default, teleop-link).
pub fn link_section(address: &str, certificates: &Path, tunnel: Option<&Path>) -> String {
    let remote: Vec<String> = REMOTE_ROLES
        .iter()
        .map(|r| format!("\"{}\"", r.name()))
        .collect();
    let mut text = format!(
        "[link]\nremote = [{}]\nendpoint = \"tls/{address}:{LINK_PORT}\"\ncertificates = {}\n",
        remote.join(", "),
        toml_string(&certificates.to_string_lossy())
    );
    if let Some(tunnel) = tunnel {
        text.push_str(&format!(
            "tunnel = {}\n",
            toml_string(&tunnel.to_string_lossy())
        ));
    }
    text
}

/// `text` as a TOML basic string.
fn toml_string(text: &str) -> String {
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The role that stamps `stage` (the stage's process): the host it runs on
/// decides on which side of the link the stamp is made.
pub fn stamped_by(stage: Stage) -> Role {
    match stage {
        Stage::Tick => Role::Clock,
        Stage::Observation | Stage::CommandReceived => Role::Driver,
        Stage::OperatorInput => Role::Operator,
        Stage::HumanAction | Stage::AssistRequest | Stage::Command => Role::IkBlend,
        Stage::AssistReply => Role::Assist,
    }
}

/// Whether `hop` (a stage breakdown's `from->to`, by stage names) crosses
/// between the hosts: its two stages are stamped on different hosts when
/// `remote` plays on the other. None for a name that is not two stages.
pub fn hop_crosses(hop: &str, remote: &[Role]) -> Option<bool> {
    let stage = |name: &str| Stage::ALL.into_iter().find(|s| s.name() == name);
    let (from, to) = hop.split_once("->")?;
    let elsewhere = |s: Stage| remote.contains(&stamped_by(s));
    Some(elsewhere(stage(from)?) != elsewhere(stage(to)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hops_to_and_from_the_driver_cross() {
        let crosses = |hop| hop_crosses(hop, &REMOTE_ROLES);
        assert_eq!(crosses("tick->observation"), Some(true));
        assert_eq!(crosses("observation->operator_input"), Some(true));
        assert_eq!(crosses("command->command_received"), Some(true));
        assert_eq!(crosses("operator_input->human_action"), Some(false));
        assert_eq!(crosses("human_action->command"), Some(false));
        assert_eq!(crosses("tick->nowhere"), None);
        assert_eq!(crosses("tick"), None);
    }

    #[test]
    fn the_link_section_names_the_driver_on_a_line_of_its_own() {
        let text = link_section(
            "10.77.1.1",
            Path::new("/tmp/a \"b\"/certs"),
            Some(Path::new("iox2-link-tunnel-zenoh")),
        );
        assert_eq!(
            text,
            "[link]\nremote = [\"driver\"]\nendpoint = \"tls/10.77.1.1:7447\"\n\
             certificates = \"/tmp/a \\\"b\\\"/certs\"\ntunnel = \"iox2-link-tunnel-zenoh\"\n"
        );
    }
}
