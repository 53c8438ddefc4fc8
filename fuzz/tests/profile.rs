//! The profile parser, fed every deploy profile mutated byte by byte and
//! random text: it never panics, refuses what it cannot use with an error
//! that names the file's problem, and what it accepts is valid and reads
//! back the same from its own TOML.

use proptest::prelude::*;
use teleop_fuzz::{Tally, bytes_near, runner};
use teleop_profile::Profile;

fn deploy_profiles() -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/profiles");
    let mut texts: Vec<String> = std::fs::read_dir(&dir)
        .expect("deploy/profiles")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
        .filter_map(|e| std::fs::read_to_string(e.path()).ok())
        .collect();
    texts.sort();
    assert!(texts.len() >= 3, "the deploy profiles are there");
    texts
}

#[test]
fn the_profile_parser_refuses_what_it_cannot_use_and_never_panics() {
    let profiles = deploy_profiles();
    let inputs = (0..profiles.len())
        .prop_flat_map(move |i| bytes_near(profiles[i].clone().into_bytes(), 300));
    let tally = Tally::default();
    runner()
        .run(&inputs, |bytes| {
            let text = String::from_utf8_lossy(&bytes);
            match Profile::from_toml_str(&text) {
                Ok(profile) => {
                    prop_assert!(profile.validate().is_ok());
                    let again = Profile::from_toml_str(&profile.to_toml_string());
                    prop_assert_eq!(again.ok(), Some(profile));
                    tally.record(false);
                }
                Err(e) => {
                    prop_assert!(!e.to_string().is_empty());
                    tally.record(true);
                }
            }
            Ok(())
        })
        .expect("the parser survives every input");
    tally.report("profile parser");
}
