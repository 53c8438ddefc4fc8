//! A killed hardware driver costs no episode: through the deploy script, a
//! 20 Hz run on the hardware driver against the robot emulator has its
//! driver SIGKILLed twice mid-episode. Each replacement attaches to the
//! controller in the episode in progress, and every episode is written
//! whole; none is aborted.

use std::time::{Duration, Instant};

use teleop_integration_tests::{Run, assert_success, hardware_profile, service_pid};
use teleop_recorder::Dataset;

const DRIVER: &str = "teleop-driver-hw";
const KILLS: usize = 2;

fn written(run: &Run) -> usize {
    Dataset::open(&run.dataset()).map_or(0, |d| d.len())
}

fn wait_for_written(run: &Run, n: usize) {
    let start = Instant::now();
    while written(run) < n {
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "{} of {n} episodes written",
            written(run)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_killed_hardware_driver_is_replaced_and_its_episode_goes_on() {
    let run = Run::new("hwrst");
    let profile = hardware_profile(run.dir.path());
    let mut child = run.spawn(&profile, &["--rate-hz", "20", "--episodes", "0"]);

    for k in 0..KILLS {
        // A second into an episode: the one after the k-th written.
        wait_for_written(&run, k + 1);
        std::thread::sleep(Duration::from_millis(1000));
        let pid = service_pid(&run.prefix, DRIVER).expect("the driver runs");
        // SAFETY: signalling a service process of our own run, by pid.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
        let deadline = Instant::now() + Duration::from_secs(20);
        while service_pid(&run.prefix, DRIVER).is_none_or(|p| p == pid) {
            assert!(Instant::now() < deadline, "the driver was not restarted");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    wait_for_written(&run, KILLS + 2);
    child.signal(libc::SIGINT);
    let out = child.wait(Duration::from_secs(30));
    assert_success(&out);
    let summary = run.summary();
    eprintln!("summary: {summary}");
    assert_eq!(summary["ended"], "interrupted", "{summary}");
    let driver = summary["services"]
        .as_array()
        .and_then(|s| s.iter().find(|r| r["name"] == "driver"))
        .expect("the driver's record");
    assert_eq!(driver["restarts"], KILLS as u64, "{summary}");

    // The killed drivers' episodes went on: none aborted, each resumed.
    assert_eq!(summary["episodes_aborted"], 0, "{summary}");
    let resumed = run.log_lines("driver-hw", "episode of the previous driver resumed");
    assert_eq!(resumed.len(), KILLS, "{resumed:?}");
    let records = Dataset::open(&run.dataset())
        .expect("dataset")
        .load_all()
        .expect("every episode file reads back");
    assert!(records.len() >= KILLS + 2);
    let episodes = summary["episodes"].as_array().expect("episodes");
    for r in &records {
        assert_eq!(r.meta.driver, "hardware");
        assert!(r.ticks.windows(2).all(|w| w[1] > w[0]), "ticks only rise");
        let e = episodes
            .iter()
            .find(|e| e["episode"] == r.meta.episode)
            .expect("written episode in the summary");
        assert_eq!(e["steps"], r.len() as u64, "{e}");
    }
    // The episodes the kills hit are among those written.
    for line in &resumed {
        assert!(
            records
                .iter()
                .any(|r| line.contains(&format!("episode={}", r.meta.episode))),
            "{line}"
        );
    }
    run.assert_clean(&summary);
}
