//! The live console through the binary: `run --serve` during paced runs of the bundled demo
//! session (the JSON interface, Server-Sent Events, pause sending the vehicle neutral, recording
//! markers, tokens, bad requests, stalled clients), the page in headless Chromium, and
//! `serve DIR` over a recording.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;
use serde_json::Value;
use std::io::{BufRead, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

fn playlist() -> String {
    format!("playlist:{}", root().join("data/demo/session.txt").display())
}

const JSON: (&str, &str) = ("Content-Type", "application/json");

/// A client that asks for a stream and then never reads a byte.
fn stalled(addr: &str, path: &str) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    s.write_all(format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes()).unwrap();
    s
}

/// Reads Server-Sent Events until the `end` event (or 120 s): (event, data) pairs.
fn read_events(addr: String) -> std::thread::JoinHandle<Vec<(String, Value)>> {
    std::thread::spawn(move || {
        let mut s = TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        s.write_all(format!("GET /api/events HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes()).unwrap();
        let mut r = std::io::BufReader::new(s);
        let (mut out, mut event) = (Vec::new(), String::new());
        let until = Instant::now() + Duration::from_secs(120);
        let mut line = String::new();
        while Instant::now() < until {
            line.clear();
            if r.read_line(&mut line).unwrap_or(0) == 0 {
                break;
            }
            let l = line.trim_end();
            if let Some(e) = l.strip_prefix("event: ") {
                event = e.to_string();
            } else if let Some(d) = l.strip_prefix("data: ") {
                out.push((event.clone(), serde_json::from_str(d).unwrap()));
                if event == "end" {
                    break;
                }
            }
        }
        out
    })
}

fn commands_of(v: &Value) -> Vec<(f64, String, bool)> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["t"].as_f64().unwrap(),
                c["command"].as_str().unwrap().to_string(),
                c["sent"].as_bool().unwrap_or(true),
            )
        })
        .collect()
}

