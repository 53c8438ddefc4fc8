//! `[link]`: a group spread over two hosts, joined by iceoryx2's zenoh
//! link tunnel (`iox2-link-tunnel-zenoh`, crate
//! `iceoryx2-integrations-zenoh-link-tunnel-cli`).
//!
//! Both hosts run `teleop run` on the same profile: the main host plays
//! every role but those in `remote`, the other host (`teleop run
//! --remote`) plays exactly those. The main host's tunnel listens on
//! `endpoint`, the other host's connects to it.
//!
//! ```
//! use teleop_profile::Profile;
//! use shared_types::graph::Role;
//!
//! let text = "[link]\nremote = [\"driver\"]\nendpoint = \"tcp/10.77.0.1:7447\"\n";
//! let p = Profile::from_toml_str(text)?;
//! assert!(p.link.plays_here(Role::Clock) && !p.link.plays_here(Role::Driver));
//! # Ok::<(), teleop_profile::ProfileError>(())
//! ```

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use shared_types::graph::Role;
use teleop_runtime::InvalidSetting;

/// Which of the two hosts this one is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkSide {
    /// Plays every role but `link.remote`; its tunnel listens.
    #[default]
    Main,
    /// Plays the roles in `link.remote`; its tunnel connects (`teleop run --remote`).
    Remote,
}

/// `[link]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct LinkSettings {
    /// Roles played on the other host, by name (`driver`, `operator`,
    /// `ik-blend`, `assist`, `recorder`, `console`, `clock`); empty: the
    /// whole group on this host and no tunnel.
    pub remote: Vec<String>,
    /// Which host this is (`teleop run --remote` sets `remote`).
    pub side: LinkSide,
    /// The zenoh endpoint the main host's tunnel listens on and the other
    /// host's connects to: `tls/ADDRESS:PORT` with `certificates`, else
    /// `tcp/` or `udp/` (neither authenticated nor encrypted: a trusted
    /// network only).
    pub endpoint: String,
    /// The link's certificates (`teleop link-certs`): a directory (relative:
    /// from where `teleop run` starts) with the link's `ca.pem` and this
    /// host's `main.pem` + `main.key` or `remote.pem` + `remote.key`. With them the hosts authenticate each
    /// other (mutual TLS), the link is encrypted, and each host accepts
    /// from the other only the services the other's roles publish.
    pub certificates: Option<PathBuf>,
    /// The tunnel program (a name on `PATH` or a path): `teleop-link`
    /// (tests/run.sh installs it), or iceoryx2's own
    /// `iox2-link-tunnel-zenoh` (slower: a discovery cycle per wake-up).
    pub tunnel: PathBuf,
    /// How often each stage looks at its inboxes without being woken (ms):
    /// the tunnel can deliver a wake-up before its sample (see
    /// `teleop_runtime::ipc::set_link_poll`), and this bounds what that
    /// costs. 1..=100.
    pub stage_poll_ms: u64,
}

/// The link program's name, as `cargo install --path services/link` puts it.
pub const TUNNEL_PROGRAM: &str = "teleop-link";

/// iceoryx2's own tunnel program, which takes other arguments.
pub const IOX2_TUNNEL_PROGRAM: &str = "iox2-link-tunnel-zenoh";

impl Default for LinkSettings {
    fn default() -> Self {
        Self {
            remote: Vec::new(),
            side: LinkSide::Main,
            endpoint: "tcp/127.0.0.1:7447".to_owned(),
            certificates: None,
            tunnel: PathBuf::from(TUNNEL_PROGRAM),
            stage_poll_ms: 5,
        }
    }
}

/// The roles that may play on the other host: the loop's stages and the
/// console (the robot emulator goes with the driver, the launcher runs on
/// both hosts).
fn may_be_remote(role: Role) -> bool {
    role.is_stage() || role == Role::Console
}

impl LinkSettings {
    /// Whether the group spans two hosts.
    pub fn is_linked(&self) -> bool {
        !self.remote.is_empty()
    }

    /// The roles in `remote` (names validated by [`Self::validate`]).
    pub fn remote_roles(&self) -> Vec<Role> {
        self.remote.iter().filter_map(|n| Role::named(n)).collect()
    }

    /// Whether `role` plays on this host. The robot emulator plays where
    /// the driver does; the launcher on every host.
    pub fn plays_here(&self, role: Role) -> bool {
        let role = match role {
            Role::Robot => Role::Driver,
            Role::Launcher => return true,
            other => other,
        };
        let remote = self.remote_roles().contains(&role);
        remote == (self.side == LinkSide::Remote)
    }

