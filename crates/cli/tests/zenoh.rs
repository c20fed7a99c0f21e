//! Zenoh through the binary, on loopback only (explicit tcp/127.0.0.1 endpoints, so multicast
//! scouting is off): two paced runs and a `watch` hear each other and what the shore recorded
//! replays to the run's own commands; a stalled subscriber does not hold a run back; a publisher
//! started before any router, the router killed and restarted mid-run; controls over Zenoh
//! refused without --zenoh-control or the run's token and applied with both; bad flags; and an independent subscriber
//! (Python eclipse-zenoh) hearing the documented keys and JSON.
#![cfg(feature = "zenoh")]
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;
use std::path::Path;
use std::time::{Duration, Instant};

fn playlist() -> String {
    format!("playlist:{}", root().join("data/demo/session.txt").display())
}

/// A loopback port free a moment ago.
fn port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A loopback port nothing listens on, for good: below the system's ephemeral range, where no
/// other test's listener (port 0, or [`port`]) can land meanwhile — [`port`] lets its port go,
/// and a router another test starts may take it (seen once: the "routerless" watcher heard that
/// test's vehicle).
fn dead_port() -> u16 {
    [1u16, 7, 9, 13, 17, 19]
        .into_iter()
        .find(|&p| std::net::TcpStream::connect(("127.0.0.1", p)).is_err())
        .expect("a low loopback port without a listener")
}

fn ep(p: u16) -> String {
    format!("tcp/127.0.0.1:{p}")
}

/// Listening on loopback only, on a port of the system's choosing.
const LOCAL: &str = "tcp/127.0.0.1:0";

fn publishing_run(name: &str, connect: &str, rec: &Path, extra: &[&str]) -> Child {
    let mut args = vec![
        "run",
        "--source",
        &*Box::leak(playlist().into_boxed_str()),
        "--pace",
        "--vehicle",
        "sim",
        "--record",
        rec.to_str().unwrap(),
        "--publish",
        "zenoh",
        "--zenoh-connect",
        connect,
        "--zenoh-listen",
        LOCAL,
        "--name",
        name,
    ];
    args.extend_from_slice(extra);
    Child::spawn(&args)
}

/// `NAME T COMMAND` lines of a watcher's stdout for one vehicle.
fn heard_commands(stdout: &str, name: &str) -> Vec<(f64, String)> {
    stdout
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            (w.next()? == name).then_some(())?;
            let t: f64 = w.next()?.parse().ok()?;
            Some((t, w.next()?.to_string()))
        })
        .collect()
}

fn same_commands(a: &[(f64, String)], b: &[(f64, String)], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {a:?} vs {b:?}");
    for (x, y) in a.iter().zip(b) {
        assert!((x.0 - y.0).abs() < 2e-3 && x.1 == y.1, "{what}: {a:?} vs {b:?}");
    }
}

fn signal(c: &Child, sig: &str) {
    let st = std::process::Command::new("kill").args([sig, &c.child.id().to_string()]).status().unwrap();
    assert!(st.success());
}

