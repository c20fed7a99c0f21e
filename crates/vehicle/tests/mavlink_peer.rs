//! diversign's MAVLink link against a real MAVLink peer: pymavlink playing ArduSub on loopback
//! (`tests/fake_ardusub.py`). Needs a Python with pymavlink: `$DIVERSIGN_PYMAVLINK_PYTHON`, else
//! `python3` (the README's test command installs it). Also a garbage-bytes peer, no Python needed.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use diversign_vehicle::mavlink::{MavlinkConfig, MavlinkVehicle};
use diversign_vehicle::Setpoint;
use serde_json::Value;
use std::process::Command;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

fn python() -> String {
    let py = std::env::var("DIVERSIGN_PYMAVLINK_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok =
        Command::new(&py).args(["-c", "import pymavlink"]).status().map(|s| s.success()).unwrap_or(false);
    assert!(
        ok,
        "{py} cannot import pymavlink: run ./scripts/test (it installs it), or pip install pymavlink"
    );
    py
}

/// A port below the ephemeral range (so no other socket takes it between our check and the
/// bind), derived from the process id, free when checked.
/// A UDP port on loopback that the OS just handed out (so no other test of this run picked it by
/// arithmetic), for `_tag` of the calling test.
fn free_port(_tag: u16) -> u16 {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind an ephemeral loopback port");
    s.local_addr().expect("local address").port()
}

fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64()
}

#[test]
fn ardusub_peer_sees_heartbeats_sticks_modes_refusal_and_silence() {
    let py = python();
    let port = free_port(0);
    let out = std::env::temp_dir().join(format!("diversign-mav-{}.json", std::process::id()));
    let t0 = now() + 0.5;
    let plan = serde_json::json!([
        {"until": t0 + 4.5, "armed": true},
        {"until": t0 + 6.5, "armed": false},
        {"until": t0 + 9.0, "armed": false, "silent": true},
    ]);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fake_ardusub.py");
    let mut peer =
        Command::new(&py).arg(script).arg(port.to_string()).arg(plan.to_string()).arg(&out).spawn().unwrap();
    while now() < t0 {
        std::thread::sleep(Duration::from_millis(20));
    }
    let v = MavlinkVehicle::connect(&format!("udpout:127.0.0.1:{port}"), MavlinkConfig::default()).unwrap();
    let mut statuses = Vec::new();
    while now() < t0 + 9.2 {
        let t = now() - t0;
        let (sp, mode) = match t {
            t if t < 1.5 => (Setpoint::default(), "ALT_HOLD"),
            t if t < 3.0 => (Setpoint { heave: -0.5, ..Setpoint::default() }, "ALT_HOLD"),
            t if t < 4.0 => (Setpoint { heave: 1.0, ..Setpoint::default() }, "SURFACE"),
            _ => (Setpoint { heave: -0.5, sway: 0.5, ..Setpoint::default() }, "ALT_HOLD"),
        };
        v.set(sp, mode);
        statuses.push((t, v.status()));
        std::thread::sleep(Duration::from_millis(25));
    }
    drop(v);
    assert!(peer.wait().unwrap().success());
    let log: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let at = |m: &Value| m["t"].as_f64().unwrap() - t0;
    let of =
        |ty: &'static str| log.iter().filter(move |m| m["type"] == ty && m["sys"] == 255 && m["comp"] == 190);
    // Heartbeat as a GCS at 1 Hz.
    let hb: Vec<f64> = of("HEARTBEAT").map(&at).collect();
    assert!((7..=11).contains(&hb.len()), "{} heartbeats in 9 s", hb.len());
    assert!(of("HEARTBEAT").all(|m| m["mavtype"] == 6), "MAV_TYPE_GCS");
    // MANUAL_CONTROL: steady ≥ 10 Hz while heard, in range, neutral when idle.
    let mc: Vec<&Value> = of("MANUAL_CONTROL").collect();
    let in_window = |a: f64, b: f64| mc.iter().filter(|m| at(m) >= a && at(m) < b).count();
    assert!(in_window(1.5, 4.5) as f64 >= 10.0 * 3.0, "rate: {} in 3 s", in_window(1.5, 4.5));
    for m in &mc {
        let (x, y, z, r) = (
            m["x"].as_i64().unwrap(),
            m["y"].as_i64().unwrap(),
            m["z"].as_i64().unwrap(),
            m["r"].as_i64().unwrap(),
        );
        assert!((-1000..=1000).contains(&x) && (-1000..=1000).contains(&y) && (-1000..=1000).contains(&r));
        assert!((0..=1000).contains(&z), "z {z} outside 0..1000");
        assert_eq!(m["target"], 1);
    }
    let neutral = |m: &&&Value| m["x"] == 0 && m["y"] == 0 && m["z"] == 500 && m["r"] == 0;
    assert!(mc.iter().filter(|m| at(m) > 0.5 && at(m) < 1.4).all(|m| neutral(&m)), "neutral while holding");
    assert!(mc.iter().any(|m| at(m) > 2.0 && at(m) < 3.0 && m["z"] == 250), "descend: z = 250");
    // Mode change to SURFACE (9) while armed.
    assert!(
        of("COMMAND_LONG").any(|m| m["command"] == 176 && m["param2"] == 9.0 && at(m) >= 3.0 && at(m) < 4.5)
    );
    // Disarmed: motion refused (neutral sticks), and the status says why.
    // (The peer says so in its next heartbeat, at most 1 s after 4.5 s.)
    assert!(mc.iter().filter(|m| at(m) > 5.7 && at(m) < 6.4).all(|m| neutral(&m)), "neutral while disarmed");
    assert!(statuses
        .iter()
        .any(|(t, s)| *t > 5.7 && *t < 6.4 && s.refused.as_deref().is_some_and(|r| r.contains("disarmed"))));
    // Silent from 6.5 s (last heartbeat ≤ 6.5): commanding stops within 1.5 s of it.
    let last = mc.iter().map(|m| at(m)).fold(0.0, f64::max);
    assert!(last < 6.5 + 1.6, "last MANUAL_CONTROL at {last:.2} s");
    assert!(statuses
        .iter()
        .any(|(t, s)| *t > 8.5 && !s.heard && s.refused.as_deref().is_some_and(|r| r.contains("not heard"))));
}

