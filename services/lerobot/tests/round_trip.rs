//! Export then import gives back the episodes; bad input is refused with
//! nothing written.

use std::path::Path;

use shared_types::{Stage, TaskId};
use teleop_dataset::{EpisodeMeta, EpisodeRecord, Row, write_episode};
use teleop_lerobot::{ExportError, ExportOptions, ImportOptions, export, import};

/// An episode of `task` with `rows` rows of distinct values.
fn episode(task: TaskId, number: u64, rows: usize, outcome: &str) -> EpisodeRecord {
    let spec = task.spec();
    let meta = EpisodeMeta {
        task: spec.name.to_owned(),
        episode: number,
        seed: 1000 + number,
        outcome: outcome.to_owned(),
        gamma: 0.25,
        profile: "[run]\nname = \"x\"\n".to_owned(),
        persona: "eli".to_owned(),
        assist_seed: 2_000_003,
        ..EpisodeMeta::example()
    };
    let mut r = EpisodeRecord::new(meta, spec.observation_dim, spec.action_dim);
    for t in 0..rows {
        let x = (number * 1000 + t as u64) as f32;
        let mut stamps = [0u64; Stage::COUNT];
        for (i, s) in stamps.iter_mut().enumerate() {
            *s = 1_700_000_000_000 + t as u64 * 50_000_000 + i as u64;
        }
        r.push_row(&Row {
            tick: 10 + t as u64,
            observation: (0..spec.observation_dim)
                .map(|i| x + i as f32 * 0.5)
                .collect(),
            robot_state: (0..r.robot_state_dim).map(|i| -x - i as f32).collect(),
            operator_input: [x, 1.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.5],
            human_action: (0..spec.action_dim).map(|i| x * 0.01 + i as f32).collect(),
            command: (0..spec.action_dim).map(|i| x * 0.02 - i as f32).collect(),
            command_source: (t % 3) as u32,
            phase: (t % 4) as u32,
            gaps: (t % 3 == 1) as u32,
            stamps,
            agent_action: if t % 2 == 0 {
                (0..spec.action_dim).map(|i| x * 0.03 + i as f32).collect()
            } else {
                Vec::new()
            },
            proposal: if t % 2 == 0 {
                teleop_dataset::proposal::PROPOSED
            } else {
                teleop_dataset::proposal::NONE
            },
            denoise_steps: (t % 5) as u32,
            gamma: 0.25 * (t % 3) as f32,
            command_flags: (t % 2) as u32,
        });
    }
    r
}

fn dataset(dir: &Path, records: &[EpisodeRecord]) {
    for r in records {
        write_episode(dir, r).expect("writing an episode");
    }
}

#[test]
fn export_then_import_gives_the_episodes_back() {
    for task in [TaskId::GripperPickPlace, TaskId::HandPickPlace] {
        let tmp = tempfile::tempdir().expect("tempdir");
        let src = tmp.path().join("src");
        let records = [
            episode(task, 0, 7, "succeeded"),
            episode(task, 1, 5, "timed-out"),
        ];
        dataset(&src, &records);
        let out = tmp.path().join("lerobot");
        let mut seen = Vec::new();
        let summary = export(&src, &out, &ExportOptions::default(), &mut |d, t| {
            seen.push((d, t))
        })
        .expect("export");
        assert_eq!((summary.episodes, summary.frames, summary.fps), (2, 12, 20));
        assert_eq!(seen, [(1, 2), (2, 2)]);
        let back = tmp.path().join("back");
        let imported = import(&out, &back, &ImportOptions::default()).expect("import");
        assert!(imported.filled.is_empty(), "{:?}", imported.filled);
        assert_eq!(imported.files.len(), 2);
        for (file, want) in imported.files.iter().zip(&records) {
            let got = teleop_dataset::read_episode(file).expect("reading back");
            assert_eq!(&got, want, "{}", task.spec().name);
        }
        // Importing again would overwrite: refused, and nothing changed.
        let again = import(&out, &back, &ImportOptions::default());
        assert!(matches!(again, Err(teleop_lerobot::ImportError::Exists(_))));
    }
}

