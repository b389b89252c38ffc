//! The property tests' configuration, shared by every crate's `tests/properties.rs`.
use proptest::prelude::ProptestConfig;

/// `cases` random cases from a fixed seed (the same inputs on every run; a failing case is
/// reproduced by the seed, and shrunk, rather than stored).
pub fn fixed_cases(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261224),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}