#[test]
fn two_runs_and_a_watcher_hear_each_other_and_the_shore_recording_replays() {
    let dir = tmp("zenoh-two");
    let shore = dir.join("shore");
    let pw = port();
    let mut watch = Child::spawn(&[
        "watch",
        "--zenoh-listen",
        &ep(pw),
        "--record",
        shore.to_str().unwrap(),
        "--exit-when-gone",
        "--duration",
        "200",
        "--status-every",
        "1",
    ]);
    watch.wait_line("watch: listening", 30);
    // A subscriber that stops reading: its process is stopped for the whole run.
    let stalled = Child::spawn(&["watch", "--zenoh-connect", &ep(pw), "--zenoh-listen", LOCAL]);
    stalled.wait_line("watch: listening", 30);
    signal(&stalled, "-STOP");
    let start = Instant::now();
    let (ra, rb) = (dir.join("alpha"), dir.join("bravo"));
    let mut a = publishing_run("alpha", &ep(pw), &ra, &[]);
    let mut b = publishing_run("bravo", &ep(pw), &rb, &[]);
    let (sa, ea) = a.wait(240);
    let (sb, eb) = b.wait(240);
    let took = start.elapsed().as_secs_f64();
    assert!(sa.success() && sb.success(), "{ea}\n{eb}");
    assert!(ea.contains("zenoh: publishing as diversign/alpha/"), "{ea}");
    // Paced: 23.5 s of frames; the stalled subscriber held neither run back.
    assert!(took < 23.5 + 40.0, "the runs took {took:.1} s");
    assert!(!ea.contains("safety:") && !eb.contains("safety:"), "{ea}\n{eb}");
    let (sw, ew) = watch.wait(60);
    assert!(sw.success(), "{ew}");
    assert!(ew.contains("watch: alpha is up") && ew.contains("watch: bravo is up"), "{ew}");
    assert!(ew.contains("watch: alpha ended") && ew.contains("watch: bravo ended"), "{ew}");
    assert!(ew.contains("alpha: up, t "), "a status line per vehicle: {ew}");
    let out = watch.stdout.lock().unwrap().clone();
    for (name, rec) in [("alpha", &ra), ("bravo", &rb)] {
        let own = commands(&rec.join("commands.jsonl"));
        assert!(own.len() >= 3, "{name}: {own:?}");
        same_commands(&heard_commands(&out, name), &own, &format!("{name}: printed by watch"));
        // What the shore recorded replays to the run's own commands.
        let heard = shore.join(name);
        assert!(heard.join("end.json").is_file(), "{name}: {}", heard.display());
        let config: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(heard.join("config.json")).unwrap()).unwrap();
        assert_eq!(config["name"], name);
        assert_eq!(config["recorded_by"], "diversign watch");
        let frames = lines(&heard.join("recognitions.jsonl")).len();
        assert_eq!(frames, lines(&rec.join("recognitions.jsonl")).len(), "{name}: every frame heard");
        let replayed = dir.join(format!("replay-{name}"));
        replay(&heard.join("recognitions.jsonl"), "formed", &replayed);
        same_commands(&commands(&replayed.join("commands.jsonl")), &own, &format!("{name}: shore replay"));
        // And `report` reads the shore's recording.
        let page = dir.join(format!("report-{name}.html"));
        ok(&["report", heard.to_str().unwrap(), "--out", page.to_str().unwrap()]);
        assert!(std::fs::read_to_string(&page).unwrap().contains("Surfacing"));
    }
    signal(&stalled, "-CONT");
}

#[test]
fn a_publisher_before_any_router_and_the_router_restarted_mid_run() {
    let dir = tmp("zenoh-router");
    let pr = port();
    let mut run = publishing_run("gamma", &ep(pr), &dir.join("rec"), &[]);
    run.wait_line("zenoh: no router or peer reachable at", 20);
    let router = ["watch", "gamma", "--zenoh-mode", "router", "--zenoh-listen", &ep(pr)];
    let mut first = Child::spawn(&router);
    first.wait_line("watch: gamma is up", 20);
    first.wait_line("gamma: up, t ", 20);
    let heard_before = first.stderr.lock().unwrap().clone();
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    // The run notices, goes on, and links again when the router is back.
    let until = Instant::now() + Duration::from_secs(20);
    while run.stderr.lock().unwrap().matches("no router or peer reachable").count() < 2 {
        assert!(Instant::now() < until, "{}", run.stderr.lock().unwrap());
        std::thread::sleep(Duration::from_millis(100));
    }
    let second = Child::spawn(&router);
    second.wait_line("watch: gamma is up", 30);
    second.wait_line("watch: gamma ended", 120);
    let (st, err) = run.wait(120);
    assert!(st.success(), "{err}");
    assert!(err.matches("zenoh: linked").count() >= 2, "{err}");
    assert!(!err.contains("safety:"), "{err}");
    assert!(heard_before.contains("gamma: up"), "{heard_before}");
    let out = second.stdout.lock().unwrap().clone();
    let own = commands(&dir.join("rec/commands.jsonl"));
    let late = heard_commands(&out, "gamma");
    assert!(!late.is_empty(), "nothing heard after the router restart: {out}");
    assert!(
        late.iter().all(|c| own.iter().any(|o| (o.0 - c.0).abs() < 2e-3 && o.1 == c.1)),
        "{late:?} {own:?}"
    );
}

