//! Which processes a profile's group has, in the order they start: the
//! graph's start order ([`shared_types::graph::start_order`]) for the
//! profile's optional members, each role played by its process.

use shared_types::DriverKind;
use shared_types::graph::{Process, Role};
use teleop_profile::{DriverSetting, Profile};

/// Whether `profile` runs the assist process: whenever it names a model,
/// so gamma can be raised from 0 while running (ik-blend only asks the
/// agent while gamma > 0).
pub fn wants_assist(profile: &Profile) -> bool {
    profile.group_options().assist
}

/// The driver kind `profile` starts with.
pub fn driver_kind(profile: &Profile) -> DriverKind {
    match profile.driver.kind {
        DriverSetting::Sim => DriverKind::Sim,
        DriverSetting::Hardware => DriverKind::Hardware,
    }
}

/// The process that plays `role` when the driver is of kind `driver`.
fn process_of(role: Role, driver: DriverKind) -> Option<Process> {
    match role {
        Role::Driver => Some(Process::driver(driver)),
        other => other.processes().first().copied(),
    }
}

/// The processes of `profile`'s group in start order: consumers first, the
/// clock last (stopped in the reverse order).
/// With `[operator] source = "external"` another program plays the
/// operator: the role stays in the graph (the clock waits for its
/// publisher) but no process of the group plays it. In a group over two
/// hosts (`[link]`), only the roles that play on this host.
pub fn processes_of(profile: &Profile) -> Vec<Process> {
    let driver = driver_kind(profile);
    let outside = profile.roles_played_outside();
    profile
        .group_options()
        .start_order()
        .into_iter()
        .filter(|role| !outside.contains(role))
        .filter(|&role| profile.link.plays_here(role))
        .filter_map(|role| process_of(role, driver))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::path::PathBuf;

    fn names(profile: &Profile) -> Vec<Process> {
        processes_of(profile)
    }

    #[test]
    fn the_assist_starts_after_ik_blend_whenever_a_model_is_set() {
        let mut p = Profile::default();
        assert!(!names(&p).contains(&Process::Assist));
        p.agent.model = Some(PathBuf::from("agent.safetensors"));
        // With a model the assist runs even at gamma 0: gamma can be raised live.
        assert_eq!(
            names(&p),
            [
                Process::Recorder,
                Process::IkBlend,
                Process::Assist,
                Process::Operator,
                Process::DriverSim,
                Process::Clock
            ]
        );
        p.agent.model = None;
        assert!(!names(&p).contains(&Process::Assist), "no model, no assist");
    }

    #[test]
    fn an_external_operator_is_no_process_of_the_group() {
        let mut p = Profile::default();
        p.operator.source = teleop_profile::OperatorInputSource::External;
        assert_eq!(
            names(&p),
            [
                Process::Recorder,
                Process::IkBlend,
                Process::DriverSim,
                Process::Clock
            ]
        );
    }

    #[test]
    fn each_host_of_a_linked_group_starts_its_own_roles() {
        let mut p = Profile::default();
        p.link.remote = vec!["driver".to_owned()];
        assert_eq!(
            names(&p),
            [
                Process::Recorder,
                Process::IkBlend,
                Process::Operator,
                Process::Clock
            ]
        );
        p.link.side = teleop_profile::LinkSide::Remote;
        p.emulator.enabled = true;
        p.driver.kind = DriverSetting::Hardware;
        assert_eq!(names(&p), [Process::RobotEmulator, Process::DriverHw]);
    }

    #[test]
    fn the_robot_emulator_starts_before_everything_and_the_hardware_driver() {
        let mut p = Profile::default();
        p.emulator.enabled = true;
        p.driver.kind = DriverSetting::Hardware;
        let order = processes_of(&p);
        assert_eq!(order.first(), Some(&Process::RobotEmulator));
        assert!(order.contains(&Process::DriverHw) && !order.contains(&Process::DriverSim));
        assert_eq!(order.last(), Some(&Process::Clock));
    }
}
