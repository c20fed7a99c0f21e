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
    // Values that would give silent garbage are refused by name (issue 20, item 14).
    let demo: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&script).unwrap()).unwrap();
    type Case<'a> = (&'a str, &'a [(&'a str, serde_json::Value)], &'a str);
    let cases: [Case; 4] = [
        (
            "depth",
            &[("/start_depth", serde_json::json!(1e308))],
            "start_depth 1e308: expected metres in [0, 11000]",
        ),
        (
            "reject2",
            &[("/noise/reject", serde_json::json!(2))],
            "noise.reject 2: expected a probability in [0, 1]",
        ),
        ("reject-1", &[("/noise/reject", serde_json::json!(-1))], "noise.reject -1: expected a probability"),
        (
            "sum",
            &[("/noise/reject", serde_json::json!(0.5)), ("/noise/confuse", serde_json::json!(0.9))],
            "reject + none + confuse = 1.450 is more than 1",
        ),
    ];
    for (name, patches, needle) in cases {
        let mut s = demo.clone();
        if s.get("noise").is_none() {
            s["noise"] = serde_json::json!({});
        }
        for (ptr, v) in patches {
            let (parent, key) = ptr.rsplit_once('/').unwrap();
            let target = if parent.is_empty() { &mut s } else { s.pointer_mut(parent).unwrap() };
            target[key] = v.clone();
        }
        let p = out.join(format!("bad-{name}.json"));
        std::fs::write(&p, s.to_string()).unwrap();
        let o = out.join(format!("out-{name}"));
        fail(&["sim", "--script", p.to_str().unwrap(), "--out", o.to_str().unwrap()], needle);
    }
}