/// Controls over Zenoh: refused without `--zenoh-control`; with it (which needs `--token`),
/// refused without the run's token in the body (any peer can join a Zenoh network), applied with
/// it, and the log names where the control came from.
#[test]
fn controls_over_zenoh_are_refused_without_the_flag_or_the_token_and_applied_with_both() {
    const TOKEN: &str = "zenoh-test-token-0123";
    let dir = tmp("zenoh-control");
    // (name, run's extra flags, watch's token, applied)
    let cases: [(&str, &[&str], Option<&str>, bool); 3] = [
        ("delta", &[], None, false),
        ("echo", &["--zenoh-control", "--token", TOKEN], Some(TOKEN), true),
        ("foxtrot", &["--zenoh-control", "--token", TOKEN], None, false),
    ];
    for (name, extra, token, applied) in cases {
        let p = port();
        let (src, rec, endpoint) = (playlist(), dir.join(name).display().to_string(), ep(p));
        let mut args = vec!["run", "--source", &src, "--pace", "--vehicle", "sim", "--record", &rec];
        args.extend([
            "--publish",
            "zenoh",
            "--zenoh-listen",
            &endpoint,
            "--name",
            name,
            "--max-frames",
            "120",
        ]);
        args.extend(extra);
        let mut run = Child::spawn(&args);
        run.wait_line("zenoh: publishing", 20);
        let mut watch = vec![
            "watch",
            name,
            "--zenoh-connect",
            &endpoint,
            "--zenoh-listen",
            LOCAL,
            "--control",
            r#"{"paused": true, "mark": "diver signals OK"}"#,
            "--exit-when-gone",
            "--duration",
            "60",
        ];
        if let Some(t) = token {
            watch.extend(["--token", t]);
        }
        let mut w = Child::spawn(&watch);
        let (st, err) = run.wait(60);
        assert!(st.success(), "{err}");
        let (sw, ew) = w.wait(30);
        // `watch --control` exits non-zero when the control was refused.
        assert_eq!(sw.success(), applied, "{name}: {ew}");
        let out = w.stdout.lock().unwrap().clone();
        let result = out
            .lines()
            .find(|l| l.starts_with(&format!("{name} control ")))
            .unwrap_or_else(|| panic!("{out}\n{ew}"));
        let v: serde_json::Value = serde_json::from_str(result.split_once(" control ").unwrap().1).unwrap();
        if applied {
            assert_eq!(v["ok"], true, "{v}");
            assert!(err.contains("control: gesture control paused (vehicle neutral) at "), "{err}");
            assert!(err.contains(" by the operator (Zenoh)"), "{err}");
            let marks = lines(&dir.join(name).join("marks.jsonl"));
            assert_eq!(marks[0]["mark"], "diver signals OK");
            // Paused: whatever was commanded after it was logged, not sent.
            let cmds = lines(&dir.join(name).join("commands.jsonl"));
            let t = v["t"].as_f64().unwrap();
            let after: Vec<_> = cmds.iter().filter(|c| c["t"].as_f64().unwrap() > t).collect();
            assert!(!after.is_empty(), "no command came after the pause at {t}: {cmds:?}");
            assert!(after.iter().all(|c| c["sent"] == false), "{cmds:?}");
        } else {
            assert_eq!(v["ok"], false, "{v}");
            let e = v["error"].as_str().unwrap();
            if extra.is_empty() {
                assert!(e.contains("--zenoh-control"), "{v}");
            } else {
                assert!(e.contains("need the run's token") && e.contains("--token"), "{v}");
            }
            assert!(!err.contains("control: gesture control paused"), "{err}");
            assert!(!dir.join(name).join("marks.jsonl").exists());
            assert!(ew.contains("refused it"), "{ew}");
        }
    }
}

