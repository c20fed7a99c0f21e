//! Sharing the vehicle with the pilot, through the binary: `run --vehicle mavlink:…` with its
//! console, against the pymavlink ArduSub peer (`crates/vehicle/tests/fake_ardusub.py`: ArduSub's
//! mode numbers, its GCS id, COMMAND_ACKs, a BlueOS hub's other heartbeats, the pilot's Cockpit).
//! One paced run of the bundled demo session, in which the test plays the pilot and the operator:
//! nothing is sent before control is given; a forwarding joystick refuses it; a pause keeps the
//! vehicle at station with neutral sticks; a mode change by the pilot and the pilot's joystick each make diversign yield at
//! once; every command's delivery (withheld, sent, acknowledged, refused) is recorded right.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;
#[path = "../../vehicle/tests/peer/mod.rs"]
mod peer;
use peer::now;
use serde_json::Value;
use std::path::{Path, PathBuf};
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
    let log = stop_peer(&mut peer, &trig, &out);
    assert!(status.success(), "{stderr}");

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
        ("after the pilot's mode change", at["pilot mode"] + 0.2, at["take 3"]),
        ("after the pilot's joystick", at["joystick 2"] + 0.2, now()),
    ] {
        assert_eq!(count(&mc, a, b) + count(&cl, a, b), 0, "sent {what}");
    }
    // In control: a steady stream.
    assert!(count(&mc, at["take 1"] + 0.2, at["pause"]) as f64 >= 10.0 * (at["pause"] - at["take 1"] - 0.4));
    // Pause: diversign was the last to command, so it keeps the vehicle at station with neutral
    // sticks at the control rate (ArduSub's pilot-input failsafe would disarm it 3 s into a
    // silent pause) and asks no mode, until control is given again.
    let paused: Vec<&Value> = log
        .iter()
        .filter(ours)
        .filter(|m| m["type"] == "MANUAL_CONTROL" && t_of(m) > at["paused"] + 0.1 && t_of(m) < at["take 2"])
        .collect();
    let span = at["take 2"] - at["paused"] - 0.1;
    assert!(paused.len() as f64 >= 10.0 * span - 2.0, "{} neutrals in {span:.2} s of pause", paused.len());
    assert!(paused.iter().all(|m| neutral(m)), "sticks that were not neutral while paused");
    assert_eq!(count(&cl, at["pause"] + 0.05, at["take 2"]), 0, "a mode asked while paused");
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
    assert!(
        stderr.contains("vehicle: first heard at") && stderr.contains("(armed, mode MANUAL)"),
        "{stderr}"
    );
}

/// A playlist in `dir` of the hand fixtures `stills` (path under crates/hands/tests/fixtures,
/// seconds each), played `times` times over.
fn playlist(dir: &Path, stills: &[(&str, f64)], times: usize) -> String {
    let fixtures = root().join("crates/hands/tests/fixtures");
    let one: String = stills.iter().map(|(p, s)| format!("{} {s}\n", fixtures.join(p).display())).collect();
    let p = dir.join("session.txt");
    std::fs::write(&p, one.repeat(times)).unwrap();
    format!("playlist:{}", p.display())
}

/// Hold then Diving, over and over: a diver who keeps asking to descend.
const DESCENDING: [(&str, f64); 2] = [("sparrow/open_palm/0.jpg", 0.6), ("sparrow/thumbs_down/0.jpg", 1.4)];

/// `diversign run` of the descending diver (`times` times over, a playlist in `dir`), paced,
/// against the fake on `port`, with `extra` flags.
fn descending_run(dir: &Path, times: usize, port: u16, extra: &[&str]) -> Child {
    let (src, vehicle) = (playlist(dir, &DESCENDING, times), format!("mavlink:udpout:127.0.0.1:{port}"));
    let mut args = vec!["run", "--source", &src, "--pace", "--vehicle", &vehicle];
    args.extend(extra);
    Child::spawn(&args)
}