#[test]
fn garbage_from_the_peer_causes_no_motion_and_no_panic() {
    // The port was free when asked for; another test's peer may take it before we bind: ask again.
    let (port, v) = (0..20)
        .find_map(|_| {
            let port = free_port(1);
            match MavlinkVehicle::connect(&format!("udpin:127.0.0.1:{port}"), MavlinkConfig::default()) {
                Ok(v) => Some((port, v)),
                Err(e) if format!("{e:?}").contains("AddrInUse") => None,
                Err(e) => panic!("{e}"),
            }
        })
        .expect("a free loopback port in 20 tries");
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut x: u32 = 7;
    for _ in 0..200 {
        let junk: Vec<u8> = (0..64)
            .map(|_| {
                x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                (x >> 16) as u8
            })
            .chain([0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0])
            .collect();
        let _ = s.send_to(&junk, ("127.0.0.1", port));
    }
    std::thread::sleep(Duration::from_millis(800));
    let st = v.status();
    assert!(!st.heard);
    assert_eq!(st.manual_sent, 0, "never commands a vehicle it has not heard from");
    assert!(st.refused.as_deref().is_some_and(|r| r.contains("not heard")));
}

#[test]
fn unreachable_or_bad_endpoints_are_clear_errors() {
    let e = MavlinkVehicle::connect("tcpout:127.0.0.1:1", MavlinkConfig::default())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("tcpout:127.0.0.1:1"), "{e}");
    let e = MavlinkVehicle::connect("udpin:999.1.1.1:14550", MavlinkConfig::default())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("999.1.1.1"), "{e}");
}
