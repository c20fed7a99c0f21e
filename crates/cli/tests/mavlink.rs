//! Sharing the vehicle with the pilot, through the binary: `run --vehicle mavlink:…` with its
//! console, against the pymavlink ArduSub peer (`crates/vehicle/tests/fake_ardusub.py`: ArduSub's
//! mode numbers, its GCS id, COMMAND_ACKs, a BlueOS hub's other heartbeats, the pilot's Cockpit).
//! One paced run of the bundled demo session, in which the test plays the pilot and the operator:
//! nothing is sent before control is given; a forwarding joystick refuses it; pause is one neutral
//! then silence; a mode change by the pilot and the pilot's joystick each make diversign yield at
//! once; every command's delivery (withheld, sent, acknowledged, refused) is recorded right.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;
#[path = "../../vehicle/tests/peer/mod.rs"]
mod peer;
use peer::now;
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

const JSON: (&str, &str) = ("Content-Type", "application/json");

fn python() -> String {
    let py = std::env::var("DIVERSIGN_PYMAVLINK_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&py)
        .args(["-c", "import pymavlink"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(ok, "{py} cannot import pymavlink: run ./scripts/test (it installs it)");
    py
}

fn control(addr: &str, body: &str) -> (u16, String) {
    http(addr, "POST", "/api/control", &[JSON], body)
}

/// The demo session's vocabulary with two gestures asking for a mode: Surfacing (at 7.0 s) and
/// Left (at 10.0 s) mean `surface`.
fn vocabulary(dir: &Path) -> String {
    let v = std::fs::read_to_string(root().join("data/vocabulary.csv")).unwrap();
    let v = v.replace("Surfacing,ascend,", "Surfacing,surface,").replace("Left,left,", "Left,surface,");
    let p = dir.join("vocabulary.csv");
    std::fs::write(&p, v).unwrap();
    p.display().to_string()
}

#[test]
fn the_pilot_always_wins_and_every_command_says_what_became_of_it() {
    let py = python();
    let dir = tmp("shared");
    let (trig, out, rec) = (dir.join("pilot"), dir.join("peer.json"), dir.join("rec"));
    std::fs::create_dir_all(&trig).unwrap();
    // On a port the system chooses (kept by the peer), the plan given once it listens. Armed in
    // MANUAL, as a pilot leaves it; SURFACE refused the first time it is asked.
    let (mut peer, port, _) = peer::start(
        &py,
        &out,
        Some(&trig),
        |t0| serde_json::json!({"mode": 19, "refuse_once": [9], "phases": [{"until": t0 + 150.0, "armed": true}]}),
    );
    let vocab = vocabulary(&dir);
    let mut run = Child::spawn(&[
        "run",
        "--source",
        &format!("playlist:{}", root().join("data/demo/session.txt").display()),
        "--pace",
        "--vocabulary",
        &vocab,
        // The timeline below (when SURFACE is asked, refused, asked again) is laid out under the
        // paper's logic; what the MAVLink side does does not depend on the condition.
        "--condition",
        "full",
        "--vehicle",
        &format!("mavlink:udpout:127.0.0.1:{port}"),
        "--serve",
        "127.0.0.1:0",
        "--record",
        rec.to_str().unwrap(),
        "--linger",
        "4",
    ]);
    let addr = run.console_addr();
    let t_start = now();
    // What the test did, and when (epoch seconds).
    let mut at: std::collections::BTreeMap<&str, f64> = Default::default();
    let mut step = 0;
    let mut alarm_state = None::<Value>;
    let mut released_state = None::<Value>;
    let until = Instant::now() + Duration::from_secs(120);
    let last = loop {
        assert!(Instant::now() < until, "the run did not end: {}", run.wait_line("run:", 1));
        let st = get_json(&addr, "/api/state");
        let t = st["t"].as_f64().unwrap();
        if !st["running"].as_bool().unwrap() {
            break st;
        }
        match step {
            // (Once the peer is up and heard: a Python start takes a moment.)
            0 if t >= 0.3 && st["vehicle"]["heard"] == true => {
                released_state = Some(st.clone());
                std::fs::write(trig.join("joystick"), "").unwrap();
                at.insert("joystick on", now());
                step += 1;
            }
            1 if now() > at["joystick on"] + 0.3 => {
                let (code, body) = control(&addr, r#"{"paused": false}"#);
                assert_eq!(code, 409, "given control while a joystick forwards: {body}");
                assert!(body.contains("joystick") && body.contains("255/240"), "{body}");
                step += 1;
            }
            2 => {
                std::fs::remove_file(trig.join("joystick")).unwrap();
                at.insert("joystick off", now());
                step += 1;
            }
            3 if t >= 2.3 && now() > at["joystick off"] + 1.1 => {
                at.insert("take 1", now());
                let (code, body) = control(&addr, r#"{"paused": false}"#);
                assert_eq!(code, 200, "{body}");
                step += 1;
            }
            4 if t >= 3.5 => {
                assert_eq!(st["vehicle"]["control"], "diver", "{st}");
                at.insert("pause", now());
                assert_eq!(control(&addr, r#"{"paused": true}"#).0, 200);
                at.insert("paused", now());
                step += 1;
            }
            5 if t >= 4.5 => {
                assert_eq!(st["vehicle"]["control"], "released", "{st}");
                at.insert("take 2", now());
                assert_eq!(control(&addr, r#"{"paused": false}"#).0, 200);
                step += 1;
            }
            6 if (7.6..9.0).contains(&t) && alarm_state.is_none() => alarm_state = Some(st.clone()),
            6 if t >= 14.3 => {
                // The pilot picks MANUAL in Cockpit.
                std::fs::write(trig.join("mode"), "19").unwrap();
                at.insert("pilot mode", now());
                step += 1;
            }
            7 if t >= 18.0 => {
                assert_eq!(st["vehicle"]["control"], "pilot", "{st}");
                assert_eq!(st["paused"], true);
                at.insert("take 3", now());
                assert_eq!(control(&addr, r#"{"paused": false}"#).0, 200);
                step += 1;
            }
            8 if t >= 19.5 => {
                std::fs::write(trig.join("joystick"), "").unwrap();
                at.insert("joystick 2", now());
                step += 1;
            }
            _ => {}
        }
        std::thread::sleep(Duration::from_millis(40));
    };
    assert_eq!(step, 9, "the run ended before the test's steps: {at:?}");
    let (status, stderr) = run.wait(60);
    std::fs::write(trig.join("stop"), "").unwrap();
    // (The stop trigger ends it; bounded all the same.)
    assert!(peer::wait(&mut peer, 30).success());
    assert!(status.success(), "{stderr}");
    let log: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();

    // Before control was given: presence heartbeats only, nothing that commands.
    let released = released_state.unwrap();
    assert_eq!(
        (&released["vehicle"]["control"], &released["paused"]),
        (&Value::from("released"), &Value::from(true))
    );
    let ours = |m: &&Value| m["sys"] == 255 && m["comp"] == 193;
    let commanding = |ty: &str| {
        log.iter()
            .filter(ours)
            .filter(|m| m["type"] == ty)
            .map(|m| m["t"].as_f64().unwrap())
            .collect::<Vec<f64>>()
    };
    let (mc, cl) = (commanding("MANUAL_CONTROL"), commanding("COMMAND_LONG"));
    let count = |v: &[f64], a: f64, b: f64| v.iter().filter(|t| **t > a && **t < b).count();
    assert!(log.iter().any(|m| m["type"] == "HEARTBEAT" && m["sys"] == 1 && m["comp"] == 193));
    assert_eq!(
        log.iter().filter(|m| m["sys"] == 255 && m["comp"] != 193).count(),
        0,
        "no other GCS identity"
    );
    assert!(log.iter().filter(|m| m["type"] == "MANUAL_CONTROL").all(|m| m["obeyed"] == true));
    for (what, a, b) in [
        ("before control was given", t_start - 5.0, at["take 1"]),
        ("paused (after its one neutral)", at["paused"] + 0.1, at["take 2"]),
        ("after the pilot's mode change", at["pilot mode"] + 0.2, at["take 3"]),
        ("after the pilot's joystick", at["joystick 2"] + 0.2, now()),
    ] {
        assert_eq!(count(&mc, a, b) + count(&cl, a, b), 0, "sent {what}");
    }
    // In control: a steady stream.
    assert!(count(&mc, at["take 1"] + 0.2, at["pause"]) as f64 >= 10.0 * (at["pause"] - at["take 1"] - 0.4));
    // Pause: the stream ends with a neutral by the time the control is answered, then silence.
    let t_of = |m: &Value| m["t"].as_f64().unwrap();
    let paused: Vec<&Value> = log
        .iter()
        .filter(ours)
        .filter(|m| m["type"] == "MANUAL_CONTROL" && t_of(m) > at["pause"] && t_of(m) < at["take 2"])
        .collect();
    let last_mc = paused.last().expect("the neutral after the pause");
    assert_eq!(
        (&last_mc["x"], &last_mc["y"], &last_mc["z"], &last_mc["r"]),
        (&0.into(), &0.into(), &500.into(), &0.into())
    );
    assert!(t_of(last_mc) < at["paused"] + 0.1, "still sending after the pause was answered");
    // Modes: asked once each, answered: ALT_HOLD on taking control (the vehicle was in MANUAL),
    // SURFACE refused at 7.0 s (not repeated), SURFACE accepted at 10.0 s, ALT_HOLD at 12.5 s and
    // on taking control again after the pilot's MANUAL.
    let modes: Vec<(f64, i64)> = log
        .iter()
        .filter(ours)
        .filter(|m| m["type"] == "COMMAND_LONG" && m["command"] == 176)
        .map(|m| (m["param2"].as_f64().unwrap(), m["result"].as_i64().unwrap()))
        .collect();
    assert_eq!(modes, [(2.0, 0), (9.0, 4), (9.0, 0), (2.0, 0), (2.0, 0)], "(mode, MAV_RESULT)");

    // The recording: every command with what became of it when issued.
    let pairs = |list: &[Value]| -> Vec<(String, String)> {
        list.iter()
            .map(|c| {
                (c["command"].as_str().unwrap().to_string(), c["delivery"].as_str().unwrap().to_string())
            })
            .collect()
    };
    let cmds = lines(&rec.join("commands.jsonl"));
    let got = pairs(&cmds);
    let want = [
        ("hold", "withheld"),
        ("descend", "withheld"),
        ("hold", "sent"),
        ("surface", "pending"),
        ("hold", "pending"),
        ("surface", "pending"),
        ("hold", "pending"),
        ("right", "sent"),
        ("hold", "withheld"),
        ("track", "withheld"),
        ("track_end", "withheld"),
        ("hold", "withheld"),
    ];
    assert_eq!(got, want.map(|(a, b)| (a.to_string(), b.to_string())));
    for c in &cmds {
        assert_eq!(c["sent"].as_bool().unwrap_or(true), c["delivery"] != "withheld", "{c}");
    }
    let why = |i: usize| cmds[i]["why"].as_str().unwrap_or("").to_string();
    assert!(why(0).contains("not given control yet"), "{}", why(0));
    assert!(why(8).contains("the pilot changed the mode to MANUAL"), "{}", why(8));
    assert!(why(11).contains("joystick") && why(11).contains("255/240"), "{}", why(11));
    // …and the answers that came later, in the states' vehicle status.
    let states = lines(&rec.join("states.jsonl"));
    let answered = pairs(
        &states
            .iter()
            .rev()
            .find_map(|s| s["vehicle"]["deliveries"].as_array().filter(|d| d.len() == 6).cloned())
            .expect("a state listing the six commands the vehicle was sent"),
    );
    let want = [
        ("hold", "sent"),
        ("surface", "refused"),
        ("hold", "acknowledged"),
        ("surface", "acknowledged"),
        ("hold", "acknowledged"),
        ("right", "sent"),
    ];
    assert_eq!(answered, want.map(|(a, b)| (a.to_string(), b.to_string())));
    assert!(states.iter().all(|s| s["vehicle"]["kind"] == "mavlink"));

    // What the operator saw: the refusal and the disagreeing modes as alarms, telemetry, ages.
    let alarm = alarm_state.expect("a state between 7.6 and 9.0 s");
    let alarms = alarm["vehicle"]["alarms"].to_string();
    assert!(alarms.contains("refused SURFACE") && alarms.contains("mode asked SURFACE"), "{alarms}");
    let v = &last["vehicle"];
    assert_eq!(v["control"], "pilot", "{v}");
    assert!(v["control_why"].as_str().unwrap().contains("255/240"), "{v}");
    assert_eq!((v["depth_m"].as_f64(), v["heading_deg"].as_i64()), (Some(3.2), Some(87)), "{v}");
    assert_eq!((v["battery_v"].as_f64(), v["battery_pct"].as_i64()), (Some(15.8), Some(76)), "{v}");
    assert!(v["heartbeat_age_s"].as_f64().unwrap() < 1.5, "{v}");
    assert!(last["frame_age_s"].as_f64().unwrap() < 1.5, "{last}");
    assert!(stderr.contains("control: pilot — the pilot changed the mode to MANUAL"), "{stderr}");
    assert!(stderr.contains("not sent to the vehicle: withheld"), "{stderr}");
}