#[test]
fn bad_zenoh_flags_are_clear_errors() {
    let src = playlist();
    let base = ["run", "--source", &src, "--max-frames", "1"];
    fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [base, extra].concat()
    }
    let with = |extra: &[&'static str]| with(&base, extra);
    fail(&with(&["--publish", "zenoh", "--zenoh-connect", "127.0.0.1:7447"]), "expected tcp/HOST:PORT");
    fail(&with(&["--publish", "zenoh", "--zenoh-listen", "tcp/127.0.0.1:99999"]), "--zenoh-listen");
    fail(&with(&["--publish", "zenoh", "--name", "rov/2"]), "--name");
    fail(&with(&["--zenoh-control"]), "need --publish zenoh");
    fail(&with(&["--publish", "zenoh", "--zenoh-control"]), "--zenoh-control needs --token TOKEN");
    fail(&["watch", "rov", "--token", "zenoh-test-token-0123"], "--control");
    fail(&with(&["--publish", "mqtt"]), "invalid value 'mqtt'");
    fail(&["watch", "a/b", "--zenoh-listen", LOCAL], "expected a vehicle name or *");
    fail(&["watch", "--control", "{\"paused\": 1}", "rov"], "--control");
    fail(&["watch", "--control", "{\"paused\": true}"], "name the vehicle");
    fail(&["watch", "--status-every", "0"], "--status-every");
    fail(&["watch", "--zenoh-mode", "client", "--zenoh-listen", LOCAL], "a client only connects");
    fail(&["watch", "--zenoh-listen", LOCAL, "--record", "/proc/diversign-test"], "cannot create the folder");
    fail(&with(&["--publish", "zenoh", "--zenoh-connect", "tcp/127.0.0.1:0"]), "--zenoh-connect");
}

