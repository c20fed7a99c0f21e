//! Hardening, driven through the binary: values that cannot be represented are refused where they
//! are parsed, naming the flag or field (no panic, no runaway allocation); a UTF-8 byte-order mark
//! is accepted in every text input; messages name the real problem and never echo a huge value.

mod common;
use common::*;

fn data(p: &str) -> String {
    root().join("data").join(p).display().to_string()
}

fn playlist() -> String {
    format!("playlist:{}", data("demo/session.txt"))
}

#[test]
fn out_of_range_values_are_refused_where_they_are_parsed() {
    let dir = tmp("ranges");
    let pl = playlist();
    fail(
        &["run", "--source", &pl, "--stall-timeout", "1e300"],
        "invalid value '1e300' for '--stall-timeout <SECONDS>': expected seconds in (0, 3600]",
    );
    fail(&["run", "--source", &pl, "--fps", "1e-300"], "fps 1e-300: expected frames per second");
    fail(
        &["run", "--source", &pl, "--detect-on", "Swim"],
        "--detect-on \"Swim\": not a gesture of the vocabulary (or `none`)",
    );
    fail(
        &["run", "--source", &pl, "--detect-on", ""],
        "invalid value '' for '--detect-on <GESTURE>': expected a gesture of the vocabulary, or `none`",
    );
    let o = run(&["run", "--source", &pl, "--max-frames", "2", "--detect-on", "none"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    fail(&["run", "--source", &pl, "--fps", "1e300"], "expected frames per second in [0.01, 1000]");
    // Counts and sizes with bounds (a huge --max-hands once asked for 103 GB).
    fail(&["run", "--source", &pl, "--max-hands", "4294967297"], "4294967297 is not in 1..=16");
    fail(&["run", "--source", &pl, "--max-hands", "18446744073709551615"], "invalid value");
    fail(&["run", "--source", &pl, "--annotate-width", "0"], "0 is not in 64..=7680");
    fail(&["analyze", "--instances", &pl, "--draws", "1000000"], "1000000 is not in 1..=1000");
    let sweep_out = dir.join("sweep-out");
    fail(
        &[
            "sweep",
            "--log",
            &pl,
            "--trials",
            &pl,
            "--param",
            "auth-window",
            "--grid",
            "0:1e30:1",
            "--out",
            sweep_out.to_str().unwrap(),
        ],
        "values is too many (at most 100000)",
    );
    // A playlist item of 1e20 s.
    let huge = dir.join("huge.txt");
    let img = root().join("crates/hands/tests/fixtures/sparrow/open_palm/0.jpg");
    std::fs::write(&huge, format!("{} 1e20\n{} 1e20\n", img.display(), img.display())).unwrap();
    fail(
        &["run", "--source", &format!("playlist:{}", huge.display())],
        "huge.txt:1: \"1e20\" is not a number of seconds in (0, 1000000]",
    );
    let many = dir.join("many.txt");
    std::fs::write(&many, format!("{} 999999\n", img.display()).repeat(200)).unwrap();
    fail(
        &["run", "--source", &format!("playlist:{}", many.display()), "--fps", "1000"],
        "at most 1000000000",
    );
    // The simulator's script.
    let script = std::fs::read_to_string(data("sim/demo.json")).unwrap();
    for (name, from, to, needle) in [
        ("fps.json", "\"fps\": 10", "\"fps\": 1e300", "fps 1e300: expected frames per second"),
        ("long.json", "\"fps\": 10", "\"fps\": 1000000", "fps 1000000: expected"),
        ("dur.json", "\"duration_s\": 70", "\"duration_s\": 86000", "86000000 frames; at most"),
    ] {
        let p = dir.join(name);
        let text = script.replace(from, to);
        let text = if name == "dur.json" { text.replace("\"fps\": 10", "\"fps\": 1000") } else { text };
        std::fs::write(&p, text).unwrap();
        fail(
            &[
                "sim",
                "--script",
                p.to_str().unwrap(),
                "--out",
                dir.join(format!("o-{name}")).to_str().unwrap(),
            ],
            needle,
        );
    }
    // Long work is bounded.
    let lm = data("landmarks/sparrow/landmarks.csv");
    fail(
        &[
            "refset",
            "evaluate",
            "--train",
            &lm,
            "--cv",
            "2",
            "--sample-efficiency",
            "10",
            "--draws",
            "100000000",
        ],
        "--draws",
    );
    fail(
        &[
            "sessions",
            "build",
            "--clips",
            &lm,
            "--trials",
            "100000000",
            "--out",
            dir.join("s").to_str().unwrap(),
        ],
        "--trials",
    );
    fail(
        &[
            "sweep",
            "--log",
            &data("sessions/real/recognitions.jsonl"),
            "--trials",
            &data("sessions/real/trials.csv"),
            "--param",
            "track-persistence",
            "--grid",
            "1e10:1e10:1",
            "--out",
            dir.join("sw").to_str().unwrap(),
        ],
        "--grid \"1e10:1e10:1\": 1e10 s is out of range for --param track-persistence",
    );
}

#[test]
fn a_byte_order_mark_is_accepted_in_every_text_input() {
    let dir = tmp("bom");
    let bom = |name: &str, src: &str| {
        let p = dir.join(name);
        std::fs::write(&p, format!("\u{feff}{}", std::fs::read_to_string(src).unwrap())).unwrap();
        p.display().to_string()
    };
    let log = bom("log.jsonl", &data("sessions/example/recognitions.jsonl"));
    let trials = bom("trials.csv", &data("sessions/example/trials.csv"));
    let vocab = bom("vocab.csv", &data("vocabulary.csv"));
    ok(&[
        "replay",
        "--log",
        &log,
        "--trials",
        &trials,
        "--vocabulary",
        &vocab,
        "--condition",
        "full",
        "--out",
        dir.join("r").to_str().unwrap(),
    ]);
    let lm = bom("lm.csv", &data("landmarks/sparrow/landmarks.csv"));
    ok(&["classify", "--landmarks", &lm, "--out", dir.join("p.csv").to_str().unwrap()]);
    let set = bom("set.csv", &data("refset/default.csv"));
    ok(&["refset", "stats", &set]);
    let sim = bom("sim.json", &data("sim/demo.json"));
    ok(&["sim", "--script", &sim, "--out", dir.join("sim").to_str().unwrap()]);
    let text = std::fs::read_to_string(data("demo/session.txt"))
        .unwrap()
        .replace("../../", &format!("{}/", root().display()));
    let pl = dir.join("pl.txt");
    std::fs::write(&pl, format!("\u{feff}{text}")).unwrap();
    ok(&["run", "--source", &format!("playlist:{}", pl.display()), "--max-frames", "3", "--vehicle", "log"]);
}

#[test]
fn messages_name_the_real_problem() {
    let dir = tmp("messages");
    let pl = playlist();
    fail(
        &["run", "--source", &pl, "--vehicle", "bogus"],
        "unknown vehicle \"bogus\": expected sim, log, log:FILE or mavlink:CONNECTION",
    );
    fail(&["run", "--source", &pl, "--vehicle", "mavlink:nonsense"], "bad MAVLink connection");
    fail(
        &["run", "--source", &pl, "--detect-on", "Swim"],
        "--detect-on \"Swim\": not a gesture of the vocabulary",
    );
    // A playlist entry that is a folder.
    let p = dir.join("folder.txt");
    std::fs::write(&p, format!("{} 1.0\n", dir.display())).unwrap();
    fail(&["run", "--source", &format!("playlist:{}", p.display())], "is a folder, not an image");
    // A duplicated column.
    let lm = std::fs::read_to_string(data("landmarks/sparrow/landmarks.csv")).unwrap();
    let dup = dir.join("dup.csv");
    std::fs::write(&dup, lm.replacen("label,group,session", "label,group,label", 1)).unwrap();
    fail(
        &["classify", "--landmarks", dup.to_str().unwrap(), "--out", dir.join("o.csv").to_str().unwrap()],
        "column `label` appears twice",
    );
    // Removing the authorisation gesture needs --force, with a warning that says why.
    let set = dir.join("set.csv");
    std::fs::copy(data("refset/default.csv"), &set).unwrap();
    fail(
        &["refset", "remove", set.to_str().unwrap(), "--class", "Hold"],
        "without the authorisation gesture; add --force",
    );
    // A set whose class gate is zero (identical references) says so.
    let one = lm.lines().nth(1).unwrap();
    let same = dir.join("same.csv");
    std::fs::write(
        &same,
        format!(
            "{}\n{one}\n{}\n",
            lm.lines().next().unwrap(),
            one.replacen("sparrow/open_palm/0.jpg", "sparrow/open_palm/0b.jpg", 1)
        ),
    )
    .unwrap();
    let o = run(&[
        "refset",
        "build",
        "--from",
        same.to_str().unwrap(),
        "--no-mirror",
        "--copies",
        "0",
        "--out",
        dir.join("z.csv").to_str().unwrap(),
    ]);
    // One outcome: the set is written, with a warning naming the zero gate.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("class Hold has a zero gate"), "{err}");
    assert!(dir.join("z.csv").exists());
    // Duplicate session names.
    fail(
        &[
            "sessions",
            "build",
            "--clips",
            &data("landmarks/scuba/landmarks.csv"),
            "--sessions",
            "a,a",
            "--out",
            dir.join("s").to_str().unwrap(),
        ],
        "--sessions: \"a\" is given twice",
    );
    // A huge value (100 kB, near the largest argument Linux passes) is not echoed in full.
    let huge = "x".repeat(100_000);
    let o = run(&["run", "--source", &huge]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.len() < 2000, "{} bytes of message", err.len());
    let o = run(&[
        "replay",
        "--log",
        &data("sessions/example/recognitions.jsonl"),
        "--condition",
        &huge,
        "--out",
        dir.join("r").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.len() < 2000, "{} bytes of message", err.len());
}

/// Issue 20, items 9, 14 and 15: each message names the flag, file, line or field it is about,
/// and says what is wrong in words (a number in range, not "not finite"; the line of a bad byte).
#[test]
fn bad_input_messages_name_what_they_are_about() {
    let dir = tmp("messages");
    let w = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p.display().to_string()
    };
    let log = data("sessions/example/recognitions.jsonl");
    let out = dir.join("out").display().to_string();
    // 15b: `serve --addr` errors name --addr (the live console's, --serve).
    fail(&["serve", &data(""), "--addr", "nonsense"], "error: --addr: nonsense: expected HOST:PORT");
    // 15d: a huge time is shown in exponent form, not as 300 digits.
    let o = run(&["replay", "--log", &log, "--auth-window", "1e300", "--out", &out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--auth-window: time 1e300 s is out of range"), "{err}");
    assert!(err.len() < 200, "{err}");
    // 15e: an empty vocabulary is the file's problem, not line 0's.
    let empty = w("empty.csv", b"");
    fail(
        &["replay", "--log", &log, "--vocabulary", &empty, "--out", &out],
        "empty.csv: no header line: expected `gesture,command,",
    );
    // 15f, 15c, 15g: a quoted header, a coordinate beyond f32, a byte that is not UTF-8.
    let csv = std::fs::read_to_string(root().join("data/landmarks/sparrow/landmarks.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().take(3).collect();
    let quoted: Vec<String> = lines[0].split(',').map(|c| format!("\"{c}\"")).collect();
    let q = w("quoted.csv", format!("{}\n{}\n", quoted.join(","), lines[1]).as_bytes());
    fail(&["refset", "build", "--from", &q, "--out", &out], "quoted.csv:1: the header's names are in quotes");
    let x0 = lines[0].split(',').position(|c| c == "x0").unwrap();
    let mut row: Vec<&str> = lines[2].split(',').collect();
    row[x0] = "1e308";
    let big = w("big.csv", format!("{}\n{}\n{}\n", lines[0], lines[1], row.join(",")).as_bytes());
    fail(&["refset", "build", "--from", &big, "--out", &out], "big.csv:3: column x0: 1e308 is out of range");
    let mut bad = format!("{}\n{}\n", lines[0], lines[1]).into_bytes();
    bad.extend_from_slice(b"Hold,\xff");
    bad.extend_from_slice(&lines[2].as_bytes()[4..]);
    let bad = w("bad.csv", &bad);
    fail(
        &["refset", "build", "--from", &bad, "--out", &out],
        "bad.csv:3: byte 0xff at column 6 is not UTF-8",
    );
    let mut jl = std::fs::read(&log).unwrap();
    let third = jl.iter().enumerate().filter(|(_, b)| **b == b'\n').nth(1).unwrap().0 + 1;
    jl.insert(third + 3, 0xfe);
    let jl = w("bad.jsonl", &jl);
    fail(&["replay", "--log", &jl, "--out", &out], "bad.jsonl:3: byte 0xfe at column 4 is not UTF-8");
    // 15: a JPEG over 16384 px a side says so once, in our words (not the decoder's advice).
    let mut jpg = std::fs::read(root().join("crates/hands/tests/fixtures/sparrow/peace/0.jpg")).unwrap();
    let sof = jpg.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
    jpg[sof + 5..sof + 9].copy_from_slice(&[0x4E, 0x20, 0x4E, 0x20]);
    let huge = w("huge.jpg", &jpg);
    let o = run(&["hands", &huge, "--out", &out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("huge.jpg: image is 20000×20000: outside 1..=16384 px a side"),
        "{err}"
    );
    assert!(!err.contains("set_limits") && !err.contains("end-of-image"), "{err}");
    // 9: a session name trials.csv could not give back is refused before anything is written.
    let clips = data("landmarks/scuba/landmarks.csv");
    for (name, needle) in
        [(" a", "starts or ends with a space"), ("x\"y", "contains a quote"), ("x\ny", "a line break")]
    {
        let o = dir.join("sessions").display().to_string();
        fail(
            &["sessions", "build", "--clips", &clips, "--sessions", name, "--trials", "2", "--out", &o],
            needle,
        );
        assert!(!dir.join("sessions").exists(), "{name:?}: nothing written");
    }
    // 9: a log session with a comma cannot be named in a trials file, and the message says so.
    let comma = w("comma.jsonl", b"{\"t\":0,\"label\":\"Hold\",\"session\":\"diver,one\"}\n");
    let trials = w("trials.csv", b"session,start,end,intent\n\"diver,one\",0,1,Diving\n");
    fail(
        &["replay", "--log", &comma, "--trials", &trials, "--out", &out],
        "trials.csv:2: expected 4 fields, found 5 (fields are not quoted in a trials file",
    );
}
