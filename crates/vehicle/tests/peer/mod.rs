//! Starting and stopping the fake ArduSub (`tests/fake_ardusub.py`), shared by the vehicle
//! crate's MAVLink tests and the binary's (through `#[path]`).
#![allow(dead_code)]
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Seconds since the epoch (the plan's clock).
pub fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64()
}

/// Starts the fake ArduSub with Python `py` on a port the system chooses, writing its log to
/// `out` and watching `trig` (a folder of trigger files) when given; waits (bounded) until it
/// listens, then gives it the plan `plan(t0)` made with `t0` = a second from now: the plan's times
/// start once the peer is up, however slowly Python started. Returns the peer, its port and `t0`.
pub fn start(
    py: &str,
    out: &Path,
    trig: Option<&Path>,
    plan: impl Fn(f64) -> Value,
) -> (std::process::Child, u16, f64) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../vehicle/tests/fake_ardusub.py");
    let mut cmd = std::process::Command::new(py);
    cmd.arg(script).args(["0", "-"]).arg(out);
    if let Some(t) = trig {
        cmd.arg(t);
    }
    let mut peer =
        cmd.stdin(std::process::Stdio::piped()).stdout(std::process::Stdio::piped()).spawn().unwrap();
    let stdout = peer.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line);
        let _ = tx.send(line);
    });
    let line = rx.recv_timeout(Duration::from_secs(60)).expect("the fake ArduSub did not start in 60 s");
    let port: u16 =
        line.trim().strip_prefix("ready ").and_then(|p| p.parse().ok()).unwrap_or_else(|| panic!("{line:?}"));
    let t0 = now() + 1.0;
    let mut stdin = peer.stdin.take().unwrap();
    std::io::Write::write_all(&mut stdin, format!("{}\n", plan(t0)).as_bytes()).unwrap();
    (peer, port, t0)
}

/// Waits at most `secs` for the peer to exit (then kills it and fails).
pub fn wait(child: &mut std::process::Child, secs: u64) -> std::process::ExitStatus {
    let until = Instant::now() + Duration::from_secs(secs);
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("the fake ArduSub did not exit within {secs} s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}
