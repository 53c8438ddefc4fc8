//! Config validation, tick accounting and the timeout.

use teleop_sim::{EpisodeStatus, PickPlace, SimConfig, SimError};

#[test]
fn default_config_is_valid() {
    let c = SimConfig::default();
    assert!(c.validate().is_ok());
    assert_eq!(c.substeps_per_tick(), 12);
    assert_eq!(c.solver_iterations, 4);
    assert_eq!(c.episode_timeout, 30.0);
}

#[test]
fn bad_fields_are_named() {
    let base = SimConfig::default();
    let cases: Vec<(SimConfig, &str)> = vec![
        (
            SimConfig {
                control_period: 0.0,
                ..base
            },
            "control_period",
        ),
        (
            SimConfig {
                control_period: f64::NAN,
                ..base
            },
            "control_period",
        ),
        (
            SimConfig {
                physics_dt: -1.0,
                ..base
            },
            "physics_dt",
        ),
        (
            SimConfig {
                physics_dt: 0.1,
                control_period: 0.05,
                ..base
            },
            "physics_dt",
        ),
        (
            SimConfig {
                solver_iterations: 0,
                ..base
            },
            "solver_iterations",
        ),
        (
            SimConfig {
                episode_timeout: f64::INFINITY,
                ..base
            },
            "episode_timeout",
        ),
        (
            SimConfig {
                gripper_max_speed: 0.0,
                ..base
            },
            "gripper_max_speed",
        ),
    ];
    for (cfg, field) in cases {
        match cfg.validate() {
            Err(SimError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
        let err = PickPlace::new(cfg).unwrap_err();
        assert!(err.to_string().contains(field), "{err}");
    }
}

#[test]
fn idle_episode_times_out_and_latches() {
    for period in [0.1, 0.05, 0.01] {
        let cfg = SimConfig {
            control_period: period,
            episode_timeout: 1.0,
            ..Default::default()
        };
        let mut sim = PickPlace::new(cfg).unwrap();
        sim.reset(2);
        let expect = (1.0 / period).round() as u64;
        let mut status = EpisodeStatus::Running;
        let mut ticks = 0;
        while status == EpisodeStatus::Running {
            status = sim.step();
            ticks += 1;
            assert!(ticks <= expect);
        }
        assert_eq!(status, EpisodeStatus::Timeout);
        assert_eq!(sim.elapsed_ticks(), expect);
        assert!((sim.elapsed_time() - 1.0).abs() < 1e-9);
        assert_eq!(sim.step(), EpisodeStatus::Timeout, "latched");
        // The cube never moved.
        let c = sim.cube_start();
        let p = sim.cube_position();
        assert!((p[0] as f64 - c[0]).abs() < 1e-4 && (p[2] as f64 - c[2]).abs() < 1e-3);
        sim.reset(2);
        assert_eq!(sim.elapsed_ticks(), 0);
        assert_eq!(sim.status(), EpisodeStatus::Running);
    }
}

#[test]
fn simulator_can_move_to_a_driver_thread() {
    fn is_send<T: Send>() {}
    is_send::<PickPlace>();
}