    /// Checks the role names and the endpoint's form.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        for name in &self.remote {
            match Role::named(name) {
                Some(role) if may_be_remote(role) => {}
                _ => {
                    return Err(InvalidSetting::new(
                        "link.remote",
                        format!(
                            "{name:?} is not a role that can play on another host; those are: {}",
                            Role::ALL
                                .iter()
                                .filter(|r| may_be_remote(**r))
                                .map(|r| r.name())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
            }
        }
        if self.side == LinkSide::Remote && !self.is_linked() {
            return Err(InvalidSetting::new(
                "link.side",
                "this host is the remote one but link.remote names no role for it to play",
            ));
        }
        let protocols: &[&str] = if self.certificates.is_some() {
            &["tls"]
        } else {
            &["tcp", "udp"]
        };
        let valid_endpoint = self.endpoint.split_once('/').is_some_and(|(proto, addr)| {
            protocols.contains(&proto)
                && addr
                    .rsplit_once(':')
                    .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok())
        });
        if !valid_endpoint {
            return Err(InvalidSetting::new(
                "link.endpoint",
                if self.certificates.is_some() {
                    format!(
                        "{:?}: with link.certificates the endpoint is \"tls/ADDRESS:PORT\"",
                        self.endpoint
                    )
                } else {
                    format!(
                        "{:?} is not a zenoh endpoint like \"tcp/10.0.0.1:7447\" (tcp or udp; tls \
                         with link.certificates)",
                        self.endpoint
                    )
                },
            ));
        }
        if !(1..=100).contains(&self.stage_poll_ms) {
            return Err(InvalidSetting::new(
                "link.stage-poll-ms",
                format!("{} is outside 1..=100", self.stage_poll_ms),
            ));
        }
        if self.tunnel.as_os_str().is_empty() {
            return Err(InvalidSetting::new("link.tunnel", "is empty"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linked(remote: &[&str], side: LinkSide) -> LinkSettings {
        LinkSettings {
            remote: remote.iter().map(|s| (*s).to_owned()).collect(),
            side,
            ..LinkSettings::default()
        }
    }

    #[test]
    fn each_role_plays_on_exactly_one_host() {
        let main = linked(&["driver"], LinkSide::Main);
        let robot = linked(&["driver"], LinkSide::Remote);
        for role in Role::ALL {
            if role == Role::Launcher {
                assert!(main.plays_here(role) && robot.plays_here(role));
            } else {
                assert_ne!(main.plays_here(role), robot.plays_here(role), "{role}");
            }
        }
        assert!(
            robot.plays_here(Role::Robot),
            "the emulator goes with the driver"
        );
        let one_host = LinkSettings::default();
        assert!(Role::ALL.iter().all(|&r| one_host.plays_here(r)));
    }

    #[test]
    fn bad_roles_and_endpoints_are_named() {
        let e = linked(&["launcher"], LinkSide::Main)
            .validate()
            .unwrap_err();
        assert!(e.to_string().contains("link.remote") && e.to_string().contains("driver"));
        let e = linked(&["drivr"], LinkSide::Main).validate().unwrap_err();
        assert!(e.to_string().contains("\"drivr\""));
        let e = linked(&[], LinkSide::Remote).validate().unwrap_err();
        assert!(e.to_string().contains("link.side"));
        for bad in [
            "10.0.0.1:7447",
            "tcp/10.0.0.1",
            "http/a:1",
            "tcp/:7447",
            "tcp/a:99999",
        ] {
            let s = LinkSettings {
                endpoint: bad.to_owned(),
                ..linked(&["driver"], LinkSide::Main)
            };
            assert!(s.validate().is_err(), "{bad}");
        }
        let tls_without = LinkSettings {
            endpoint: "tls/10.0.0.1:7447".to_owned(),
            ..linked(&["driver"], LinkSide::Main)
        };
        assert!(tls_without.validate().is_err(), "tls needs certificates");
        let with = LinkSettings {
            certificates: Some("certs".into()),
            ..tls_without.clone()
        };
        assert!(with.validate().is_ok());
        let plain_with = LinkSettings {
            endpoint: "tcp/10.0.0.1:7447".to_owned(),
            ..with
        };
        let e = plain_with.validate().unwrap_err().to_string();
        assert!(e.contains("tls/ADDRESS:PORT"), "{e}");
        assert!(
            linked(&["driver", "operator"], LinkSide::Main)
                .validate()
                .is_ok()
        );
    }
}
