//! The process group in lockstep through the deploy script: seeded
//! episodes with each surrogate, recorded and read back, no misses, and a
//! clean shutdown. The two runs go in parallel, each in its own iceoryx2
//! prefix, which also checks that runs cannot see each other.

use std::time::Duration;

use teleop_integration_tests::{
    GENEROUS_LOCKSTEP_TIMEOUT_MS, Run, assert_commands_accounted, assert_success, profile_with,
};
use teleop_recorder::Dataset;

const EPISODES: usize = 10;
/// A tuning seed ([`shared_types::seeds`]): the unskilled surrogate's band
/// is checked on a seed its parameters were not chosen on (they were
/// chosen on the profile's seed 1).
const TUNING_SEED: u64 = 1_000_101;

fn run_operator(operator: &'static str) -> (Run, serde_json::Value) {
    let run = Run::new(operator);
    // A miss is then a stage that stopped answering, not a busy machine.
    let profile = profile_with(run.dir.path(), "deploy/profiles/lockstep.toml", |p| {
        p.clock.lockstep_timeout_ms = GENEROUS_LOCKSTEP_TIMEOUT_MS;
    });
    let out = run.run(
        &profile,
        &[
            "--operator",
            operator,
            "--episodes",
            &EPISODES.to_string(),
            "--seed",
            &TUNING_SEED.to_string(),
        ],
        Duration::from_secs(240),
    );
    assert_success(&out);
    let summary = run.summary();
    (run, summary)
}

#[test]
fn skilled_and_unskilled_operators_through_the_deploy_script() {
    let unskilled = std::thread::spawn(|| run_operator("unskilled"));
    let (skilled_run, skilled) = run_operator("skilled");
    let (unskilled_run, unskilled) = unskilled.join().expect("unskilled run");

    for (run, summary, operator) in [
        (&skilled_run, &skilled, "skilled"),
        (&unskilled_run, &unskilled, "unskilled"),
    ] {
        assert_eq!(summary["ended"], "completed", "{summary}");
        assert_eq!(
            summary["episodes"].as_array().map(Vec::len),
            Some(EPISODES),
            "{summary}"
        );
        assert_eq!(
            summary["deadline_misses"], 0,
            "lockstep never misses: {summary}"
        );
        assert_eq!(summary["rejected_commands"], 0, "{summary}");
        // Lockstep: every tick's command arrives before the next tick (the
        // last tick's is cut off by the stop).
        assert_commands_accounted(summary, 1);
        assert_eq!(
            summary["episodes_written"],
            EPISODES as u64,
            "{summary}\n{:#?}",
            run.log_lines("recorder", "discarded")
        );
        assert_eq!(
            summary["episodes_discarded"],
            0,
            "{summary}\n{:#?}",
            run.log_lines("recorder", "discarded")
        );
        run.assert_clean(summary);

        // The recorded dataset reads back and agrees with what the run saw.
        let dataset = Dataset::open(&run.dataset()).expect("dataset");
        assert_eq!(dataset.len(), EPISODES);
        let records = dataset.load_all().expect("episodes read back");
        let outcomes = summary["episodes"].as_array().expect("episodes");
        for (record, outcome) in records.iter().zip(outcomes) {
            assert_eq!(Some(record.meta.episode), outcome["episode"].as_u64());
            assert_eq!(Some(record.len() as u64), outcome["steps"].as_u64());
            assert_eq!(
                record.meta.outcome,
                outcome["outcome"].as_str().unwrap_or_default()
            );
            assert_eq!(record.meta.operator_profile, operator);
            assert_eq!(record.meta.clock_mode, "lockstep");
            assert_eq!((record.observation_dim, record.action_dim), (27, 8));
            // Rows are consecutive ticks, each with its stage stamps in order.
            assert!(record.ticks.windows(2).all(|w| w[1] == w[0] + 1));
            for t in 0..record.len() {
                let s = record.stamps_of(t);
                assert!(
                    s[0] > 0 && s[0] <= s[1] && s[1] <= s[2] && s[2] <= s[3] && s[3] <= s[6],
                    "{s:?}"
                );
            }
            assert!(
                record
                    .observations
                    .iter()
                    .chain(&record.commands)
                    .all(|v| v.is_finite())
            );
        }

        // The per-hop breakdown covers the run's episodes, hop by hop in
        // loop order, and the latency plot lies beside summary.json.
        assert_eq!(summary["stage_breakdown_episodes"], EPISODES as u64);
        let hops: Vec<&str> = summary["stage_breakdown"]
            .as_array()
            .expect("stage_breakdown")
            .iter()
            .map(|h| h["hop"].as_str().unwrap_or_default())
            .collect();
        assert_eq!(
            hops[..3],
            [
                "tick->observation",
                "observation->operator_input",
                "operator_input->human_action"
            ],
            "{summary}"
        );
        let ticks: u64 = records.iter().map(|r| r.len() as u64).sum();
        assert_eq!(
            summary["stage_breakdown"][0]["ns"]["count"], ticks,
            "every recorded tick has its observation hop"
        );
        let plot =
            std::path::Path::new(summary["run_dir"].as_str().expect("run_dir")).join("latency.png");
        assert_eq!(summary["latency_plot"].as_str(), plot.to_str(), "{summary}");
        let png = std::fs::read(&plot).expect("latency.png");
        assert_eq!(&png[1..4], b"PNG");
    }

    let skilled_rate = skilled["success_rate"].as_f64().expect("rate");
    let unskilled_rate = unskilled["success_rate"].as_f64().expect("rate");
    assert!(skilled_rate >= 0.8, "skilled success {skilled_rate}");
    assert!(
        (0.1..=0.6).contains(&unskilled_rate) && unskilled_rate <= skilled_rate - 0.3,
        "unskilled success {unskilled_rate} must be clearly below skilled {skilled_rate}"
    );
}