#[test]
fn a_client_without_its_router_goes_on_and_says_so() {
    let dead = ep(dead_port());
    let src = playlist();
    let t = Instant::now();
    let o = run(&[
        "run",
        "--source",
        &src,
        "--max-frames",
        "20",
        "--publish",
        "zenoh",
        "--zenoh-mode",
        "client",
        "--zenoh-connect",
        &dead,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("the run goes on"), "{err}");
    assert!(err.contains("run: 20 frames"), "{err}");
    assert!(t.elapsed() < Duration::from_secs(40), "{:?}", t.elapsed());
    let o = run(&["watch", "--zenoh-mode", "client", "--zenoh-connect", &dead, "--duration", "3"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("trying again every second"), "{err}");
}

/// Issue 20, item 17: interoperability with an independent implementation. The Python
/// eclipse-zenoh package (scripts/test installs it beside pymavlink) subscribes to diversign/**
/// as a peer; a run connects to it. Every command the run recorded arrives on
/// `diversign/NAME/command` as the same JSON, every frame on `…/recognition` with the documented
/// fields, and `…/state`, `…/vehicle` and `…/end` arrive too, all as JSON objects.
#[test]
fn a_python_eclipse_zenoh_subscriber_hears_the_documented_keys_and_json() {
    let py = std::env::var("DIVERSIGN_ZENOH_PYTHON").unwrap_or_else(|_| "python3".into());
    let has =
        std::process::Command::new(&py).args(["-c", "import zenoh"]).status().is_ok_and(|s| s.success());
    assert!(has, "{py} cannot import zenoh (eclipse-zenoh): run ./scripts/test (it installs it)");
    let dir = tmp("zenoh-python");
    let p = port();
    let script = root().join("crates/cli/tests/zenoh_subscriber.py");
    let mut sub = std::process::Command::new(&py)
        .arg(&script)
        .args([&ep(p), "120"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    {
        use std::io::BufRead;
        let (o, r) = (out.clone(), sub.stdout.take().unwrap());
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(r).lines().map_while(Result::ok) {
                let mut s = o.lock().unwrap();
                s.push_str(&l);
                s.push('\n');
            }
        });
    }
    let until = Instant::now() + Duration::from_secs(60);
    while !out.lock().unwrap().starts_with("ready") {
        assert!(Instant::now() < until, "the Python subscriber did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    let rec = dir.join("rec");
    let mut run = publishing_run("py", &ep(p), &rec, &[]);
    let (status, stderr) = run.wait(120);
    assert!(status.success(), "{stderr}");
    // The last samples go out as the run closes; wait (bounded) until they are in, then let the
    // subscriber go.
    let own = commands(&rec.join("commands.jsonl"));
    let heard = |key: &str| -> Vec<serde_json::Value> {
        out.lock()
            .unwrap()
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter(|s| s["key"] == format!("diversign/py/{key}"))
            .collect()
    };
    let until = Instant::now() + Duration::from_secs(20);
    while (heard("end").is_empty() || heard("command").len() < own.len()) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(100));
    }
    drop(sub.stdin.take());
    let _ = sub.wait();
    assert!(own.len() >= 10, "{own:?}");
    let cmds: Vec<(f64, String)> = heard("command")
        .iter()
        .map(|s| (s["payload"]["t"].as_f64().unwrap(), s["payload"]["command"].as_str().unwrap().to_string()))
        .collect();
    assert_eq!(cmds, own, "the commands heard are the run's");
    let recorded = lines(&rec.join("commands.jsonl"));
    for (s, r) in heard("command").iter().zip(&recorded) {
        assert_eq!(&s["payload"], r, "a command's JSON is its commands.jsonl line");
        assert!(s["encoding"].as_str().unwrap().contains("application/json"), "{s}");
    }
    let frames = heard("recognition");
    let recorded = lines(&rec.join("recognitions.jsonl"));
    let n = recorded.len();
    assert!(frames.len() as f64 >= 0.95 * n as f64, "{} of {n} frames heard", frames.len());
    let mut with_hands = 0;
    for f in &frames {
        let p = &f["payload"];
        for k in ["t", "frame", "name", "label", "candidate", "distance", "gate", "gate_ratio", "hands"] {
            assert!(p.get(k).is_some(), "recognition without `{k}`: {p}");
        }
        // One schema: the sample is the recording's line of the same frame, its hands as boxes.
        let k = p["frame"].as_u64().unwrap() as usize;
        let mut line = recorded[k].clone();
        for h in line["hands"].as_array_mut().unwrap() {
            let b = h["box"].clone();
            assert_eq!(b.as_array().map(Vec::len), Some(4), "{h}");
            assert_eq!(
                h["landmarks"].as_array().map(Vec::len),
                Some(21),
                "the recording keeps the landmarks: {h}"
            );
            *h = serde_json::json!({ "box": b });
        }
        with_hands += usize::from(!line["hands"].as_array().unwrap().is_empty());
        assert_eq!(p, &line, "frame {k}: the sample is its recognitions.jsonl line without the landmarks");
    }
    assert!(with_hands > 0, "no frame heard had a hand");
    let states = heard("state");
    assert!(states.len() >= 5, "{}", states.len());
    assert!(states.iter().all(|s| s["payload"]["phase"].is_string()), "{states:?}");
    let vehicle = heard("vehicle");
    assert!(!vehicle.is_empty() && vehicle.iter().all(|v| v["payload"].is_object()), "{vehicle:?}");
    let end = heard("end");
    assert_eq!(end.len(), 1, "{end:?}");
    let end_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("end.json")).unwrap()).unwrap();
    assert_eq!(end[0]["payload"]["reason"], end_json["reason"], "{end:?}");
    assert_eq!(end[0]["payload"], end_json, "the end sample is end.json");
    // Every sample is its wire type exactly: read into the type and written back, it is the same
    // JSON (a field the type does not know, a renamed one or another rounding would differ).
    fn exact<T: serde::de::DeserializeOwned + serde::Serialize>(s: &serde_json::Value) {
        let typed: T = serde_json::from_value(s["payload"].clone()).unwrap_or_else(|e| panic!("{e}: {s}"));
        // (Through text, as the wire carries it: a float kept as f32 is written as an f32.)
        let again: serde_json::Value = serde_json::from_str(&serde_json::to_string(&typed).unwrap()).unwrap();
        assert_eq!(again, s["payload"], "{}", s["key"]);
    }
    use diversign_pipeline::wire;
    let mut checked = 0;
    for s in out.lock().unwrap().lines().filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok()) {
        let Some(key) = s["key"].as_str().and_then(|k| k.strip_prefix("diversign/py/")) else { continue };
        match key {
            "recognition" => exact::<wire::Recognition>(&s),
            "state" => exact::<wire::StateChange>(&s),
            "command" => exact::<wire::CommandRecord>(&s),
            "vehicle" => exact::<wire::VehicleSample>(&s),
            "end" => exact::<wire::EndRecord>(&s),
            other => panic!("a sample under a key the design does not name: {other}"),
        }
        checked += 1;
    }
    assert!(checked > frames.len() + states.len() + vehicle.len(), "{checked} samples checked");
}

