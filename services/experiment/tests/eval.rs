//! The evaluation harness on the lockstep pick-and-place profile: a grid
//! of operator x gamma plus the policy alone, every figure consistent with
//! the episodes, written as CSV, JSON and markdown; and a model is never
//! evaluated on the episodes it was trained on.

use std::path::{Path, PathBuf};

use teleop_agent::Policy;
use teleop_experiment::InProcessGroup;
use teleop_experiment::agents;
use teleop_experiment::eval::{EvalSpec, check_held_out, run};
use teleop_experiment::eval_files::{to_csv, write_results};
use teleop_profile::{OperatorSkill, Profile};
use teleop_train::{BcConfig, TrainingPairs, train_bc};

fn profile() -> Profile {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/profiles/lockstep.toml");
    Profile::load(&path).expect("profile")
}

/// A small BC policy trained on `episodes` skilled episodes of run seed
/// `seed`, written to `dir`.
fn bc_trained_on(dir: &Path, seed: u64, episodes: u64) -> (Policy, PathBuf) {
    bc_trained(dir, seed, episodes, true)
}

/// [`bc_trained_on`], recording its training episodes' seeds or not (as
/// models made before they were recorded).
fn bc_trained(dir: &Path, seed: u64, episodes: u64, record_seeds: bool) -> (Policy, PathBuf) {
    bc_trained_as(dir, "bc.safetensors", seed, episodes, record_seeds)
}

/// [`bc_trained`] into `dir/name`.
fn bc_trained_as(
    dir: &Path,
    name: &str,
    seed: u64,
    episodes: u64,
    record_seeds: bool,
) -> (Policy, PathBuf) {
    let mut p = profile();
    p.seed = seed;
    p.episodes = episodes;
    let (_, records) = InProcessGroup::new(&p, true)
        .expect("group")
        .run(|_| {})
        .expect("collection");
    let mut pairs = TrainingPairs::from_records(&records, p.task).expect("pairs");
    if !record_seeds {
        pairs.episode_seeds.clear();
    }
    let config = BcConfig {
        epochs: 30,
        hidden: 64,
        ..BcConfig::default()
    };
    let trained = train_bc(&pairs, &config, |_, _, _| {}).expect("train");
    let path = dir.join(name);
    teleop_agent::save_bc(&trained.policy, &path).expect("save");
    (Policy::Bc(Box::new(trained.policy)), path)
}

#[test]
fn a_grid_of_cells_with_consistent_figures_in_three_formats_and_a_plot() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = EvalSpec {
        profile: profile(),
        policy: Some(bc_trained_on(dir.path(), 1, 3)),
        operators: vec![
            OperatorSkill::Skilled.into(),
            OperatorSkill::Unskilled.into(),
        ],
        gammas: vec![0.0, 0.5],
        autonomous: true,
        episodes: 3,
        seed: 1_005_000,
        allow_unrecorded_seeds: false,
    };
    let mut episodes_seen = 0;
    let cells = run(&spec, |_, _, _| episodes_seen += 1, |_| {}).expect("eval");
    assert_eq!(cells.len(), 5);
    assert_eq!(episodes_seen, 15);
    let modes: Vec<_> = cells.iter().map(|c| c.mode.as_str()).collect();
    assert_eq!(modes, ["human", "shared", "human", "shared", "autonomous"]);
    for c in &cells {
        assert_eq!(c.episodes, 3);
        assert!(c.successes <= 3);
        assert!((c.success_rate - c.successes as f64 / 3.0).abs() < 1e-12);
        assert!(c.ci95_low <= c.success_rate && c.success_rate <= c.ci95_high);
        assert_eq!(c.ticks_per_success.is_some(), c.successes > 0, "{c:?}");
        if let (Some(t), Some(s)) = (c.ticks_per_success, c.seconds_per_success) {
            assert!((s - t * spec.profile.tick_period_s()).abs() < 1e-9);
        }
        // The alignment exists exactly where the agent acted (alone, it
        // is measured against what the ignored operator would have done).
        assert_eq!(c.alignment.is_some(), c.mode != "human", "{c:?}");
        if let Some(a) = c.alignment {
            assert!((-1.0..=1.0).contains(&a));
        }
        if c.successes > 0 && c.mode != "autonomous" {
            assert!(c.hand_path_per_success_m.expect("path") > 0.0, "{c:?}");
        }
    }
    // The skilled surrogate alone solves these seeds (as in every run).
    assert_eq!(cells[0].successes, 3, "{:?}", cells[0]);

    let out = dir.path().join("results");
    let models = [spec.policy.clone().expect("model").1];
    let files = write_results(&out, &spec, &models, &cells).expect("write");
    assert_eq!(files.len(), 4);
    let png = std::fs::read(out.join("success.png")).expect("success against gamma");
    assert_eq!(&png[1..4], b"PNG");
    let csv = std::fs::read_to_string(out.join("eval.csv")).expect("csv");
    assert_eq!(csv, to_csv(&cells));
    assert_eq!(csv.lines().count(), 6);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).expect("json"))
            .expect("valid JSON");
    assert_eq!(json["cells"].as_array().map(Vec::len), Some(5));
    assert_eq!(json["seed"], 1_005_000);
    assert_eq!(json["seed_set"], "tuning");
    assert!(
        cells
            .iter()
            .all(|c| c.seed_set == "tuning" && c.run_seed == 1_005_000)
    );
    let md = std::fs::read_to_string(out.join("eval.md")).expect("md");
    // The cells' table (header, rule, 5 rows), then the spread's.
    let (cells_md, spread_md) = md.split_once("Across agents").expect("the spread's table");
    assert_eq!(cells_md.trim().lines().count(), 7, "{md}");
    // Its caption's rest, a blank line, header, rule, 5 rows.
    assert_eq!(spread_md.trim().lines().count(), 2 + 2 + 5, "{md}");
}

