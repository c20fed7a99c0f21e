//! End-to-end tests of `diversign classify` and `diversign refset …` on the real landmark fixtures.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

use std::path::Path;

fn data(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(p).display().to_string()
}

const SOURCES: [&str; 4] = [
    "landmarks/sparrow/landmarks.csv",
    "landmarks/drone/landmarks.csv",
    "landmarks/scuba/landmarks.csv",
    "landmarks/mediapipe_samples/landmarks.csv",
];

#[test]
fn bundled_reference_set_is_reproducible_from_the_fixtures() {
    let out = tmp("repro").join("default.csv");
    let mut args = vec!["refset".to_string(), "build".into(), "--from".into()];
    args.extend(SOURCES.iter().map(|s| data(s)));
    args.extend(["--out".into(), out.display().to_string()]);
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&a);
    let built = std::fs::read_to_string(&out).unwrap();
    let bundled = std::fs::read_to_string(data("refset/default.csv")).unwrap();
    assert!(built == bundled, "data/refset/default.csv is stale: run scripts/build-default-refset");
}

#[test]
fn classify_writes_one_line_per_row_in_order() {
    let dir = tmp("classify");
    let pred = dir.join("pred.csv");
    ok(&["classify", "--landmarks", &data("landmarks/drone/landmarks.csv"), "--out", pred.to_str().unwrap()]);
    let text = std::fs::read_to_string(&pred).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "row,label,distance,margin");
    assert_eq!(lines.len(), 361, "360 rows + header");
    let input = std::fs::read_to_string(data("landmarks/drone/landmarks.csv")).unwrap();
    let x0 = input.lines().next().unwrap().split(',').position(|c| c == "x0").unwrap();
    let (mut known, mut own) = (0, 0);
    for (i, (p, row)) in lines[1..].iter().zip(input.lines().skip(1)).enumerate() {
        let f: Vec<&str> = p.split(',').collect();
        assert_eq!(f[0], i.to_string());
        let no_hand = row.split(',').nth(x0) == Some("");
        if no_hand {
            assert_eq!(&f[1..], ["NONE", "", ""], "row {i}");
        } else {
            assert!(f[2].parse::<f32>().unwrap() >= 0.0);
            assert_ne!(f[1], "NONE");
            // These rows are in the reference set (a few were edited out or condensed away as
            // near duplicates): nearly all come back as their own class.
            let truth = row.split(',').next().unwrap();
            if ["Hold", "Surfacing", "Diving", "Tracking", "Left", "Right"].contains(&truth) {
                known += 1;
                own += (f[1] == truth) as usize;
            }
        }
    }
    assert!(own as f64 >= 0.97 * known as f64, "{own} of {known} in-set rows recognised as themselves");
}

