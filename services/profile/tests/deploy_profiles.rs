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

#[test]
fn the_headset_profile_opens_the_console_to_the_network_behind_login_and_tls() {
    let p = Profile::load(&profiles_dir().join("headset.toml")).expect("headset.toml");
    assert!(!p.console.address().expect("address").ip().is_loopback());
    assert!(p.console.login && p.console.tls);
    assert_eq!(p.operator.source, OperatorInputSource::Device);
    // The same profile without its login is refused by name.
    let text = std::fs::read_to_string(profiles_dir().join("headset.toml")).expect("read");
    let open = text.replace("login = true", "login = false");
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("open.toml");
    std::fs::write(&path, open).expect("write");
    let err = Profile::load(&path).expect_err("refused").to_string();
    assert!(err.contains("console.bind"), "{err}");
}
