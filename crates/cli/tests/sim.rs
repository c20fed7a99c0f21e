//! End-to-end test of `diversign sim` on the bundled script.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

#[test]
fn bundled_script_completes_every_task_in_the_right_direction() {
    let script = root().join("data/sim/demo.json");
    let out = tmp("sim");
    ok(&["sim", "--script", script.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let tasks = report.as_array().unwrap();
    assert_eq!(tasks.len(), 6);
    for t in tasks {
        assert_eq!(t["success"], true, "{t}");
    }
    let track = tasks.iter().find(|t| t["command"] == "track").unwrap();
    assert!(track["mean_tracking_error_px"].as_f64().unwrap() < 40.0, "{track}");
    let names: Vec<String> = commands(&out.join("commands.jsonl")).into_iter().map(|c| c.1).collect();
    assert_eq!(
        names,
        [
            "hold",
            "descend",
            "hold",
            "ascend",
            "hold",
            "left",
            "hold",
            "right",
            "hold",
            "track",
            "track_end",
            "hold",
            "surface"
        ]
    );
    assert!(out.join("tracking_error.svg").exists());
    // A bad script is a clear error.
    let bad = out.join("bad.json");
    std::fs::write(&bad, r#"{"duration_s": 5, "diver": {"x": 3, "y": 0, "depth": 5}, "gestures": [{"at": 1, "gesture": "Wave", "for": 1}]}"#).unwrap();
    fail(&["sim", "--script", bad.to_str().unwrap(), "--out", out.to_str().unwrap()], "Wave");
}