#[test]
fn successful_only_leaves_the_failures_out_and_the_info_says_so() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let src = tmp.path().join("src");
    dataset(
        &src,
        &[
            episode(TaskId::GripperPickPlace, 0, 4, "timed-out"),
            episode(TaskId::GripperPickPlace, 1, 6, "succeeded"),
        ],
    );
    let out = tmp.path().join("lerobot");
    let options = ExportOptions {
        successful_only: true,
        ..ExportOptions::default()
    };
    let summary = export(&src, &out, &options, &mut |_, _| {}).expect("export");
    assert_eq!(
        (summary.episodes, summary.frames, summary.skipped),
        (1, 6, 1)
    );
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("meta/info.json")).expect("info.json"),
    )
    .expect("JSON");
    assert_eq!(info["total_episodes"], 1);
    assert_eq!(info["total_frames"], 6);
    assert_eq!(info["splits"]["train"], "0:1");
    let keys: Vec<&String> = info
        .as_object()
        .map(|o| o.keys().collect())
        .unwrap_or_default();
    assert!(keys.contains(&&"codebase_version".to_owned()));
}

#[test]
fn bad_input_is_refused_and_leaves_nothing() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // Two tasks in one dataset: one LeRobot dataset has one schema.
    let src = tmp.path().join("mixed");
    dataset(
        &src,
        &[
            episode(TaskId::GripperPickPlace, 0, 3, "succeeded"),
            EpisodeRecord {
                meta: EpisodeMeta {
                    run_id: "other".to_owned(),
                    ..episode(TaskId::GripperArticulated, 1, 3, "succeeded").meta
                },
                ..episode(TaskId::GripperArticulated, 1, 3, "succeeded")
            },
        ],
    );
    let out = tmp.path().join("lerobot");
    let err =
        export(&src, &out, &ExportOptions::default(), &mut |_, _| {}).expect_err("mixed tasks");
    assert!(matches!(err, ExportError::Mixed { .. }), "{err}");
    assert!(!out.exists(), "a failed export left {}", out.display());
    let partial: Vec<_> = std::fs::read_dir(tmp.path())
        .expect("listing")
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        .collect();
    assert!(partial.is_empty(), "staging left behind");

    // Something else at the output path is never replaced.
    let good = tmp.path().join("good");
    dataset(
        &good,
        &[episode(TaskId::GripperPickPlace, 0, 3, "succeeded")],
    );
    let mine = tmp.path().join("mine");
    std::fs::create_dir_all(&mine).expect("mkdir");
    std::fs::write(mine.join("notes.txt"), "keep").expect("write");
    let options = ExportOptions {
        overwrite: true,
        ..ExportOptions::default()
    };
    let err = export(&good, &mine, &options, &mut |_, _| {}).expect_err("not a dataset");
    assert!(matches!(err, ExportError::NotLerobot(_)), "{err}");
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt"))
            .ok()
            .as_deref(),
        Some("keep")
    );

    // An earlier export is replaced only when asked.
    let out = tmp.path().join("export");
    export(&good, &out, &ExportOptions::default(), &mut |_, _| {}).expect("first export");
    let err = export(&good, &out, &ExportOptions::default(), &mut |_, _| {}).expect_err("exists");
    assert!(matches!(err, ExportError::Exists(_)), "{err}");
    export(&good, &out, &options, &mut |_, _| {}).expect("overwrite");

    // A dataset of another version is refused by import.
    let info = out.join("meta/info.json");
    let text = std::fs::read_to_string(&info).expect("info");
    std::fs::write(&info, text.replace("\"v3.0\"", "\"v2.1\"")).expect("write");
    let err = import(&out, &tmp.path().join("back"), &ImportOptions::default()).expect_err("v2.1");
    assert!(err.to_string().contains("v2.1"), "{err}");
    assert!(!tmp.path().join("back").exists());
}