#[test]
fn held_out_accuracy_and_unknown_rejection_on_real_data() {
    // The four protocols at the bundled settings: (a) two folds by group (a scuba sequence or a
    // photo is never split), (b) each scuba pose run held out, (c) each source held out, and under
    // each (d) the real unknown shapes of the held-out part (horns, fists, index up, OK, not-OK,
    // palm up) must be refused.
    let mut args = vec!["refset".to_string(), "evaluate".into(), "--train".into()];
    args.extend(SOURCES.iter().map(|s| data(s)));
    let dir = tmp("eval");
    args.extend(
        ["--protocol", "all", "--ignore", "no_class", "--quantiles", "0.98", "--out"].map(String::from),
    );
    args.push(dir.display().to_string());
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let report = ok(&a);
    assert!(report.contains("| (b) leave-pose-out | 3 |"), "{report}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scores.json")).unwrap()).unwrap();
    let protocols = s["protocols"].as_array().unwrap();
    assert_eq!(protocols.len(), 3);
    for (p, target) in protocols.iter().zip([0.98, 0.95, 0.95]) {
        let name = p["protocol"].as_str().unwrap();
        let balanced = p["result"]["balanced_accuracy"].as_f64().unwrap();
        let unknown = p["result"]["pooled"]["unknown_accepted"].as_f64().unwrap();
        assert!(balanced >= target, "{name}: balanced accuracy {balanced} < {target}");
        assert!(unknown <= 0.05, "{name}: unknown shapes accepted {unknown}");
        assert!(p["result"]["pooled"]["n_unknown"].as_u64().unwrap() > 1000, "{name}");
    }
    // Floors per class and per split, not only pooled means (a little under what is measured, so
    // that a regression of one class or one held-out part fails): (class recall, split balanced
    // accuracy, split known-rejected, split unknown-accepted) per protocol.
    for (p, (class_floor, split_floor, rejected_cap, unknown_cap)) in
        protocols.iter().zip([(0.94, 0.98, 0.03, 0.03), (0.94, 0.97, 0.03, 0.03), (0.90, 0.92, 0.08, 0.05)])
    {
        let name = p["protocol"].as_str().unwrap();
        let classes: Vec<&serde_json::Value> = p["result"]["pooled"]["per_class"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["support"].as_u64().unwrap() > 0)
            .collect();
        assert!(classes.len() >= 3, "{name}: {classes:?}");
        for c in &classes {
            let recall = c["recall"].as_f64().unwrap();
            assert!(recall >= class_floor, "{name}: {} recall {recall} < {class_floor}", c["class"]);
        }
        for sp in p["result"]["splits"].as_array().unwrap() {
            let (n, sc) = (sp["name"].as_str().unwrap(), &sp["scores"]);
            let b = sp["balanced_accuracy"].as_f64().unwrap();
            assert!(b >= split_floor, "{name} / {n}: balanced accuracy {b} < {split_floor}");
            let r = sc["known_rejected"].as_f64().unwrap();
            assert!(r <= rejected_cap, "{name} / {n}: known rejected {r} > {rejected_cap}");
            let u = sc["unknown_accepted"].as_f64().unwrap();
            assert!(u <= unknown_cap, "{name} / {n}: unknown accepted {u} > {unknown_cap}");
        }
    }
    // The two-hand gesture in every protocol — held out by sequence (a), by pose run (b: no pair
    // of that run among the references) and by source (c: no pair at all; recognised from its
    // parts) — recall >= 0.90 (issue 19's target), and the diver's two thumbs down (161 two-hand
    // Diving frames) never read as it.
    for p in protocols {
        let (name, pooled) = (p["protocol"].as_str().unwrap(), &p["result"]["pooled"]);
        let classes = pooled["per_class"].as_array().unwrap();
        let top = classes.iter().find(|c| c["class"] == "SurfacingTop").unwrap_or_else(|| panic!("{name}"));
        assert!(top["support"].as_u64().unwrap() >= 100, "{name}: {top}");
        assert!(top["recall"].as_f64().unwrap() >= 0.90, "{name}: {top}");
        let conf = &pooled["confusion"];
        let col = conf["predicted"].as_array().unwrap().iter().position(|c| c == "SurfacingTop").unwrap();
        let row = conf["truth"].as_array().unwrap().iter().position(|c| c == "Diving").unwrap();
        assert_eq!(conf["counts"][row][col], 0, "{name}: thumbs down read as SurfacingTop: {conf}");
    }
    // Splits really hold their part out: leave-source-out has one split per source.
    let names: Vec<&str> = protocols[2]["result"]["splits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["drone", "mediapipe_samples", "scuba", "sparrow"]);
    // An existing report is not overwritten without --force.
    fail(&a, "already exists; add --force");
}