/// Ends the fake (the stop trigger in its folder `trig`, bounded all the same) and reads its log
/// `out`: every message it received and what its pilot did.
fn stop_peer(peer: &mut std::process::Child, trig: &Path, out: &Path) -> Vec<Value> {
    std::fs::write(trig.join("stop"), "").unwrap();
    assert!(peer::wait(peer, 30).success());
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

fn signal(child: &std::process::Child, sig: &str) {
    let st = std::process::Command::new("kill").args([sig, &child.id().to_string()]).status().unwrap();
    assert!(st.success(), "kill {sig}");
}

fn ours(m: &Value) -> bool {
    m["sys"] == 255 && m["comp"] == 193
}

fn neutral(m: &Value) -> bool {
    m["x"] == 0 && m["y"] == 0 && m["z"] == 500 && m["r"] == 0
}

fn t_of(m: &Value) -> f64 {
    m["t"].as_f64().unwrap()
}

/// Asks for control until it is given (the vehicle is listened to for 1 s first, and a joystick
/// that just stopped must have been quiet for 1 s); every refusal says one of those reasons.
/// Returns the time just before the request that was granted.
fn give_control(addr: &str) -> f64 {
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        // The moment before the request that gave control: what the run says of it (its
        // STATUSTEXT, stamped by the peer) can come before the answer reaches this thread.
        let asked = now();
        let (code, body) = control(addr, r#"{"paused": false}"#);
        if code == 200 {
            return asked;
        }
        assert_eq!(code, 409, "{body}");
        assert!(body.contains("heard for only") || body.contains("joystick"), "{body}");
        assert!(Instant::now() < until, "control never given: {body}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The pymavlink ArduSub peer with the pilot-input failsafe on (3 s without MANUAL_CONTROL from
/// the GCS id disarms), in MANUAL and armed for 90 s, its pilot's trigger folder in `dir`:
/// the peer, its port, the trigger folder and its log.
fn failsafe_peer(dir: &Path) -> (std::process::Child, u16, PathBuf, PathBuf) {
    let (trig, out) = (dir.join("pilot"), dir.join("peer.json"));
    std::fs::create_dir_all(&trig).unwrap();
    let (peer, port, _) = peer::start(
        &python(),
        &out,
        Some(&trig),
        |t0| serde_json::json!({"mode": 19, "pilot_input_failsafe": 3.0, "phases": [{"until": t0 + 90.0, "armed": true}]}),
    );
    (peer, port, trig, out)
}

/// Waits (at most 60 s from `since`) until the console on `addr` says what `ok` looks for.
fn wait_state(addr: &str, since: Instant, what: &str, ok: impl Fn(&Value) -> bool) {
    let until = since + Duration::from_secs(60);
    loop {
        let st = get_json(addr, "/api/state");
        if ok(&st) {
            return;
        }
        assert!(Instant::now() < until, "{what}: {st}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A MANUAL_CONTROL descending (heave below neutral).
fn descending(st: &Value) -> bool {
    st["vehicle"]["sticks"][2].as_i64().is_some_and(|z| z < 500)
}

/// A pause with ArduSub's pilot-input failsafe on (3 s without MANUAL_CONTROL from the GCS id
/// disarms): diversign keeps the vehicle armed at station with neutral sticks through a 5 s
/// pause, goes silent at once when the pilot's joystick is heard, and the failsafe fires 3 s after
/// the pilot lets go (so the fake does model it). SIGINT after the takeover: the stop's safety
/// hold is recorded as withheld, with why, and nothing went over the wire.
#[test]
fn a_pause_keeps_the_vehicle_armed_until_the_pilot_takes_over_and_the_stop_record_is_true_to_the_wire() {
    let py = python();
    let dir = tmp("keeping");
    let (trig, out, rec) = (dir.join("pilot"), dir.join("peer.json"), dir.join("rec"));
    std::fs::create_dir_all(&trig).unwrap();
    // The pilot flies first (joystick forwarding), in MANUAL.
    std::fs::write(trig.join("joystick"), "").unwrap();
    let (mut peer, port, _) = peer::start(
        &py,
        &out,
        Some(&trig),
        |t0| serde_json::json!({"mode": 19, "pilot_input_failsafe": 3.0, "phases": [{"until": t0 + 150.0, "armed": true}]}),
    );
    let mut run =
        descending_run(&dir, 60, port, &["--serve", "127.0.0.1:0", "--record", rec.to_str().unwrap()]);
    let addr = run.console_addr();
    let mut at: std::collections::BTreeMap<&str, f64> = Default::default();
    let mut pause_state = None::<Value>;
    let mut step = 0;
    let until = Instant::now() + Duration::from_secs(100);
    while step < 7 {
        assert!(Instant::now() < until, "stuck at step {step}: {at:?} {}", run.stderr.lock().unwrap());
        let st = get_json(&addr, "/api/state");
        assert!(st["running"].as_bool().unwrap(), "the run ended at step {step}: {st}");
        let v = &st["vehicle"];
        match step {
            0 if v["heard"] == true => {
                // The pilot hands over: the joystick stops forwarding.
                std::fs::remove_file(trig.join("joystick")).unwrap();
                at.insert("joystick off", now());
                step += 1;
            }
            1 if now() > at["joystick off"] + 1.0 => {
                at.insert("take", give_control(&addr));
                step += 1;
            }
            // Once the diver's descend is on the wire.
            2 if v["control"] == "diver" && v["sticks"][2].as_i64().is_some_and(|z| z < 500) => {
                assert_eq!(control(&addr, r#"{"paused": true}"#).0, 200);
                at.insert("pause", now());
                step += 1;
            }
            3 if now() > at["pause"] + 4.0 => {
                // Past the 3 s the firmware allows without pilot input.
                pause_state = Some(st.clone());
                step += 1;
            }
            4 if now() > at["pause"] + 5.0 => {
                std::fs::write(trig.join("joystick"), "").unwrap();
                step += 1;
            }
            5 if v["control"] == "pilot" => {
                at.insert("pilot", now());
                // The pilot lets go: nobody sends MANUAL_CONTROL now, and the failsafe disarms.
                std::fs::remove_file(trig.join("joystick")).unwrap();
                step += 1;
            }
            6 if v["armed"] == false => {
                signal(&run.child, "-INT");
                step += 1;
            }
            _ => {}
        }
        std::thread::sleep(Duration::from_millis(40));
    }
    let (status, stderr) = run.wait(60);
    let log = stop_peer(&mut peer, &trig, &out);
    assert_eq!(status.code(), Some(130), "{stderr}");
    let pilot = |what: &str| -> Vec<f64> {
        log.iter().filter(|m| m["type"] == "PILOT" && m["what"] == what).map(t_of).collect()
    };
    let (on, off, failsafe) = (pilot("joystick on"), pilot("joystick off"), pilot("failsafe"));
    assert_eq!((on.len(), off.len()), (2, 2), "the pilot's joystick on, off, on, off: {on:?} {off:?}");
    // The failsafe fired once, 3 s after the pilot let go, not during the pause.
    assert_eq!(failsafe.len(), 1, "{failsafe:?}");
    assert!(
        (off[1] + 2.95..off[1] + 3.6).contains(&failsafe[0]),
        "failsafe at {} after {}",
        failsafe[0],
        off[1]
    );
    // Through the pause: neutral sticks at the control rate, no mode request.
    let mc: Vec<&Value> = log.iter().filter(|m| ours(m) && m["type"] == "MANUAL_CONTROL").collect();
    let paused: Vec<&&Value> = mc.iter().filter(|m| t_of(m) > at["pause"] + 0.1 && t_of(m) < on[1]).collect();
    let span = on[1] - at["pause"] - 0.1;
    assert!(paused.len() as f64 >= 10.0 * span, "{} neutrals in {span:.2} s of pause", paused.len());
    assert!(paused.iter().all(|m| neutral(m)), "sticks that were not neutral while paused");
    assert!(mc.iter().any(|m| t_of(m) < at["pause"] && m["z"].as_i64().unwrap() < 500), "never descended");
    // The pilot's joystick silences it at once, for good.
    let after: Vec<&Value> =
        log.iter().filter(|m| ours(m) && m["type"] != "HEARTBEAT" && t_of(m) > on[1] + 0.15).collect();
    assert!(after.is_empty(), "sent after the pilot's joystick: {after:?}");
    let ps = pause_state.unwrap();
    let pv = &ps["vehicle"];
    assert_eq!(
        (&pv["control"], &pv["armed"], &pv["keeping_station"]),
        (&"released".into(), &true.into(), &true.into()),
        "{ps}"
    );
    // The record: the stop's hold went nowhere, and says why.
    let cmds = lines(&rec.join("commands.jsonl"));
    let last = cmds.last().unwrap();
    assert_eq!(last["safety"], "stopped by SIGINT", "{last}");
    assert_eq!(
        (&last["command"], &last["delivery"], &last["sent"]),
        (&"hold".into(), &"withheld".into(), &false.into()),
        "{last}"
    );
    let why = last["why"].as_str().unwrap();
    assert!(why.contains("pilot") && why.contains("255/240"), "{why}");
    assert!(stderr.contains("by the operator (console)"), "{stderr}");
    // What the pilot's ground station was told (STATUSTEXT from the vehicle's onboard component,
    // as ArduPilot grades severity: 5 notice, 6 info, 4 warning), in order, rate-limited.
    let texts: Vec<(f64, i64, &str)> = log
        .iter()
        .filter(|m| m["type"] == "STATUSTEXT" && m["sys"] == 1 && m["comp"] == 193)
        .map(|m| (t_of(m), m["severity"].as_i64().unwrap(), m["text"].as_str().unwrap()))
        .collect();
    let first = |prefix: &str, severity: i64| -> f64 {
        texts
            .iter()
            .find(|(_, s, t)| t.starts_with(prefix) && *s == severity)
            .unwrap_or_else(|| panic!("no {prefix:?} (severity {severity}) in {texts:?}"))
            .0
    };
    let given = first("diversign: control diver (given control by", 5);
    let descend = first("diversign: gesture command descend", 6);
    let released = first("diversign: control released", 5);
    let pilot_text = first("diversign: control pilot", 5);
    assert!(at["take"] < given && given < descend && descend < released, "{texts:?}");
    assert!(
        // (The peer stamps what it receives with its loop's time: the answer to its first
        // joystick message can carry the same stamp as that message.)
        released > at["pause"] && pilot_text >= on[1] && pilot_text < at["pilot"] + 1.0,
        "{texts:?} {at:?} joystick on {on:?}"
    );
    assert!(texts.iter().all(|(_, _, t)| t.len() <= 50 && t.starts_with("diversign: ")), "{texts:?}");
    assert!(texts.windows(2).all(|w| w[1].0 - w[0].0 > 0.25), "closer than the rate allows: {texts:?}");
}

/// SIGINT while the diver has control and the vehicle descends: the stop's hold is recorded as
/// sent, and the last MANUAL_CONTROL on the wire is neutral, nothing after it; the vehicle stayed
/// armed throughout (the failsafe never fired while diversign commanded).
#[test]
fn sigint_in_control_leaves_a_neutral_last_on_the_wire_and_records_the_hold_as_sent() {
    let hold = exit_in_control("sigint-in-control", Exit::Signal("-INT", 130));
    assert_eq!(hold["safety"], "stopped by SIGINT", "{hold}");
    assert_eq!(
        (&hold["delivery"], &hold["sent"], &hold["why"]),
        (&"sent".into(), &true.into(), &Value::Null),
        "{hold}"
    );
}

/// `run --take-control` with the pilot flying in MANUAL, the pilot's joystick first heard 0.4 s
/// after the vehicle: control is never taken, no MANUAL_CONTROL and no mode request ever go out,
/// and the log says why.
#[test]
fn take_control_at_start_yields_to_a_joystick_heard_in_the_listening_window() {
    let py = python();
    let dir = tmp("take-control-joystick");
    let (trig, out) = (dir.join("pilot"), dir.join("peer.json"));
    std::fs::create_dir_all(&trig).unwrap();
    let (mut peer, port, _) = peer::start(
        &py,
        &out,
        Some(&trig),
        |t0| serde_json::json!({"mode": 19, "joystick_after": 0.4, "phases": [{"until": t0 + 90.0, "armed": true}]}),
    );
    let mut run = descending_run(&dir, 40, port, &["--take-control"]);
    let line = run.wait_line("run --take-control refused", 60);
    assert!(line.contains("255/240") && line.contains("joystick"), "{line}");
    // An observation window (not a wait for readiness): nothing may follow the refusal.
    std::thread::sleep(Duration::from_millis(1500));
    signal(&run.child, "-INT");
    let (status, stderr) = run.wait(60);
    let log = stop_peer(&mut peer, &trig, &out);
    assert_eq!(status.code(), Some(130), "{stderr}");
    let hb: Vec<f64> = log
        .iter()
        .filter(|m| m["type"] == "HEARTBEAT" && m["sys"] == 1 && m["comp"] == 193)
        .map(t_of)
        .collect();
    assert!(hb.len() >= 2, "diversign's presence heartbeats: {hb:?}");
    let joy = log.iter().find(|m| m["what"] == "joystick on").map(t_of).expect("the pilot's joystick");
    assert!(joy - hb[0] < 0.9, "the joystick came {:.2} s after diversign was first heard", joy - hb[0]);
    let commanding: Vec<&Value> = log
        .iter()
        .filter(|m| ours(m) && (m["type"] == "MANUAL_CONTROL" || m["type"] == "COMMAND_LONG"))
        .collect();
    assert!(commanding.is_empty(), "commanded a vehicle the pilot was flying: {commanding:?}");
}

/// Giving control while the vehicle has never been heard (a socket that answers nothing) is
/// refused with 409 and why, and the state stays released.
#[test]
fn control_is_refused_while_the_vehicle_has_never_been_heard() {
    let dir = tmp("never-heard");
    let mute = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = mute.local_addr().unwrap().port();
    let run = descending_run(&dir, 40, port, &["--serve", "127.0.0.1:0"]);
    let addr = run.console_addr();
    // diversign's presence heartbeat reaches the socket: the link is up, the vehicle silent.
    mute.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut buf = [0u8; 512];
    assert!(mute.recv(&mut buf).unwrap() > 0);
    let (code, body) = control(&addr, r#"{"paused": false}"#);
    assert_eq!(code, 409, "{body}");
    assert!(body.contains("never been heard") && body.contains("--vehicle"), "{body}");
    let st = get_json(&addr, "/api/state");
    assert_eq!((&st["vehicle"]["control"], &st["paused"]), (&"released".into(), &true.into()), "{st}");
}

/// The BlueOS entrypoint supervises diversign: when the diversign process is killed (SIGKILL)
/// while the vehicle descends under the diver's control, a neutral MANUAL_CONTROL is on the wire
/// within 0.3 s, and the entrypoint exits with the child's status.
#[test]
fn the_entrypoint_sends_a_neutral_when_diversign_is_killed() {
    let py = python();
    let dir = tmp("entrypoint-kill");
    let (trig, out, data) = (dir.join("pilot"), dir.join("peer.json"), dir.join("data"));
    std::fs::create_dir_all(&trig).unwrap();
    let (mut peer, port, _) = peer::start(
        &py,
        &out,
        Some(&trig),
        |t0| serde_json::json!({"mode": 19, "phases": [{"until": t0 + 90.0, "armed": true}]}),
    );
    let bin = std::path::PathBuf::from(env!("CARGO_BIN_EXE_diversign"));
    let path = format!("{}:{}", bin.parent().unwrap().display(), std::env::var("PATH").unwrap_or_default());
    let mut cmd = std::process::Command::new("sh");
    cmd.arg(root().join("deploy/blueos/entrypoint.sh"))
        .args(["--pace", "--take-control"])
        .env("PATH", path)
        .env("DIVERSIGN_DATA", &data)
        .env("DIVERSIGN_TOKEN", "entrypoint-test-token")
        .env("DIVERSIGN_VEHICLE", format!("mavlink:udpout:127.0.0.1:{port}"))
        .env("DIVERSIGN_SOURCE", playlist(&dir, &DESCENDING, 40))
        .env("DIVERSIGN_BIND", "127.0.0.1")
        .env("DIVERSIGN_PORT", "0");
    let mut sh = Child::start(cmd);
    let addr = sh.console_addr();
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let st = get_json(&addr, "/api/state");
        assert!(Instant::now() < until, "never descended: {st}");
        let v = &st["vehicle"];
        if v["control"] == "diver" && v["sticks"][2].as_i64().is_some_and(|z| z < 500) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // The entrypoint's child is diversign.
    let shell = sh.child.id();
    let children = std::fs::read_to_string(format!("/proc/{shell}/task/{shell}/children")).unwrap();
    let pid = children.split_whitespace().next().expect("the entrypoint's diversign child").to_string();
    let exe = std::fs::read_link(format!("/proc/{pid}/exe")).unwrap();
    assert!(exe.ends_with("diversign"), "{exe:?}");
    assert!(std::process::Command::new("kill").args(["-KILL", &pid]).status().unwrap().success());
    let killed = now();
    let (status, stderr) = sh.wait(60);
    let log = stop_peer(&mut peer, &trig, &out);
    assert_eq!(status.code(), Some(137), "128 + SIGKILL: {stderr}");
    assert!(stderr.contains("died abnormally (exit status 137)"), "{stderr}");
    assert!(stderr.contains("vehicle: neutral MANUAL_CONTROL sent"), "{stderr}");
    let mc: Vec<&Value> = log.iter().filter(|m| ours(m) && m["type"] == "MANUAL_CONTROL").collect();
    assert!(mc.iter().any(|m| t_of(m) < killed && m["z"].as_i64().unwrap() < 500), "never descended");
    // Within 0.3 s of the kill the last stick on the wire is neutral (the fake may still be
    // reading a stick diversign sent just before it died), and so it stays.
    let by = mc.iter().rev().find(|m| t_of(m) < killed + 0.3).unwrap();
    assert!(neutral(by) && t_of(by) > killed, "the last stick 0.3 s after the kill: {by}");
    assert!(mc.iter().filter(|m| t_of(m) > killed).all(|m| neutral(m)));
}

/// How a run in control is ended, for [`exit_in_control`].
enum Exit {
    /// A signal (`kill -TERM`, …), and the exit status it gives.
    Signal(&'static str, i32),
    /// An error mid-run: the --annotate folder removed while the vehicle descends (exit 1).
    Error,
}

/// The descending diver against the pymavlink ArduSub peer (pilot-input failsafe on), given
/// control, ended by `exit` while the vehicle descends: the last MANUAL_CONTROL on the wire is
/// neutral and comes after the exit began, no mode request follows it, the failsafe never fired
/// while diversign had the vehicle, and the recording ends with the safety hold (returned).
fn exit_in_control(name: &str, exit: Exit) -> Value {
    let dir = tmp(name);
    let (rec, ann) = (dir.join("rec"), dir.join("annotated"));
    let (mut peer, port, trig, out) = failsafe_peer(&dir);
    let mut extra = vec!["--serve", "127.0.0.1:0", "--record", rec.to_str().unwrap()];
    if matches!(exit, Exit::Error) {
        extra.extend(["--annotate", ann.to_str().unwrap()]);
    }
    let mut run = descending_run(&dir, 40, port, &extra);
    let addr = run.console_addr();
    let since = Instant::now();
    wait_state(&addr, since, "never heard", |st| st["vehicle"]["heard"] == true);
    let take = give_control(&addr);
    wait_state(&addr, since, "never descended", descending);
    let began = now();
    let want = match exit {
        Exit::Signal(sig, code) => {
            signal(&run.child, sig);
            code
        }
        Exit::Error => {
            remove_while_written(&ann);
            1
        }
    };
    let (status, stderr) = run.wait(60);
    let ended = now();
    let log = stop_peer(&mut peer, &trig, &out);
    assert_eq!(status.code(), Some(want), "{name}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let mc: Vec<&Value> = log.iter().filter(|m| ours(m) && m["type"] == "MANUAL_CONTROL").collect();
    assert!(mc.iter().any(|m| t_of(m) > take && t_of(m) < began && m["z"].as_i64().unwrap() < 500), "{name}");
    let last = mc.last().unwrap();
    assert!(neutral(last), "{name}: the last stick on the wire: {last}");
    assert!((began..ended).contains(&t_of(last)), "{name}: the neutral at {} (exit at {began})", t_of(last));
    let modes: Vec<&Value> =
        log.iter().filter(|m| ours(m) && m["type"] == "COMMAND_LONG" && t_of(m) > began).collect();
    assert!(modes.is_empty(), "{name}: mode requests after the exit: {modes:?}");
    assert!(
        log.iter().all(|m| m["what"] != "failsafe" || t_of(m) > ended),
        "{name}: disarmed while commanded"
    );
    let hold = lines(&rec.join("commands.jsonl")).pop().unwrap();
    assert_eq!(hold["command"], "hold", "{name}: {hold}");
    assert!(hold["safety"].is_string(), "{name}: {hold}");
    assert!(rec.join("end.json").exists(), "{name}: the recording has its end");
    hold
}

#[test]
fn sigterm_in_control_leaves_a_neutral_last_on_the_wire() {
    exit_in_control("sigterm-in-control", Exit::Signal("-TERM", 143));
}

#[test]
fn sighup_in_control_leaves_a_neutral_last_on_the_wire() {
    exit_in_control("sighup-in-control", Exit::Signal("-HUP", 129));
}

#[test]
fn an_error_in_control_leaves_a_neutral_last_on_the_wire() {
    exit_in_control("error-in-control", Exit::Error);
}

/// The console's control button clicked in headless Chromium (DevTools protocol,
/// `console_cdp.py`) against the pymavlink ArduSub peer: "Give the diver control" makes the
/// diver's sticks reach the vehicle; "Release control (pilot)" keeps it at neutral (armed, no
/// mode request) until the pilot's joystick is heard, which silences diversign.
#[test]
fn the_control_button_clicked_in_chromium_gives_and_releases_the_vehicle() {
    let browser = chromium();
    let dir = tmp("control-button");
    let (mut peer, port, trig, out) = failsafe_peer(&dir);
    let run = descending_run(&dir, 40, port, &["--serve", "127.0.0.1:0"]);
    let addr = run.console_addr();
    let mut page = Page::open(&browser, &dir.join("profile"), &format!("http://{addr}/?video=off"));
    let button = "document.getElementById('pause')";
    page.step(&format!("wait {button}.textContent === 'Give the diver control' && !{button}.disabled"));
    // Clicked until given: the vehicle is listened to for 1 s before control is given (the page
    // shows the refusal meanwhile). Each click is waited for, so that a second one cannot land
    // after the first was granted (it would release the vehicle).
    let since = Instant::now();
    let until = since + Duration::from_secs(60);
    let given = 'given: loop {
        page.step(&format!("wait {button}.textContent === 'Give the diver control'"));
        page.step("click pause");
        let at = now();
        let settle = Instant::now() + Duration::from_millis(1500);
        while Instant::now() < settle {
            if get_json(&addr, "/api/state")["vehicle"]["control"] == "diver" {
                break 'given at;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        assert!(Instant::now() < until, "control never given by the button");
    };
    page.step(&format!("wait {button}.textContent === 'Release control (pilot)'"));
    wait_state(&addr, since, "the diver's descend never reached the sticks", descending);
    page.step("click pause");
    let released = now();
    page.step(&format!("wait {button}.textContent === 'Give the diver control'"));
    // A stretch of the release on the wire: keeping station, 1.5 s of it.
    wait_state(&addr, since, "not keeping station after the release", |st| {
        st["vehicle"]["keeping_station"] == true && now() > released + 1.5
    });
    std::fs::write(trig.join("joystick"), "").unwrap();
    let pilot = now();
    wait_state(&addr, since, "the pilot's joystick was not heard", |st| st["vehicle"]["control"] == "pilot");
    page.close();
    drop(run);
    let log = stop_peer(&mut peer, &trig, &out);
    let mc: Vec<&Value> = log.iter().filter(|m| ours(m) && m["type"] == "MANUAL_CONTROL").collect();
    assert!(mc.iter().all(|m| t_of(m) > given - 2.0), "sticks before the button gave control");
    assert!(
        mc.iter().any(|m| t_of(m) > given && t_of(m) < released && m["z"].as_i64().unwrap() < 500),
        "the diver's descend did not reach the vehicle"
    );
    let kept: Vec<&&Value> = mc.iter().filter(|m| t_of(m) > released + 0.2 && t_of(m) < pilot).collect();
    assert!(kept.len() >= 10, "{} sticks while released", kept.len());
    assert!(kept.iter().all(|m| neutral(m)), "sticks that were not neutral after the release");
    let after: Vec<&&Value> = mc.iter().filter(|m| t_of(m) > pilot + 0.6).collect();
    assert!(after.is_empty(), "sent after the pilot's joystick: {after:?}");
    assert!(log.iter().all(|m| m["what"] != "failsafe"), "disarmed while diversign kept it");
}
