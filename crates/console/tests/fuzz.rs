//! Fuzz: the hand-written parts of the console's HTTP (the request head after httparse: query,
//! percent escapes, Host and Content-Length rules) and the control JSON, on thousands of mutants
//! of real requests; none may panic, and every refusal is an answer that says what is wrong.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

#[path = "../../core/tests/mutate/mod.rs"]
mod mutate;

use diversign_console::http::{parse_head, MAX_BODY};
use diversign_pipeline::control::parse_controls;

const HEADS: [&str; 3] = [
    "POST /api/control?token=abc%20d&x=1 HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nContent-Type: application/json\r\nContent-Length: 17\r\n\r\n",
    "GET /api/frame?id=rec&name=00001234.jpg HTTP/1.1\r\nHost: localhost\r\nAccept: */*\r\n\r\n",
    "GET /files/rec/config.json HTTP/1.1\r\nHost: [::1]:8090\r\nUser-Agent: x\r\n\r\n",
];

#[test]
fn request_heads_never_panic_and_refusals_say_why() {
    let peer: std::net::SocketAddr = "127.0.0.1:5000".parse().unwrap();
    let inputs: Vec<Vec<u8>> = HEADS.iter().map(|h| h.as_bytes().to_vec()).collect();
    for h in &inputs {
        assert!(parse_head(h, peer).is_ok(), "the seed itself parses: {}", String::from_utf8_lossy(h));
    }
    let (ok, refused) =
        mutate::campaign("http-head", &inputs, mutate::iterations(5000), |b| match parse_head(b, peer) {
            Ok((req, len)) => {
                assert!(len <= MAX_BODY, "a body length over the limit passed");
                assert!(!req.method.is_empty());
                true
            }
            Err(r) => {
                assert!((400..=431).contains(&r.status), "refused with {}", r.status);
                let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
                let why = v["error"].as_str().unwrap();
                assert!(!why.is_empty() && why.len() < 300, "{why:?}");
                false
            }
        });
    assert!(ok > 0 && refused > 0, "the campaign reached both outcomes: {ok} ok, {refused} refused");
}

#[test]
fn control_bodies_never_panic_and_refusals_say_why() {
    let inputs: Vec<Vec<u8>> = [
        r#"{"paused": true}"#,
        r#"{"record": false, "mark": "diver OK"}"#,
        r#"{"paused": false, "mark": "buddy check"}"#,
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    let (ok, refused) =
        mutate::campaign("control-json", &inputs, mutate::iterations(5000), |b| match parse_controls(b) {
            Ok(c) => {
                assert!(!c.is_empty());
                true
            }
            Err(why) => {
                assert!(!why.is_empty() && why.len() < 300, "{why:?}");
                let named = ["JSON", "paused", "record", "mark", "control", "object"];
                assert!(named.iter().any(|n| why.contains(n)), "the refusal names nothing: {why:?}");
                false
            }
        });
    assert!(ok > 0 && refused > 0, "{ok} ok, {refused} refused");
    // Invalid UTF-8 in a string is refused as such, not taken lossily.
    let e = parse_controls(b"{\"mark\": \"\xff\xfe\"}").unwrap_err();
    assert!(e.contains("JSON"), "{e}");
}
