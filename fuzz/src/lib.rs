//! What the fuzz tests share: how many inputs each boundary gets, input
//! strategies (floats that include NaN, infinities and huge values; byte
//! strings mutated from a valid one), and the report each test prints.
//!
//! `TELEOP_FUZZ_CASES` sets the inputs per boundary (default 2,000, the CI
//! size); the figures in the README come from
//! `TELEOP_FUZZ_CASES=100000 cargo test --release -p teleop-fuzz -- --nocapture`.

#![warn(missing_docs)]

use std::cell::Cell;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// Inputs per boundary: `TELEOP_FUZZ_CASES`, else 2,000.
pub fn cases() -> u32 {
    std::env::var("TELEOP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2_000)
}

/// A runner for [`cases`] inputs, seeded (the same inputs every run), with
/// no failure files written into the source tree.
pub fn runner() -> TestRunner {
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        max_shrink_iters: 200,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        proptest::test_runner::TestRng::from_seed(
            proptest::test_runner::RngAlgorithm::ChaCha,
            &[7; 32],
        ),
    )
}

/// A float as a hostile sender would pick it: plausible, any bit pattern,
/// NaN, an infinity, or huge.
pub fn hostile_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -2.0f32..2.0,
        2 => any::<f32>(),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => prop_oneof![Just(1e30f32), Just(-1e30f32), Just(f32::MAX), Just(f32::MIN_POSITIVE)],
    ]
}

/// Eight action values: plausible, huge but finite (to drive the arm into
/// its limits), or hostile element by element.
pub fn action_values() -> impl Strategy<Value = [f32; 8]> {
    prop_oneof![
        6 => proptest::array::uniform8(-0.5f32..0.5),
        2 => proptest::array::uniform8(-1e30f32..1e30),
        2 => proptest::array::uniform8(hostile_f32()),
    ]
}

/// One change to a byte string.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// Flip one bit at (index mod length).
    Flip(usize, u8),
    /// Set one byte.
    Set(usize, u8),
    /// Cut to (index mod length + 1) bytes.
    Truncate(usize),
    /// Append bytes.
    Extend(Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0u8..8).prop_map(|(i, b)| Mutation::Flip(i, b)),
        4 => (any::<usize>(), any::<u8>()).prop_map(|(i, v)| Mutation::Set(i, v)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => proptest::collection::vec(any::<u8>(), 1..64).prop_map(Mutation::Extend),
    ]
}

/// Applies `mutations` to `bytes`.
pub fn mutate(mut bytes: Vec<u8>, mutations: &[Mutation]) -> Vec<u8> {
    for m in mutations {
        let n = bytes.len();
        match m {
            Mutation::Flip(i, b) if n > 0 => bytes[i % n] ^= 1 << b,
            Mutation::Set(i, v) if n > 0 => bytes[i % n] = *v,
            Mutation::Truncate(i) if n > 0 => bytes.truncate(i % n + 1),
            Mutation::Extend(more) => bytes.extend_from_slice(more),
            _ => {}
        }
    }
    bytes
}

/// Byte strings near `valid` (1 to 8 mutations), or random ones.
pub fn bytes_near(valid: Vec<u8>, max_random: usize) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        8 => proptest::collection::vec(mutation(), 1..8)
            .prop_map(move |ms| mutate(valid.clone(), &ms)),
        2 => proptest::collection::vec(any::<u8>(), 0..max_random),
    ]
}

/// Counts of one boundary's run.
#[derive(Debug, Default)]
pub struct Tally {
    /// Inputs tried.
    pub tried: Cell<u64>,
    /// Inputs refused (each one counted by the code under test).
    pub rejected: Cell<u64>,
    /// Bad values that reached a motor (must stay 0).
    pub reached_motor: Cell<u64>,
}

impl Tally {
    /// One input tried; `rejected` if it was refused.
    pub fn record(&self, rejected: bool) {
        self.tried.set(self.tried.get() + 1);
        if rejected {
            self.rejected.set(self.rejected.get() + 1);
        }
    }

    /// Prints the boundary's line (`--nocapture` shows it).
    pub fn report(&self, boundary: &str) {
        println!(
            "fuzz {boundary}: {} inputs, {} rejected, {} reached a motor",
            self.tried.get(),
            self.rejected.get(),
            self.reached_motor.get()
        );
    }
}