#[test]
fn the_console_follows_a_paced_run_and_its_controls_act() {
    let dir = tmp("paced");
    let (rec, vlog) = (dir.join("rec"), dir.join("vehicle.jsonl"));
    let mut run = Child::spawn(&[
        "run",
        "--source",
        &playlist(),
        "--pace",
        "--serve",
        "127.0.0.1:0",
        "--record",
        rec.to_str().unwrap(),
        "--vehicle",
        &format!("log:{}", vlog.display()),
        "--linger",
        "15",
    ]);
    let addr = run.console_addr();
    // Two clients that ask for the video and the events and never read: the run must not wait.
    let _stalled =
        [stalled(&addr, "/video.mjpeg"), stalled(&addr, "/api/events"), stalled(&addr, "/video.mjpeg")];
    let events = read_events(addr.clone());
    let mut phases = std::collections::BTreeSet::new();
    let (mut paused_at, mut resumed_at) = (None::<f64>, None::<f64>);
    let mut last = Value::Null;
    let until = Instant::now() + Duration::from_secs(120);
    while Instant::now() < until {
        let st = get_json(&addr, "/api/state");
        phases.insert(st["phase"].as_str().unwrap().to_string());
        let t = st["t"].as_f64().unwrap();
        if paused_at.is_none() && st["commands_total"].as_u64().unwrap() >= 2 {
            let (code, body) = http(&addr, "POST", "/api/control", &[JSON], r#"{"paused": true}"#);
            assert_eq!(code, 200, "{body}");
            let v: Value = serde_json::from_str(&body).unwrap();
            assert_eq!(v["paused"], true, "{body}");
            paused_at = Some(v["t"].as_f64().unwrap());
        } else if let (Some(p), None) = (paused_at, resumed_at) {
            if t > p + 0.5 && t < p + 4.0 && st["running"] == true {
                // Paused: the vehicle is held neutral.
                assert_eq!(st["paused"], true);
                let sp = &st["vehicle"]["setpoint"];
                for axis in ["surge", "sway", "heave", "yaw"] {
                    assert_eq!(sp[axis].as_f64(), Some(0.0), "paused at {t}: {sp}");
                }
            }
            if t > p + 4.0 {
                let (code, body) = http(
                    &addr,
                    "POST",
                    "/api/control",
                    &[JSON],
                    r#"{"paused": false, "mark": "buddy check"}"#,
                );
                assert_eq!(code, 200, "{body}");
                resumed_at = Some(serde_json::from_str::<Value>(&body).unwrap()["t"].as_f64().unwrap());
                // Bad requests are answered and change nothing.
                let bad = [
                    ("POST", "/api/control", vec![JSON], "{".to_string(), 400),
                    ("POST", "/api/control", vec![JSON], r#"{"speed": 3}"#.to_string(), 400),
                    (
                        "POST",
                        "/api/control",
                        vec![("Content-Type", "text/plain")],
                        r#"{"paused": true}"#.to_string(),
                        415,
                    ),
                    ("GET", "/api/control", vec![], String::new(), 405),
                    ("GET", "/no/such/page", vec![], String::new(), 404),
                    (
                        "POST",
                        "/api/control",
                        vec![JSON],
                        format!("{{\"mark\": \"{}\"}}", "x".repeat(70_000)),
                        413,
                    ),
                ];
                for (m, path, h, body, want) in bad {
                    let (code, text) = http(&addr, m, path, &h, &body);
                    assert_eq!(code, want, "{m} {path}: {text}");
                }
                let (code, _) = http(&addr, "GET", "/api/state", &[("Host", "evil.example:8080")], "");
                assert_eq!(code, 403, "a foreign Host is refused (DNS rebinding)");
            }
        }
        if st["running"] == false {
            last = st;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(last["end"]["reason"], "end of the source", "{last}");
    let (paused_at, resumed_at) = (paused_at.unwrap(), resumed_at.expect("resumed"));
    assert!(phases.len() >= 2, "the phase changed during the run: {phases:?}");
    // The console's commands are the recording's, including which were held back while paused.
    let recorded: Vec<(f64, String, bool)> = lines(&rec.join("commands.jsonl"))
        .iter()
        .map(|c| {
            (
                c["t"].as_f64().unwrap(),
                c["command"].as_str().unwrap().to_string(),
                c["sent"].as_bool().unwrap_or(true),
            )
        })
        .collect();
    assert_eq!(commands_of(&last["commands"]), recorded);
    assert!(recorded.len() >= 5, "{recorded:?}");
    for (t, c, sent) in &recorded {
        let in_pause = *t > paused_at && *t <= resumed_at;
        assert_eq!(*sent, !in_pause, "{c} at {t} (paused {paused_at}..{resumed_at})");
    }
    assert!(recorded.iter().any(|c| !c.2), "a command fell in the pause: {recorded:?}");
    // The vehicle heard the pause as a stop with neutral sticks, and no command during it.
    let vehicle = lines(&vlog);
    let stop = vehicle.iter().find(|l| l["stop"] == "gesture control paused").expect("pause stop");
    for axis in ["surge", "sway", "heave", "yaw"] {
        assert_eq!(stop["setpoint"][axis].as_f64(), Some(0.0));
    }
    for l in vehicle.iter().filter(|l| l.get("command").is_some()) {
        let t = l["t"].as_f64().unwrap();
        assert!(!(t > paused_at && t <= resumed_at), "command sent while paused: {l}");
    }
    let marks = lines(&rec.join("marks.jsonl"));
    assert_eq!(marks.len(), 1);
    assert_eq!(marks[0]["mark"], "buddy check");
    // The event stream saw every frame and every command.
    let ev = events.join().unwrap();
    assert_eq!(ev.first().map(|e| e.0.as_str()), Some("state"));
    let from_events: Vec<(f64, String, bool)> = commands_of(&ev[0].1["commands"])
        .into_iter()
        .chain(
            ev.iter()
                .filter(|e| e.0 == "command")
                .map(|e| commands_of(&Value::Array(vec![e.1.clone()])).remove(0)),
        )
        .collect();
    assert_eq!(from_events, recorded);
    let frames = ev.iter().filter(|e| e.0 == "frame").count();
    let recorded_frames = lines(&rec.join("recognitions.jsonl")).len();
    assert!(
        frames + ev[0].1["frames"].as_u64().unwrap() as usize >= recorded_frames,
        "{frames} of {recorded_frames}"
    );
    assert_eq!(ev.last().unwrap().0, "end");
    let (status, err) = run.wait(60);
    assert!(status.success(), "{err}");
}

/// Text of the element with `id` in a dumped DOM.
fn element_text(dom: &str, id: &str) -> Option<String> {
    let i = dom.find(&format!("id=\"{id}\""))?;
    let rest = &dom[i..];
    let start = rest.find('>')? + 1;
    let end = rest[start..].find('<')?;
    Some(rest[start..start + end].to_string())
}

/// `#rrggbb` as Chromium writes it in a style attribute: `rgb(r, g, b)`.
fn rgb(hex: &str) -> String {
    let c = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).unwrap();
    format!("rgb({}, {}, {})", c(1), c(3), c(5))
}

fn headless(browser: &str, profile: &std::path::Path, extra: &[&str], url: &str) -> std::process::Output {
    let mut cmd = std::process::Command::new(browser);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--virtual-time-budget=5000",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(extra)
    .arg(url);
    cmd.output().unwrap()
}

/// The `<li data-t=… data-command=…>` entries of the page's command list, newest first.
fn dom_commands(dom: &str) -> Vec<(f64, String)> {
    dom.split("<li data-t=\"")
        .skip(1)
        .map(|rest| {
            let t: f64 = rest[..rest.find('"').unwrap()].parse().unwrap();
            let c = rest.split("data-command=\"").nth(1).unwrap();
            (t, c[..c.find('"').unwrap()].to_string())
        })
        .collect()
}

/// Issue 20, item 18: the rendered page, not its static HTML, is compared with `/api/state` and
/// with the recording. While the run plays, the phase the page shows is one /api/state gave while
/// the page loaded, its command list as long as one of those states', and every command it lists
/// is the recording's, at the same time, in order; after the run, a page opened anew shows
/// exactly the API's phase, label and command list, which are the recording's.
#[test]
fn the_page_plays_along_in_headless_chromium() {
    let browser = chromium();
    let dir = tmp("chromium");
    let rec = dir.join("rec");
    let run = Child::spawn(&[
        "run",
        "--source",
        &playlist(),
        "--pace",
        "--serve",
        "127.0.0.1:0",
        "--linger",
        "60",
        "--record",
        rec.to_str().unwrap(),
    ]);
    let addr = run.console_addr();
    let until = Instant::now() + Duration::from_secs(120);
    let (mut shown, mut listed) = (Vec::new(), Vec::new());
    for want_t in [3.0, 10.0] {
        while get_json(&addr, "/api/state")["t"].as_f64().unwrap() < want_t && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(100));
        }
        // What the API says while the browser loads and renders the page.
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let poller = {
            let (stop, addr) = (stop.clone(), addr.clone());
            std::thread::spawn(move || {
                let mut seen: Vec<(String, usize)> = Vec::new();
                // (Bounded: 100 s of polling at most.)
                while !stop.load(std::sync::atomic::Ordering::Relaxed) && seen.len() < 2000 {
                    let st = get_json(&addr, "/api/state");
                    seen.push((
                        st["phase"].as_str().unwrap().to_string(),
                        st["commands"].as_array().unwrap().len(),
                    ));
                    std::thread::sleep(Duration::from_millis(50));
                }
                seen
            })
        };
        let o =
            headless(&browser, &dir.join("profile"), &["--dump-dom"], &format!("http://{addr}/?video=off"));
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let seen = poller.join().unwrap();
        let dom = String::from_utf8_lossy(&o.stdout).into_owned();
        let phase = element_text(&dom, "phase").unwrap_or_else(|| panic!("no phase in the page: {dom}"));
        let mut on_page = dom_commands(&dom);
        on_page.reverse();
        let n = on_page.len();
        assert!(!seen.is_empty(), "the API answered while the page loaded");
        assert!(
            seen.iter().any(|(p, _)| *p == phase),
            "t {want_t}: the page shows {phase}, the API {seen:?}"
        );
        assert!(
            seen.iter().any(|(_, k)| *k == n),
            "t {want_t}: the page lists {n} commands, the API {seen:?}"
        );
        shown.push(n);
        listed.push(on_page);
    }
    // (How far the run got while the browser started depends on the machine's load: only the
    // agreement with the API is asserted, and that something was listed.)
    assert!(shown.iter().all(|&n| n >= 1), "commands listed: {shown:?}");
    // The commands the page listed are the recording's, with the same times, in order.
    while get_json(&addr, "/api/state")["running"] == true && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(200));
    }
    let recorded = commands(&rec.join("commands.jsonl"));
    assert!(recorded.len() >= 10, "{recorded:?}");
    for page in &listed {
        assert!(page.len() <= recorded.len(), "{page:?}");
        for ((tp, cp), (tr, cr)) in page.iter().zip(&recorded) {
            assert!((tp - tr).abs() < 1e-6 && cp == cr, "page ({tp}, {cp}) vs recording ({tr}, {cr})");
        }
    }
    // After the run, a page opened anew gets the final state and the end (its stream then
    // closes), and shows exactly what the API and the recording say.
    let st = get_json(&addr, "/api/state");
    assert_eq!(st["running"], false, "the run ended");
    let o = headless(&browser, &dir.join("profile"), &["--dump-dom"], &format!("http://{addr}/?video=off"));
    let dom = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(element_text(&dom, "phase").as_deref(), st["phase"].as_str(), "phase");
    assert_eq!(element_text(&dom, "label").as_deref(), st["label"].as_str(), "label");
    assert!(
        element_text(&dom, "conn").is_some_and(|c| c.starts_with("run ended")),
        "{:?}",
        element_text(&dom, "conn")
    );
    let mut on_page = dom_commands(&dom);
    on_page.reverse();
    assert_eq!(on_page.len(), recorded.len(), "page {on_page:?}, recording {recorded:?}");
    for ((tp, cp), (tr, cr)) in on_page.iter().zip(&recorded) {
        assert!((tp - tr).abs() < 1e-6 && cp == cr, "page ({tp}, {cp}) vs recording ({tr}, {cr})");
    }
    assert_eq!(st["commands"].as_array().unwrap().len(), recorded.len(), "the API lists every command");
    // The gesture card (issue 23, item 7): every gesture of the vocabulary with its command.
    let card: Vec<&str> =
        dom.split("<li data-gesture=\"").skip(1).map(|r| &r[..r.find('"').unwrap()]).collect();
    let api: Vec<&str> =
        st["info"]["gestures"].as_array().unwrap().iter().map(|g| g["gesture"].as_str().unwrap()).collect();
    assert_eq!(card, ["Hold", "Diving", "Surfacing", "Tracking", "Left", "Right", "SurfacingTop"]);
    assert_eq!(card, api);
    assert!(dom.contains("→ surface") && dom.contains("(both hands)"), "the card says what each means");
    // The Cockpit widget's compact view (issue 23, item 7): the label, the phase and the
    // countdown over the video; the label in its colour, the same as the report's; no broken image.
    let o = headless(
        &browser,
        &dir.join("profile"),
        &["--dump-dom"],
        &format!("http://{addr}/?compact=1&video=off"),
    );
    let dom = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(dom.contains("<body class=\"compact"), "compact layout: {dom}");
    assert_eq!(element_text(&dom, "ov-label").as_deref(), st["label"].as_str(), "label over the video");
    let ov_phase = element_text(&dom, "ov-phase").unwrap();
    assert!(ov_phase.starts_with(st["phase"].as_str().unwrap()), "{ov_phase} vs {}", st["phase"]);
    let colour = diversign_core::palette::label_color(st["label"].as_str().unwrap());
    let ov = &dom[dom.find("id=\"ov-label\"").unwrap()..];
    assert!(ov[..ov.find('>').unwrap()].contains(&rgb(colour)), "the label's colour {colour}: {ov:.80}");
    assert_eq!(element_text(&dom, "novideo").as_deref(), Some("video off"));
    // A screenshot of the whole console with a video frame, for people to look at.
    let shot = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("console-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let o = headless(
        &browser,
        &dir.join("profile2"),
        &[&format!("--screenshot={}", shot.display()), "--window-size=1280,900"],
        &format!("http://{addr}/?video=snapshot&maxEvents=12"),
    );
    let png = std::fs::read(&shot)
        .unwrap_or_else(|_| panic!("no screenshot: {}", String::from_utf8_lossy(&o.stderr)));
    assert!(png.starts_with(b"\x89PNG") && png.len() > 20_000, "{} bytes", png.len());
    drop(run);
}

