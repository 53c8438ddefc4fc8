//! Every profile shipped in deploy/profiles loads and validates, and the
//! console ones run the console (and, for device.toml, the device bridge).

use std::path::Path;

use teleop_operator::OperatorInputSource;
use teleop_profile::Profile;

fn profiles_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/profiles")
}

#[test]
fn every_shipped_profile_loads() {
    let mut n = 0;
    for entry in std::fs::read_dir(profiles_dir()).expect("deploy/profiles") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            Profile::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 10, "{n} profiles");
}

#[test]
fn the_console_profiles_run_the_console_on_loopback() {
    for (name, source) in [
        ("console.toml", OperatorInputSource::Surrogate),
        ("device.toml", OperatorInputSource::Device),
    ] {
        let p = Profile::load(&profiles_dir().join(name)).expect(name);
        assert!(p.group_options().console, "{name}");
        assert!(
            p.console.address().expect("address").ip().is_loopback(),
            "{name}"
        );
        assert_eq!(p.operator.source, source, "{name}");
    }
}
