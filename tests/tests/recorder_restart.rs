//! A killed recorder loses nothing: the recorder is SIGKILLed at seeded
//! moments in the middle of episodes of a 100 Hz run, and every episode the
//! driver completed is still written, whole, with no tick missing. The
//! replacement rebuilds the episode in progress from its journal and gets
//! the ticks it missed from the publishers' history.

use std::time::{Duration, Instant};

use teleop_integration_tests::{Run, assert_success, service_pid};
use teleop_recorder::Dataset;

const EPISODES: u64 = 4;
const KILLS: usize = 3;

#[test]
fn a_recorder_killed_mid_episode_loses_no_tick() {
    let run = Run::new("reckill");
    let mut child = run.spawn(
        "deploy/profiles/default.toml",
        &[
            "--rate-hz",
            "100",
            "--no-agent",
            "--episodes",
            &EPISODES.to_string(),
        ],
    );

    // Seeded moments 0.4 to 1.3 s apart: the kills land mid-episode (an
    // episode lasts about 8 s at 100 Hz).
    let mut state = 0x7ec0_u64;
    let mut kills = 0;
    // The deploy script builds first; then the loop ticks.
    let start = Instant::now();
    while Dataset::open(&run.dataset()).is_err()
        || service_pid(&run.prefix, "teleop-clock").is_none()
    {
        if let Some(status) = child.try_wait() {
            let out = child.wait(Duration::from_secs(1));
            panic!(
                "the launcher exited at once ({status}): {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the group did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    while kills < KILLS {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        std::thread::sleep(Duration::from_millis(400 + (state >> 33) % 900));
        let deadline = Instant::now() + Duration::from_secs(20);
        let pid = loop {
            if let Some(pid) = service_pid(&run.prefix, "teleop-recorder") {
                break pid;
            }
            assert!(Instant::now() < deadline, "the recorder did not come back");
            std::thread::sleep(Duration::from_millis(5));
        };
        // SAFETY: signalling a service process of our own run, by pid.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
        kills += 1;
    }
    let out = child.wait(Duration::from_secs(120));
    assert_success(&out);
    let summary = run.summary();
    eprintln!("summary: {summary}");
    assert_eq!(summary["ended"], "completed", "{summary}");
    let recorder = summary["services"]
        .as_array()
        .and_then(|s| s.iter().find(|s| s["name"] == "recorder"))
        .expect("the recorder's record");
    assert_eq!(recorder["restarts"], KILLS as u64, "{summary}");

    let episodes = summary["episodes"].as_array().expect("episodes");
    let completed: Vec<_> = episodes
        .iter()
        .filter(|e| e["outcome"] != "aborted")
        .collect();
    assert_eq!(completed.len() as u64, EPISODES, "{summary}");
    assert_eq!(
        summary["episodes_discarded"],
        0,
        "{summary}\n{:#?}",
        run.log_lines("recorder", "discarded")
    );
    let records = Dataset::open(&run.dataset())
        .expect("dataset")
        .load_all()
        .expect("every episode file reads back");
    assert_eq!(
        records.len() as u64,
        EPISODES,
        "every completed episode written: {:#?}",
        run.log_lines("recorder", "discarded")
    );
    for (record, outcome) in records.iter().zip(&completed) {
        assert_eq!(Some(record.meta.episode), outcome["episode"].as_u64());
        assert_eq!(Some(record.len() as u64), outcome["steps"].as_u64());
        assert!(
            record.ticks.windows(2).all(|w| w[1] == w[0] + 1),
            "episode {} has a gap",
            record.meta.episode
        );
    }
    // The replacements resumed from the journal, and the last one removed
    // it when it stopped cleanly.
    assert!(
        !run.log_lines("recorder", "resumed from the journal")
            .is_empty(),
        "no replacement resumed from the journal"
    );
    let journals: Vec<_> = std::fs::read_dir(run.dataset())
        .expect("dataset dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(".journal-"))
        .collect();
    assert!(journals.is_empty(), "journal left behind: {journals:?}");
    run.assert_clean(&summary);
}
