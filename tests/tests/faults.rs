//! Fault injection through the deploy script: every service of the group is
//! SIGKILLed at seeded random moments, twice each, while a lockstep run
//! goes on. The launcher must restart each one where the group was, the
//! loop must go on completing episodes afterwards, and every episode the
//! driver completed must be written, once, complete and readable: no kill
//! costs a finished one, and a driver kill costs none (its replacement
//! resumes the episode).

use std::time::{Duration, Instant};

use teleop_integration_tests::chaos::SplitMix64;
use teleop_integration_tests::{Run, assert_success, service_pid};
use teleop_recorder::Dataset;

/// The services killed, by binary, with their name in the summary.
const VICTIMS: [(&str, &str); 5] = [
    ("teleop-clock", "clock"),
    ("teleop-driver-sim", "driver"),
    ("teleop-ik-blend", "ik-blend"),
    ("teleop-operator", "operator"),
    ("teleop-recorder", "recorder"),
];
const ROUNDS: usize = 2;
/// Episodes the loop must still complete after the last kill.
const EPISODES_AFTER: usize = 10;

#[test]
fn every_service_killed_twice_is_restarted_and_no_finished_episode_is_lost() {
    let run = Run::new("faults");
    let mut child = run.spawn("deploy/profiles/lockstep.toml", &["--episodes", "0"]);

    // The kill schedule is seeded, so a failure can be replayed.
    let mut rng = SplitMix64::new(0x5eed);
    let mut order: Vec<usize> = (0..VICTIMS.len() * ROUNDS)
        .map(|i| i % VICTIMS.len())
        .collect();
    rng.shuffle(&mut order);
    // Wait for the first written episode: the loop is running.
    let start = Instant::now();
    while Dataset::open(&run.dataset()).map_or(0, |d| d.len()) == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no episode written"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut kills = Vec::new();
    for &victim in &order {
        let (binary, _) = VICTIMS[victim];
        std::thread::sleep(Duration::from_millis(rng.between(100, 499)));
        let deadline = Instant::now() + Duration::from_secs(20);
        // The previous kill's replacement may still be starting.
        let pid = loop {
            if let Some(pid) = service_pid(&run.prefix, binary) {
                break pid;
            }
            assert!(Instant::now() < deadline, "{binary} did not come back");
            std::thread::sleep(Duration::from_millis(5));
        };
        // SAFETY: signalling a service process of our own run, by pid.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0, "{binary}");
        kills.push(binary);
        // Wait for the replacement so the next kill hits a running group.
        while service_pid(&run.prefix, binary) == Some(pid)
            || service_pid(&run.prefix, binary).is_none()
        {
            assert!(Instant::now() < deadline, "{binary} was not restarted");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // The loop goes on after the faults: more episodes get written.
    let after_kills = Dataset::open(&run.dataset()).map_or(0, |d| d.len());
    let deadline = Instant::now() + Duration::from_secs(60);
    while Dataset::open(&run.dataset()).map_or(0, |d| d.len()) < after_kills + EPISODES_AFTER {
        assert!(Instant::now() < deadline, "the loop did not recover");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.signal(libc::SIGINT);
    let out = child.wait(Duration::from_secs(60));
    assert_success(&out);
    let summary = run.summary();
    eprintln!(
        "kills {kills:?}\nservices: {}\nsummary: {summary}",
        summary["services"]
    );
    assert_eq!(summary["ended"], "interrupted", "{summary}");

    // Each service: two restarts, each with a measured recovery.
    let records = summary["services"].as_array().expect("services");
    for (_, name) in VICTIMS {
        let r = records
            .iter()
            .find(|r| r["name"] == name)
            .unwrap_or_else(|| panic!("no record of {name}: {summary}"));
        assert_eq!(r["restarts"], ROUNDS as u64, "{name}: {summary}");
        let recoveries = r["recovery_ms"].as_array().expect("recovery_ms");
        // Two deaths before the loop recovered are one outage.
        assert!(
            (1..=ROUNDS).contains(&recoveries.len()),
            "{name}: {summary}"
        );
        for ms in recoveries {
            let ms = ms.as_f64().expect("ms");
            assert!(ms > 0.0 && ms < 10_000.0, "{name} recovered in {ms} ms");
        }
    }

    // A killed simulated driver's replacement goes on with the episode in
    // progress (the replay log): no episode is aborted.
    let episodes = summary["episodes"].as_array().expect("episodes");
    let completed = episodes
        .iter()
        .filter(|e| e["outcome"] != "aborted")
        .count() as u64;
    let aborted = summary["episodes_aborted"].as_u64().expect("aborted");
    assert!(completed >= EPISODES_AFTER as u64, "{summary}");
    assert_eq!(aborted, 0, "{summary}");

    // Everything on disk is complete and readable, and every completed
    // episode is there, counted once: the recorder's replacement rebuilds
    // the episode in progress from its journal and the publishers'
    // history, skips what an earlier recorder wrote, and the run waits for
    // it before it stops (the SIGINT cuts off only the episode in progress,
    // which is not completed).
    let dataset = Dataset::open(&run.dataset()).expect("dataset");
    let written = dataset.load_all().expect("every episode file reads back");
    let on_disk = written.len() as u64;
    assert_eq!(summary["episodes_written"], on_disk, "{summary}");
    assert_eq!(
        on_disk,
        completed,
        "{on_disk} of {completed} completed episodes written after {} kills: {:#?}",
        kills.len(),
        run.log_lines("recorder", "discarded")
    );
    assert_eq!(summary["episodes_discarded"], 0, "{summary}");
    for record in &written {
        let steps = record.len();
        assert!(steps > 0, "episode {} is empty", record.meta.episode);
        // A resumed episode goes on at a later tick: ticks only increase.
        assert!(
            record.ticks.windows(2).all(|w| w[1] > w[0]),
            "episode {} has its ticks out of order",
            record.meta.episode
        );
        let outcome = episodes
            .iter()
            .find(|e| e["episode"] == record.meta.episode)
            .expect("the written episode is in the summary");
        assert_eq!(
            outcome["steps"], steps as u64,
            "episode {}",
            record.meta.episode
        );
        assert_eq!(outcome["outcome"], record.meta.outcome.as_str());
    }
    // Episode numbers are never reused, whatever restarted.
    let mut numbers: Vec<u64> = episodes
        .iter()
        .map(|e| e["episode"].as_u64().expect("n"))
        .collect();
    numbers.sort_unstable();
    numbers.dedup();
    assert_eq!(numbers.len(), episodes.len(), "{summary}");
    run.assert_clean(&summary);
}
