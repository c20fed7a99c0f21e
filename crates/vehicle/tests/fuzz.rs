//! Fuzz: the simulator script (JSON) on thousands of mutants of the bundled one, parsed and
//! checked as `diversign sim` does; none may panic, and a script that passes the check stays
//! small enough to run.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

#[path = "../../core/tests/mutate/mod.rs"]
mod mutate;

use diversign_core::Vocabulary;
use diversign_vehicle::scenario::{check, Script, MAX_FRAMES};

#[test]
fn sim_script_parser_never_panics() {
    let v = Vocabulary::default_set();
    let text = include_str!("../../../data/sim/demo.json");
    mutate::campaign("sim-script", &[text.as_bytes().to_vec()], mutate::iterations(5000), |b| {
        let Ok(s) = serde_json::from_slice::<Script>(b) else { return false };
        let ok = check(&s, &v).is_ok();
        if ok {
            assert!(s.duration_s * s.fps <= MAX_FRAMES as f64);
        }
        ok
    });
}