/// Issue 36, item 6: while the diver does not have control, the page says so where the logic's
/// phase was, and shows no countdown: nothing the logic does then is a command, and it starts again
/// from idle when control is given back.
#[test]
fn a_paused_run_shows_who_has_the_vehicle_not_the_logic_s_phase() {
    let browser = chromium();
    let dir = tmp("chromium-paused");
    let run =
        Child::spawn(&["run", "--source", &playlist(), "--pace", "--serve", "127.0.0.1:0", "--linger", "60"]);
    let addr = run.console_addr();
    let until = Instant::now() + Duration::from_secs(120);
    while get_json(&addr, "/api/state")["commands_total"].as_u64().unwrap() < 1 {
        assert!(Instant::now() < until, "no command within 120 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    let (code, body) = http(&addr, "POST", "/api/control", &[JSON], r#"{"paused": true}"#);
    assert_eq!(code, 200, "{body}");
    let st = get_json(&addr, "/api/state");
    assert_eq!(st["paused"], true, "{st}");
    for url in [format!("http://{addr}/?video=off"), format!("http://{addr}/?compact=1&video=off")] {
        let o = headless(&browser, &dir.join("profile"), &["--dump-dom"], &url);
        let dom = String::from_utf8_lossy(&o.stdout).into_owned();
        assert_eq!(element_text(&dom, "phase").as_deref(), Some("paused: gesture control off"), "{url}");
        assert_eq!(element_text(&dom, "ov-phase").as_deref(), Some("paused: gesture control off"), "{url}");
        assert!(!dom.contains("class=\"countdown\""), "no countdown while paused: {url}");
        let body = &dom[dom.find("<body").unwrap()..];
        let tag = &body[..body.find('>').unwrap()];
        assert!(tag.contains("class=\"") && tag.contains("paused"), "the paused banner: {tag}");
    }
    drop(run);
}

#[test]
fn tokens_addresses_and_ports_are_checked() {
    let pl = playlist();
    let base = ["run", "--source", pl.as_str(), "--max-frames", "2", "--serve"];
    let with = |extra: &[&str]| -> Vec<String> { base.iter().chain(extra).map(|s| s.to_string()).collect() };
    fail(&strs(&with(&["127.0.0.1:99999"])), "--serve: 127.0.0.1:99999: the port must be a number");
    fail(&strs(&with(&["not an address"])), "--serve: not an address: expected HOST:PORT");
    fail(&strs(&with(&["0.0.0.0:0"])), "serving beyond this machine needs --token");
    fail(&strs(&with(&["127.0.0.1:0", "--token", "short"])), "--token: 5 characters");
    fail(&strs(&with(&["127.0.0.1:0", "--token", "with space"])), "--token: ' ' is not allowed");
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let taken = busy.local_addr().unwrap().to_string();
    fail(&strs(&with(&[&taken])), "the port is in use");
    // With a token: reading is open, controls need it.
    let mut run = Child::spawn(&[
        "run",
        "--source",
        &pl,
        "--pace",
        "--max-frames",
        "60",
        "--serve",
        "127.0.0.1:0",
        "--token",
        "s3cret-token-1",
        "--linger",
        "5",
    ]);
    let addr = run.console_addr();
    let st = get_json(&addr, "/api/state");
    assert_eq!(st["token_required"], true);
    let body = r#"{"paused": true}"#;
    assert_eq!(http(&addr, "POST", "/api/control", &[JSON], body).0, 401);
    assert_eq!(
        http(&addr, "POST", "/api/control", &[JSON, ("Authorization", "Bearer wrong-token")], body).0,
        403
    );
    let (code, text) =
        http(&addr, "POST", "/api/control", &[JSON, ("Authorization", "Bearer s3cret-token-1")], body);
    assert_eq!(code, 200, "{text}");
    let (code, text) = http(
        &addr,
        "POST",
        "/api/control",
        &[JSON, ("X-Diversign-Token", "s3cret-token-1")],
        r#"{"mark": "x"}"#,
    );
    assert_eq!(code, 409, "no recording to mark: {text}");
    assert!(text.contains("not recording"), "{text}");
    let (status, err) = run.wait(60);
    assert!(status.success(), "{err}");
    // Controls after the end are refused; reading still works while it lingers.
    assert!(err.contains("gesture control paused"), "{err}");
}

#[test]
fn recordings_are_browsed_offline() {
    let dir = tmp("browse");
    let rec = dir.join("rec");
    ok(&[
        "run",
        "--source",
        &playlist(),
        "--max-frames",
        "40",
        "--vehicle",
        "log:/dev/null",
        "--record",
        rec.to_str().unwrap(),
        "--annotate",
        dir.join("annotated").to_str().unwrap(),
    ]);
    std::fs::write(dir.join("notes.html"), "<p>dive notes</p>").unwrap();
    // A recognition log that is not a run's recording (as the demo's real-clip sessions).
    std::fs::create_dir_all(dir.join("zlog")).unwrap();
    std::fs::copy(
        root().join("data/sessions/example/recognitions.jsonl"),
        dir.join("zlog/recognitions.jsonl"),
    )
    .unwrap();
    // A frame that is a link to a file outside the served folder.
    let outside = dir.with_extension("outside.jpg");
    std::fs::write(&outside, b"\xff\xd8 secret").unwrap();
    std::os::unix::fs::symlink(&outside, dir.join("annotated/99999999.jpg")).unwrap();
    let serve = Child::spawn(&["serve", dir.to_str().unwrap(), "--addr", "127.0.0.1:0"]);
    let line = serve.wait_line("at http://", 60);
    let addr = line.split("http://").nth(1).unwrap().split('/').next().unwrap().to_string();
    let list = get_json(&addr, "/api/sessions");
    assert_eq!(list["sessions"][0]["id"], "rec", "{list}");
    assert_eq!(list["sessions"][0]["recording"], true, "{list}");
    // The log is listed as a log, not as a recording that did not end cleanly (issue 23, item 8).
    assert_eq!(
        (&list["sessions"][1]["id"], &list["sessions"][1]["recording"]),
        (&"zlog".into(), &false.into()),
        "{list}"
    );
    // No absolute path of this machine in the listing (the served folder is named, not located),
    // and only a loopback Host is answered.
    let tmp_root = std::env::temp_dir().display().to_string();
    assert!(!list.to_string().contains(&tmp_root), "{list}");
    let foreign = http(&addr, "GET", "/api/sessions", &[("Host", "evil.example:8090")], "");
    assert_eq!(foreign.0, 403, "{}", foreign.1);
    assert!(!foreign.1.contains(&tmp_root));
    // The linked frame is not served (it is listed, being named like a frame).
    assert_eq!(http(&addr, "GET", "/api/frame?id=rec&name=99999999.jpg", &[], "").0, 404);
    assert_eq!(list["sessions"][0]["frames"], 40);
    assert_eq!(list["sessions"][0]["end"], "--max-frames reached");
    assert_eq!(list["reports"][0], "notes.html");
    let s = get_json(&addr, "/api/session?id=rec");
    assert_eq!(s["timeline"].as_array().unwrap().len(), 40);
    assert_eq!(s["phases"].as_array().unwrap().len(), 40);
    let recorded = commands(&rec.join("commands.jsonl"));
    let shown: Vec<(f64, String)> = s["commands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["t"].as_f64().unwrap(), c["command"].as_str().unwrap().to_string()))
        .collect();
    assert_eq!(shown, recorded);
    let frames = s["frames"].as_array().unwrap();
    assert!(frames.len() >= 30, "{}", frames.len());
    let name = frames[0].as_str().unwrap();
    let mut c = TcpStream::connect(&addr).unwrap();
    c.write_all(format!("GET /api/frame?id=rec&name={name} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").as_bytes())
        .unwrap();
    let mut bytes = Vec::new();
    c.read_to_end(&mut bytes).unwrap();
    let at = bytes.windows(4).position(|w| w == b"\r\n\r\n").unwrap() + 4;
    assert!(bytes.starts_with(b"HTTP/1.1 200") && bytes[at..].starts_with(&[0xFF, 0xD8]), "a JPEG");
    assert!(http(&addr, "GET", "/", &[], "").1.contains("diversign recordings"));
    assert_eq!(http(&addr, "GET", "/files/notes.html", &[], "").0, 200);
    assert_eq!(http(&addr, "GET", "/files/rec/config.json", &[], "").0, 200);
    // Nothing outside the folder, nothing but what the browser serves.
    for bad in [
        "/files/../../../../etc/passwd",
        "/files/%2e%2e/%2e%2e/etc/passwd",
        "/files/rec/../../x",
        "/api/session?id=..",
        "/api/session?id=/etc",
        "/api/frame?id=rec&name=../config.json",
    ] {
        let (code, _) = http(&addr, "GET", bad, &[], "");
        assert!(code == 404 || code == 400, "{bad}: {code}");
    }
    assert_eq!(http(&addr, "POST", "/api/sessions", &[], "").0, 405);
    // The page in a browser (issue 23, item 8): the timeline has a time axis in seconds, labels
    // drawn in the palette's colours, the first frame shown.
    let browser = chromium();
    let o = headless(&browser, &dir.join("profile"), &["--dump-dom"], &format!("http://{addr}/#rec"));
    let dom = String::from_utf8_lossy(&o.stdout).into_owned();
    let axis = &dom[dom.find("id=\"axis\"").unwrap_or_else(|| panic!("no axis: {dom}"))..];
    let axis = &axis[..axis.find("</div>").unwrap()];
    assert!(axis.contains(">time (s)</span>") && axis.matches("<span style=\"left:").count() >= 3, "{axis}");
    let first = s["timeline"][0]["label"].as_str().unwrap();
    assert!(
        dom.contains(&format!("fill=\"{}\"", diversign_core::palette::label_color(first))),
        "{first} in its colour"
    );
    let img = &dom[dom.find("id=\"frame\"").unwrap()..];
    assert!(
        !img[..img.find('>').unwrap()].contains("hidden") && img.contains("src=\"api/frame?id=rec"),
        "{img:.200}"
    );
    drop(serve);
    // An empty folder: said in words, and no image element left to show as broken.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let serve = Child::spawn(&["serve", empty.to_str().unwrap(), "--addr", "127.0.0.1:0"]);
    let line = serve.wait_line("at http://", 60);
    let addr = line.split("http://").nth(1).unwrap().split('/').next().unwrap().to_string();
    let o = headless(&browser, &dir.join("profile"), &["--dump-dom"], &format!("http://{addr}/"));
    let dom = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(dom.contains("no recordings here"), "{dom}");
    let img = &dom[dom.find("id=\"frame\"").unwrap()..];
    assert!(img[..img.find('>').unwrap()].contains("hidden"), "{img:.120}");
    drop(serve);
    // A folder that is not there is named.
    fail(&["serve", dir.join("nope").to_str().unwrap()], "nope");
    fail(&["serve", dir.to_str().unwrap(), "--addr", "0.0.0.0:0"], "add --public");
}

#[test]
fn slow_clients_are_dropped_at_the_head_deadline_and_one_address_cannot_take_every_slot() {
    let run =
        Child::spawn(&["run", "--source", &playlist(), "--pace", "--serve", "127.0.0.1:0", "--linger", "30"]);
    let addr = run.console_addr();
    // Sixteen clients sending a header byte every 2 s (each read is answered within its timeout,
    // so only a deadline for the whole head ends them).
    let t0 = Instant::now();
    let slow: Vec<TcpStream> = (0..diversign_console::http::MAX_PER_ADDRESS)
        .map(|_| {
            let mut s = TcpStream::connect(&addr).unwrap();
            s.write_all(b"GET /api/state HTTP/1.1\r\n").unwrap();
            s
        })
        .collect();
    let drip = {
        let mut slow: Vec<TcpStream> = slow.iter().map(|s| s.try_clone().unwrap()).collect();
        std::thread::spawn(move || {
            for i in 0..8 {
                std::thread::sleep(Duration::from_secs(2));
                for s in slow.iter_mut() {
                    let _ = s.write_all(format!("X-{i}: y\r\n").as_bytes());
                }
            }
        })
    };
    // The address has all its slots once the server has taken the slow clients in (waited for,
    // not assumed after a fixed time): one more is then refused at once, with why.
    let taken = Instant::now() + Duration::from_secs(10);
    let (code, body) = loop {
        let (code, body) = http(&addr, "GET", "/api/state", &[], "");
        if code == 503 || Instant::now() > taken {
            break (code, body);
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(code, 503, "{body}");
    assert!(body.contains("too many connections from your address"), "{body}");
    // At the deadline every slow client is answered 408 and dropped …
    for mut s in slow {
        s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        let mut answer = String::new();
        let _ = s.read_to_string(&mut answer);
        assert!(answer.starts_with("HTTP/1.1 408"), "{answer:?}");
    }
    let dropped = t0.elapsed().as_secs_f64();
    assert!((9.0..14.0).contains(&dropped), "dropped after {dropped:.1} s (the deadline is 10 s)");
    // … and the console answers again (once their threads have let go: within a few seconds).
    let until = Instant::now() + Duration::from_secs(5);
    while http(&addr, "GET", "/api/state", &[], "").0 != 200 {
        assert!(Instant::now() < until, "the console did not recover after the slow clients went");
        std::thread::sleep(Duration::from_millis(100));
    }
    // A head over 16 KiB is refused, however it arrives.
    // (The slow clients' threads let go one by one, and the one answer above does not say that
    // all have: while the address is still full it is told so, and the request is sent again.)
    let big = format!("GET /api/state HTTP/1.1\r\nHost: {addr}\r\nX-Big: {}\r\n\r\n", "a".repeat(20 * 1024));
    let until = Instant::now() + Duration::from_secs(5);
    let answer = loop {
        let mut s = TcpStream::connect(&addr).unwrap();
        let _ = s.write_all(big.as_bytes());
        let mut answer = String::new();
        let _ = s.read_to_string(&mut answer);
        if !answer.contains("too many connections from your address") || Instant::now() >= until {
            break answer;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(answer.starts_with("HTTP/1.1 431"), "{answer:?}");
    drip.join().unwrap();
    drop(run.wait_line("console:", 1));
}

/// The peak resident memory of process `pid`, MiB (Linux's VmHWM).
fn peak_mib(pid: u32) -> f64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let kb: f64 = s
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .unwrap()
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .unwrap();
    kb / 1024.0
}

#[test]
fn serve_holds_neither_a_huge_line_nor_whole_files_in_memory() {
    let dir = tmp("serve-memory");
    let rec = dir.join("rec");
    ok(&[
        "run",
        "--source",
        &playlist(),
        "--max-frames",
        "20",
        "--vehicle",
        "log:/dev/null",
        "--record",
        rec.to_str().unwrap(),
    ]);
    // One 120 MB line in the recording, and a 120 MB file to download.
    {
        let mut f = std::fs::OpenOptions::new().append(true).open(rec.join("recognitions.jsonl")).unwrap();
        let chunk = vec![b'x'; 1 << 20];
        f.write_all(b"{\"t\": 99, \"label\": \"").unwrap();
        for _ in 0..120 {
            f.write_all(&chunk).unwrap();
        }
        f.write_all(b"\"}\n").unwrap();
        let mut big = std::fs::File::create(dir.join("big.json")).unwrap();
        for _ in 0..120 {
            big.write_all(&chunk).unwrap();
        }
    }
    let serve = Child::spawn(&["serve", dir.to_str().unwrap(), "--addr", "127.0.0.1:0"]);
    let line = serve.wait_line("at http://", 60);
    let addr = line.split("http://").nth(1).unwrap().split('/').next().unwrap().to_string();
    let list = get_json(&addr, "/api/sessions");
    assert_eq!(list["sessions"][0]["frames"], 20, "the long line is skipped: {list}");
    // Five downloads that read 64 KiB and then stall.
    let slow: Vec<TcpStream> = (0..5)
        .map(|_| {
            let mut s = TcpStream::connect(&addr).unwrap();
            s.write_all(format!("GET /files/big.json HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes()).unwrap();
            let mut first = vec![0u8; 64 * 1024];
            s.read_exact(&mut first).unwrap();
            assert!(first.starts_with(b"HTTP/1.1 200"));
            s
        })
        .collect();
    std::thread::sleep(Duration::from_secs(1));
    let peak = peak_mib(serve.child.id());
    assert!(peak < 100.0, "serve peaked at {peak:.0} MiB for one 120 MB line and five 120 MB downloads");
    drop(slow);
}

/// A tar archive's files: (path, bytes), read as any tar reader would (ustar headers, their
/// checksums checked, data padded to 512 bytes, two zero blocks at the end).
fn untar(t: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    let mut at = 0;
    loop {
        let h = &t[at..at + 512];
        if h.iter().all(|&b| b == 0) {
            assert!(t[at + 512..at + 1024].iter().all(|&b| b == 0) && t.len() == at + 1024, "the end");
            return files;
        }
        let field =
            |a: usize, n: usize| String::from_utf8_lossy(&h[a..a + n]).trim_end_matches('\0').to_string();
        assert_eq!(&h[257..263], b"ustar\0");
        let sum: u32 =
            h.iter().enumerate().map(|(i, &b)| if (148..156).contains(&i) { 32 } else { u32::from(b) }).sum();
        assert_eq!(u32::from_str_radix(field(148, 6).trim(), 8).unwrap(), sum, "checksum");
        let size = usize::from_str_radix(field(124, 11).trim(), 8).unwrap();
        let (prefix, name) = (field(345, 155), field(0, 100));
        let path = if prefix.is_empty() { name } else { format!("{prefix}/{name}") };
        files.push((path, t[at + 512..at + 512 + size].to_vec()));
        at += 512 + size.div_ceil(512) * 512;
    }
}

/// The recordings a run makes are browsed from its own console and downloaded as one archive
/// each (issue 35, item 5: no shell on the vehicle): an empty list before the first, the
/// recording then, its archive holding exactly its files, byte for byte.
#[test]
fn the_run_s_recordings_are_browsed_and_downloaded_from_its_console() {
    let dir = tmp("console-recordings");
    let root = dir.join("recordings");
    let pl = playlist();
    let run = Child::spawn(&[
        "run",
        "--source",
        &pl,
        "--pace",
        "--max-frames",
        "80",
        "--serve",
        "127.0.0.1:0",
        "--record-root",
        root.to_str().unwrap(),
        "--linger",
        "30",
    ]);
    let addr = run.console_addr();
    assert!(!root.exists(), "nothing is made before a recording");
    let empty = get_json(&addr, "/recordings/api/sessions");
    assert_eq!(empty["sessions"], serde_json::json!([]), "{empty}");
    let (code, page) = http(&addr, "GET", "/recordings/", &[], "");
    assert_eq!(code, 200);
    assert!(page.contains("api/sessions"), "the recordings browser");
    let control = |body: &str| {
        let (code, text) = http(&addr, "POST", "/api/control", &[JSON], body);
        assert_eq!(code, 200, "{body}: {text}");
    };
    control(r#"{"record": true}"#);
    until(30, || get_json(&addr, "/api/state")["frames"].as_u64().unwrap_or(0) >= 20, || "frames".into());
    control(r#"{"mark": "archived"}"#);
    control(r#"{"record": false}"#);
    let list = get_json(&addr, "/recordings/api/sessions");
    let ids: Vec<&str> =
        list["sessions"].as_array().unwrap().iter().map(|s| s["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["rec-001"], "{list}");
    let (code, head, tar) = get_bytes(&addr, "/recordings/api/archive?id=rec-001");
    assert_eq!(code, 200, "{head}");
    assert!(
        head.contains("Content-Type: application/x-tar") && head.contains("filename=\"rec-001.tar\""),
        "{head}"
    );
    let files = untar(&tar);
    let mut on_disk: Vec<String> = std::fs::read_dir(root.join("rec-001"))
        .unwrap()
        .map(|e| format!("rec-001/{}", e.unwrap().file_name().to_string_lossy()))
        .collect();
    on_disk.sort();
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, on_disk.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        names.contains(&"rec-001/recognitions.jsonl") && names.contains(&"rec-001/marks.jsonl"),
        "{names:?}"
    );
    for (n, bytes) in &files {
        assert_eq!(bytes, &std::fs::read(root.join(n)).unwrap(), "{n}");
    }
    // Read-only, and only its own recordings.
    assert_eq!(http(&addr, "GET", "/recordings/api/archive?id=../..", &[], "").0, 404);
    assert_eq!(http(&addr, "POST", "/recordings/api/archive?id=rec-001", &[JSON], "{}").0, 405);
    // (The run is killed when `run` is dropped: its recordings are what this test is about.)
}

/// The console's page in headless Chromium driven through the DevTools protocol
/// (`console_cdp.py`): an operator's clicks on Pause, Record and Resume, each checked where it
/// acts — the vehicle (the log sink's file: the pause's neutral stop), the run (its API state) and
/// the disk (the recording the Record button starts and stops) — and on the page itself.
#[test]
fn clicks_on_the_page_in_chromium_pause_the_vehicle_and_record() {
    let browser = chromium();
    let dir = tmp("chromium-clicks");
    let (vlog, recs) = (dir.join("vehicle.jsonl"), dir.join("recordings"));
    std::fs::create_dir_all(&recs).unwrap();
    let vehicle = format!("log:{}", vlog.display());
    let source = playlist();
    let mut args = vec!["run", "--source", &source, "--pace", "--serve", "127.0.0.1:0", "--linger", "60"];
    args.extend(["--vehicle", &vehicle, "--record-root", recs.to_str().unwrap()]);
    let run = Child::spawn(&args);
    let addr = run.console_addr();
    let mut page = Page::open(&browser, &dir.join("profile"), &format!("http://{addr}/?video=off"));
    let mut step = |s: &str| page.step(s);
    let by_id = |id: &str| format!("document.getElementById('{id}')");
    step(&format!("wait {}.textContent === 'live'", by_id("conn")));
    let lines_of = |p: &std::path::Path| -> Vec<Value> {
        std::fs::read_to_string(p)
            .unwrap_or_default()
            .lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    };
    // The diver's descend reaches the vehicle first, so that the pause has something to stop.
    until(
        60,
        || lines_of(&vlog).iter().any(|l| l["setpoint"]["heave"].as_f64().is_some_and(|h| h < 0.0)),
        || "the vehicle never descended".into(),
    );
    assert_eq!(step(&format!("eval {}.textContent", by_id("pause")))["value"], "Pause gesture control");
    // Pause: the vehicle is stopped at neutral, the run says who paused it, the page shows it.
    step("click pause");
    until(
        20,
        || lines_of(&vlog).iter().any(|l| l["stop"] == "gesture control paused"),
        || "no stop in the vehicle's log after the click".into(),
    );
    let stop = lines_of(&vlog).into_iter().find(|l| l["stop"] == "gesture control paused").unwrap();
    assert_eq!(stop["setpoint"], serde_json::json!({"surge": 0.0, "sway": 0.0, "heave": 0.0, "yaw": 0.0}));
    // (The state the API serves is the one after the next frame.)
    until(
        20,
        || {
            let st = get_json(&addr, "/api/state");
            st["paused"] == true && st["paused_why"] == "paused by the operator (console)"
        },
        || "the run never said who paused it".into(),
    );
    step(&format!("wait {}.textContent.startsWith('Resume')", by_id("pause")));
    step(&format!("wait getComputedStyle({}).display !== 'none'", by_id("paused-banner")));
    // Record: a recording starts under --record-root; the button says how to stop it.
    step("click record");
    until(
        20,
        || get_json(&addr, "/api/state")["recording"]["active"] == true,
        || "the Record click started no recording".into(),
    );
    step(&format!("wait {}.textContent === 'Stop recording'", by_id("record")));
    let started: Vec<std::path::PathBuf> = std::fs::read_dir(&recs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("config.json").exists())
        .collect();
    assert_eq!(started.len(), 1, "{started:?}");
    // Resume: the diver has control again (the log sink's vehicle is always the diver's).
    step("click pause");
    until(
        20,
        || get_json(&addr, "/api/state")["paused"] == false,
        || "the Resume click did not resume".into(),
    );
    step(&format!("wait {}.textContent === 'Pause gesture control'", by_id("pause")));
    // Stop recording: the recording is closed with its frames.
    step("click record");
    until(
        20,
        || get_json(&addr, "/api/state")["recording"]["active"] == false,
        || "the second Record click did not stop the recording".into(),
    );
    let frames = lines_of(&started[0].join("recognitions.jsonl"));
    assert!(!frames.is_empty(), "the recording holds the frames between the clicks");
    page.close();
    drop(run);
}

/// The console says "a diver is in view but no hand is found" where the hand count goes, from
/// the state it serves: a run over the thumbs-up clip's first frames (the person in view, the
/// hand not yet risen), its final state read from `/api/state` and from the page headless
/// Chromium renders.
#[test]
fn the_console_says_a_diver_is_in_view_when_no_hand_is_found() {
    let browser = chromium();
    let dir = tmp("person-console");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let clip = root().join("crates/hands/tests/fixtures/gesture_test_video");
    for n in 20..24 {
        let name = format!("00{n}.jpg");
        std::fs::copy(clip.join(&name), frames.join(&name)).unwrap();
    }
    let run = Child::spawn(&[
        "run",
        "--source",
        frames.to_str().unwrap(),
        "--serve",
        "127.0.0.1:0",
        "--linger",
        "60",
    ]);
    let addr = run.console_addr();
    let until = Instant::now() + Duration::from_secs(60);
    while get_json(&addr, "/api/state")["running"] != false && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(100));
    }
    let st = get_json(&addr, "/api/state");
    assert_eq!(st["running"], false, "{st}");
    assert_eq!(st["hands"].as_array().map(Vec::len), Some(0), "{st}");
    let body = st["person"]["body_px"].as_f64().unwrap_or_else(|| panic!("no person in {st}"));
    let o = headless(&browser, &dir.join("profile"), &["--dump-dom"], &format!("http://{addr}/?video=off"));
    let dom = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(
        element_text(&dom, "hands").as_deref(),
        Some(format!("a diver is in view but no hand is found (body {body:.0} px)").as_str()),
        "{dom}"
    );
    run.wait_line("perception: a diver is in view but no hand is found at 0.00 s", 5);
}