#[test]
fn a_model_is_not_evaluated_on_its_training_episodes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut spec = EvalSpec {
        profile: profile(),
        policy: Some(bc_trained_on(dir.path(), 9, 2)),
        operators: vec![OperatorSkill::Skilled.into()],
        gammas: vec![0.5],
        autonomous: false,
        episodes: 5,
        seed: 9,
        allow_unrecorded_seeds: false,
    };
    let e = check_held_out(&spec).expect_err("the training run's seeds");
    assert!(
        e.to_string().contains("trained on episode seed")
            && e.to_string().contains("bc.safetensors"),
        "{e}"
    );
    assert!(run(&spec, |_, _, _| {}, |_| {}).is_err());
    spec.seed = 10;
    check_held_out(&spec).expect("other seeds");

    // A model that does not say what trained it is refused unless asked.
    spec.policy = Some(bc_trained(dir.path(), 9, 2, false));
    let e = check_held_out(&spec).expect_err("no recorded seeds");
    assert!(e.to_string().contains("--allow-unrecorded-seeds"), "{e}");
    spec.allow_unrecorded_seeds = true;
    check_held_out(&spec).expect("allowed");
}

#[test]
fn several_agents_share_the_operators_cells_and_report_their_spread() {
    let dir = tempfile::tempdir().expect("tempdir");
    let models = [
        bc_trained_as(dir.path(), "a.safetensors", 1, 3, true),
        bc_trained_as(dir.path(), "b.safetensors", 2, 3, true),
    ];
    let spec = EvalSpec {
        profile: profile(),
        policy: None,
        operators: vec![OperatorSkill::Skilled.into()],
        gammas: vec![0.0, 0.5],
        autonomous: true,
        episodes: 2,
        seed: 1_005_000,
        allow_unrecorded_seeds: false,
    };
    let mut seen = Vec::new();
    let cells = agents::run(&spec, &models, |i, n, _| seen.push((i, n)), |_| {}).expect("eval");
    // The operator alone once; each agent's shared and alone cells.
    let shape: Vec<_> = cells.iter().map(|c| (c.mode.as_str(), c.agent)).collect();
    assert_eq!(
        shape,
        [
            ("human", None),
            ("shared", Some(0)),
            ("autonomous", Some(0)),
            ("shared", Some(1)),
            ("autonomous", Some(1))
        ]
    );
    assert_eq!(seen.len(), 10);
    assert!(seen.iter().all(|&(i, n)| n == 5 && i < 5), "{seen:?}");
    assert_eq!(seen.last(), Some(&(4, 5)));
    let rows = agents::spread(&cells);
    let agents_per_row: Vec<_> = rows.iter().map(|r| (r.mode.as_str(), r.agents)).collect();
    assert_eq!(
        agents_per_row,
        [("human", 1), ("shared", 2), ("autonomous", 2)]
    );
    let shared = &rows[1];
    let rates = [cells[1].success_rate, cells[3].success_rate];
    assert!((shared.mean_success - (rates[0] + rates[1]) / 2.0).abs() < 1e-12);
    assert!(
        shared.team.is_some(),
        "the operator and the agents alone ran"
    );

    let out = dir.path().join("results");
    let files: Vec<PathBuf> = models.iter().map(|m| m.1.clone()).collect();
    write_results(&out, &spec, &files, &cells).expect("write");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).expect("json"))
            .expect("valid JSON");
    assert_eq!(json["models"].as_array().map(Vec::len), Some(2));
    assert_eq!(json["spread"].as_array().map(Vec::len), Some(3));
    assert_eq!(json["cells"][3]["agent"], 1);
    let md = std::fs::read_to_string(out.join("eval.md")).expect("md");
    assert!(
        md.contains("diffusion") || md.contains("bc (agent 1)"),
        "{md}"
    );
    assert!(md.contains("Across agents"), "{md}");

    // One agent trained on the evaluation's episodes: nothing runs.
    let bad = [
        models[0].clone(),
        bc_trained_as(dir.path(), "c.safetensors", 1_005_000, 2, true),
    ];
    let mut ran = 0;
    let e = agents::run(&spec, &bad, |_, _, _| ran += 1, |_| {}).expect_err("trained on them");
    assert!(e.to_string().contains("c.safetensors"), "{e}");
    assert_eq!(ran, 0);
}
