//! Every input under fuzz/regressions/<target>/ (each one a fuzzer finding, fixed) and every
//! seed under fuzz/seeds/<target>/ goes through its target again: none may panic.
use std::path::Path;

#[test]
fn every_recorded_input_runs_without_a_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut ran = 0;
    for (name, target) in flashplan_fuzz::TARGETS {
        for dir in ["seeds", "regressions"] {
            let Ok(entries) = std::fs::read_dir(root.join(dir).join(name)) else { continue };
            for entry in entries {
                let path = entry.unwrap().path();
                let data = std::fs::read(&path).unwrap();
                let outcome = std::panic::catch_unwind(|| target(&data));
                assert!(outcome.is_ok(), "{name} panicked on {}", path.display());
                ran += 1;
            }
        }
    }
    // Every target has at least its seed.
    assert!(ran >= flashplan_fuzz::TARGETS.len(), "found {ran} inputs");
}