/// `bench zenoh` through the binary: two vehicles on loopback, every sample put is read by the
/// watcher, and the table says so per vehicle; bad rates are refused by the flag's own check.
#[test]
fn bench_zenoh_reads_every_sample_of_a_small_fleet() {
    let o = run(&["bench", "zenoh", "--vehicles", "2", "--fps", "20", "--seconds", "1"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}{out}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<Vec<&str>> = out
        .lines()
        .filter(|l| l.starts_with("| rov"))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect();
    assert_eq!(rows.len(), 2, "{out}");
    for r in &rows {
        assert_eq!((r[1], r[2], r[3]), ("20", "20", "0"), "sent, received, lost: {out}");
        let delivery: f64 = r[7].parse().unwrap();
        assert!(delivery.is_finite() && delivery >= 0.0, "{out}");
    }
    assert!(out.contains("no sample lost"), "{out}");
    fail(
        &["bench", "zenoh", "--fps", "0"],
        "invalid value '0' for '--fps <FPS>': expected frames a second in (0, 240]",
    );
}

/// `watch --exit-when-gone` with nothing to hear: it says where it tries, and ends with an error
/// after 30 s instead of waiting forever.
#[test]
fn exit_when_gone_with_no_vehicle_ever_heard_ends_with_an_error() {
    let p = port();
    let mut w =
        Child::spawn(&["watch", "--exit-when-gone", "--zenoh-connect", &ep(p), "--zenoh-listen", LOCAL]);
    let (st, err) = w.wait(90);
    assert!(!st.success(), "{err}");
    assert!(err.contains("no vehicle heard in 30 s"), "{err}");
    assert!(err.contains("no router or peer reachable yet (") && err.contains(&ep(p)), "{err}");
}

/// The files of `pid` open under `dir` (its /proc fd links).
fn open_files_under(pid: u32, dir: &Path) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|fds| {
            fds.filter_map(|e| std::fs::read_link(e.ok()?.path()).ok()).filter(|p| p.starts_with(dir)).count()
        })
        .unwrap_or(0)
}

#[test]
fn strangers_publishing_under_many_names_are_bounded_and_gone_ones_hold_no_files() {
    // Six names from a stranger on the network, a watcher that follows at most three: three are
    // recorded, the rest refused with one warning; when the strangers go, their files close.
    let py = std::env::var("DIVERSIGN_ZENOH_PYTHON").unwrap_or_else(|_| "python3".into());
    let dir = tmp("zenoh-strangers");
    let (drop, done, rec) = (dir.join("drop"), dir.join("done"), dir.join("rec"));
    let p = port();
    let mut cmd = std::process::Command::new(&py);
    cmd.arg(root().join("crates/cli/tests/zenoh_strangers.py")).args([
        &ep(p),
        "6",
        drop.to_str().unwrap(),
        done.to_str().unwrap(),
        "120",
    ]);
    let strangers = Child::start(cmd);
    until(60, || strangers.stdout.lock().unwrap().contains("declared"), || "no strangers' tokens".into());
    let mut w = Child::spawn(&[
        "watch",
        "--record",
        rec.to_str().unwrap(),
        "--max-vehicles",
        "3",
        "--zenoh-connect",
        &ep(p),
        "--zenoh-listen",
        LOCAL,
    ]);
    let warning = w.wait_line("the most this watcher follows at once", 60);
    assert!(
        warning.contains("3 vehicles are followed") && warning.contains("raise --max-vehicles"),
        "{warning}"
    );
    let pid = w.child.id();
    until(
        60,
        || open_files_under(pid, &rec) == 9,
        || format!("files open: {}, not 9", open_files_under(pid, &rec)),
    );
    let recorded = || std::fs::read_dir(&rec).unwrap().count();
    assert_eq!(recorded(), 3);
    std::fs::write(&drop, "").unwrap();
    until(
        60,
        || open_files_under(pid, &rec) == 0,
        || format!("the gone strangers' files still open: {}", open_files_under(pid, &rec)),
    );
    assert_eq!(w.stderr.lock().unwrap().matches("is closed until it is back").count(), 3);
    assert_eq!(recorded(), 3, "no other name recorded");
    assert_eq!(w.stderr.lock().unwrap().matches("the most this watcher follows at once").count(), 1);
    std::fs::write(&done, "").unwrap();
    signal(&w, "-INT");
    let (st, err) = w.wait(60);
    assert_eq!(st.code(), Some(0), "{err}");
    assert_eq!(err.matches("stopped recording into").count(), 3, "{err}");
}