#[test]
fn refset_edit_round_trip() {
    let dir = tmp("edit");
    let set = dir.join("set.csv");
    let s = set.to_str().unwrap();
    ok(&["refset", "build", "--from", &data(SOURCES[0]), "--out", s]);
    let stats = ok(&["refset", "stats", s]);
    assert!(stats.contains("| Hold | 1 | 60 |"), "{stats}");
    ok(&["refset", "remove", s, "--class", "Tracking"]);
    assert!(!ok(&["refset", "stats", s]).contains("| Tracking |"));
    // Add the drone V signs back as Tracking, and the drone thumbs as Left/Right.
    let added = ok(&["refset", "add", s, "--from", &data(SOURCES[1])]);
    assert!(added.contains("| Tracking | 1 | 72 |"), "{added}");
    assert!(added.contains("| Left | 1 | 36 |"), "{added}");
    let other = dir.join("other.csv");
    ok(&["refset", "build", "--from", &data(SOURCES[0]), "--out", other.to_str().unwrap()]);
    let merged = dir.join("merged.csv");
    let o = run(&["refset", "merge", s, other.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = String::from_utf8_lossy(&o.stdout);
    // The sparrow rows both sets hold are counted once (left out with a warning); the Tracking
    // rows removed from one come back from the other.
    assert!(m.contains("| Hold | 1 | 96 |") && m.contains("| Tracking | 1 | 132 |"), "{m}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning: left out 180 of 240 rows already in"), "{err}");
    // A set merged with itself, or added to itself, would double every row: refused.
    let again = dir.join("again.csv");
    fail(
        &["refset", "merge", s, s, "--out", again.to_str().unwrap()],
        "every one of the 430 rows is already in",
    );
    fail(&["refset", "add", s, "--from", s, "--out", again.to_str().unwrap()], "is already in");
    let audit = ok(&["refset", "audit", merged.to_str().unwrap()]);
    assert!(audit.contains("Separability V_ij"));
    assert!(audit.contains("Least separable pairs"));
}

#[test]
fn audit_of_the_default_set_warns_about_hold() {
    let audit = ok(&["refset", "audit"]);
    assert!(audit.contains("| Hold | Tracking |") || audit.contains("| V | Hold |"), "{audit}");
    assert!(audit.contains("WARNING: the authorisation gesture Hold"), "{audit}");
}

#[test]
fn bad_landmarks_and_reference_sets_fail_with_file_and_line() {
    let dir = tmp("bad");
    let header = "label,width,height,".to_string()
        + &(0..21).flat_map(|i| ["x", "y", "z"].map(|c| format!("{c}{i}"))).collect::<Vec<_>>().join(",");
    let coords = vec!["0.5"; 63].join(",");
    let cases = [
        (
            "nan.csv",
            format!("{header}\nHold,640,480,{}\n", coords.replacen("0.5", "NaN", 1)),
            "nan.csv:2: column x0: NaN is not finite",
        ),
        (
            "inf.csv",
            format!("{header}\nHold,640,480,{}\n", coords.replacen("0.5", "inf", 1)),
            "inf.csv:2: column x0",
        ),
        ("cols.csv", format!("{header}\nHold,640,480,{coords},1\n"), "cols.csv:2: expected 66 columns"),
        ("head.csv", "label,width\n".to_string(), "head.csv:1: missing column `height`"),
    ];
    let out = dir.join("p.csv");
    for (name, text, needle) in &cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let _ = std::fs::remove_file(&out);
        fail(&["classify", "--landmarks", p.to_str().unwrap(), "--out", out.to_str().unwrap()], needle);
    }
    // Reference-set files: a feature definition mismatch, an empty class, a duplicate class.
    let good = std::fs::read_to_string(data("refset/default.csv")).unwrap();
    let refsets = [
        (
            "feat.csv",
            good.replacen("# feature diversign-hand-v2", "# feature other-v9", 1),
            "feat.csv:2: feature definition \"other-v9\" differs",
        ),
        (
            "empty.csv",
            good.replacen(
                "# class Left",
                "# class Extra hands=1 n=0 gate-shape=0.5 gate-pose=0.5\n# class Left",
                1,
            ),
            "class Extra is empty",
        ),
        (
            "dup.csv",
            good.replacen(
                "# class Left",
                "# class hold hands=1 n=1 gate-shape=0.5 gate-pose=0.5\n# class Left",
                1,
            ),
            "duplicate class name \"hold\"",
        ),
        (
            "n.csv",
            good.replacen("# class Left hands=1 n=36", "# class Left hands=1 n=37", 1),
            "declares n=37 but has 36 rows",
        ),
        (
            "ver.csv",
            good.replacen("# diversign-refset 2", "# diversign-refset 7", 1),
            "ver.csv:1: format version 7",
        ),
        (
            "v1.csv",
            good.replacen("# diversign-refset 2", "# diversign-refset 1", 1),
            "v1.csv:1: a version-1 reference set",
        ),
        ("mask.csv", good.replacen(",sparrow,", ",sparrow,zz", 1), "bad variants mask"),
        ("bom.csv", format!("\u{feff}{good}"), ""),
    ];
    for (name, text, needle) in &refsets {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let _ = std::fs::remove_file(&out);
        if needle.is_empty() {
            // A byte-order mark (written by some editors) is not an error.
            ok(&[
                "classify",
                "--refset",
                p.to_str().unwrap(),
                "--landmarks",
                &data(SOURCES[0]),
                "--out",
                out.to_str().unwrap(),
            ]);
            continue;
        }
        fail(
            &[
                "classify",
                "--refset",
                p.to_str().unwrap(),
                "--landmarks",
                &data(SOURCES[0]),
                "--out",
                out.to_str().unwrap(),
            ],
            needle,
        );
    }
    // Building: a class with a single row cannot be calibrated.
    let one = dir.join("one.csv");
    std::fs::write(
        &one,
        format!(
            "{header}\nHold,640,480,{}\nHold,640,480,{}\nLeft,640,480,{}\n",
            real_hand(0.0),
            real_hand(0.01),
            real_hand(0.0)
        ),
    )
    .unwrap();
    fail(
        &["refset", "build", "--from", one.to_str().unwrap(), "--out", dir.join("x.csv").to_str().unwrap()],
        "class \"Left\" has 1 reference row",
    );
}

/// A real hand from the sparrow fixture, shifted by `dx`.
fn real_hand(dx: f32) -> String {
    let text = std::fs::read_to_string(data(SOURCES[0])).unwrap();
    let x0 = text.lines().next().unwrap().split(',').position(|c| c == "x0").unwrap();
    let row = text.lines().nth(1).unwrap();
    row.split(',')
        .skip(x0)
        .take(63)
        .enumerate()
        .map(|(i, v)| {
            let x: f32 = v.parse().unwrap();
            if i % 3 == 0 {
                (x + dx).to_string()
            } else {
                x.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}
