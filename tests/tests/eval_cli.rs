//! `teleop eval` as a user runs it: a tiny grid writes its three files and
//! prints the table; a bad argument is one clear line and a failure exit.

use std::process::Command;

use teleop_integration_tests::{build_binaries, workspace_root};

fn teleop() -> Command {
    build_binaries();
    let mut c = Command::new(workspace_root().join("target/release/teleop"));
    c.current_dir(workspace_root());
    c
}

#[test]
fn teleop_eval_writes_the_table_and_refuses_bad_arguments() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out_dir = dir.path().join("eval");
    let out = teleop()
        .args([
            "eval",
            "--profile",
            "deploy/profiles/lockstep.toml",
            "--operators",
            "skilled,unskilled",
            "--episodes",
            "2",
            "--out",
        ])
        .arg(&out_dir)
        .output()
        .expect("teleop eval");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("| human | - | skilled | 0.00 |"), "{table}");
    assert!(
        table.contains("| human | - | unskilled | 0.00 |"),
        "{table}"
    );
    assert!(
        stderr.contains("2/2 episodes") || stderr.contains("succeeded"),
        "{stderr}"
    );
    for f in ["eval.csv", "eval.json", "eval.md", "success.png"] {
        assert!(out_dir.join(f).is_file(), "{f}");
    }

    // gamma > 0 without a model, and an unknown operator: refused.
    for args in [vec!["--gammas", "0.5"], vec!["--operators", "expert"]] {
        let out = teleop()
            .args(["eval", "--profile", "deploy/profiles/lockstep.toml"])
            .args(&args)
            .output()
            .expect("teleop eval");
        assert!(!out.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("need a model") || stderr.contains("unknown operator"),
            "{args:?}: {stderr}"
        );
    }

    // A model is never measured on its training episodes, by any tool;
    // tuning seeds (the default) are said to be for choosing, test seeds
    // are not warned about.
    let model = workspace_root().join("tests/models/gripper-pick-place-20hz.safetensors");
    for tool in [
        vec!["eval", "--gammas", "0.5", "--seed", "1"],
        vec!["experiment", "--gamma", "0.5"],
    ] {
        let out = teleop()
            .args(&tool)
            .args([
                "--profile",
                "deploy/profiles/lockstep.toml",
                "--episodes",
                "1",
                "--model",
            ])
            .arg(&model)
            .output()
            .expect("teleop");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{tool:?}: {stderr}");
        assert!(
            stderr.contains("trained on episode seed"),
            "{tool:?}: {stderr}"
        );
    }
    for (set, warned) in [("tuning", true), ("test", false)] {
        let out = teleop()
            .args([
                "eval",
                "--profile",
                "deploy/profiles/lockstep.toml",
                "--gammas",
                "0.5",
            ])
            .args(["--episodes", "1", "--seed-set", set, "--model"])
            .arg(&model)
            .output()
            .expect("teleop eval");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{set}: {stderr}");
        assert_eq!(
            stderr.contains("is a tuning seed"),
            warned,
            "{set}: {stderr}"
        );
        assert!(
            stderr.contains(&format!("({set} seeds)")),
            "{set}: {stderr}"
        );
        let table = String::from_utf8_lossy(&out.stdout);
        assert!(table.contains(&format!("| {set} ")), "{table}");
    }
}
