//! Perception in water, through the binary (needs `diversign models fetch`): `underwater render`
//! and `underwater evaluate`, `--enhance` in `hands` (land output unchanged under `auto`; a
//! SIMULATED underwater photo found only with conditioning), and the demo session played under
//! water producing its commands through `run`.

mod common;
use common::{fail, fixture_photos, lines, ok, root, tmp};

fn fixture(rel: &str) -> String {
    root().join("crates/hands/tests/fixtures").join(rel).display().to_string()
}

#[test]
fn land_photos_come_out_of_hands_exactly_as_without_conditioning() {
    let dir = tmp("land");
    let photos = fixture_photos();
    assert!(photos.len() >= 80, "{}", photos.len());
    let run = |mode: &str| {
        let out = dir.join(format!("{mode}.jsonl"));
        let mut args = vec!["hands", "--enhance", mode, "--out", out.to_str().unwrap()];
        args.extend(photos.iter().map(String::as_str));
        ok(&args);
        std::fs::read_to_string(&out).unwrap()
    };
    let (auto, off) = (run("auto"), run("off"));
    assert_eq!(auto.lines().count(), photos.len());
    assert!(auto.lines().any(|l| l.contains("\"landmarks\"")), "hands were found");
    assert_eq!(auto, off, "--enhance auto changed a land photo's result");
    assert!(!auto.contains("enhanced"));
}

#[test]
fn an_underwater_view_is_found_only_when_conditioned() {
    let dir = tmp("view");
    let views = dir.join("views");
    let stdout = ok(&[
        "underwater",
        "render",
        &fixture("drone/left/027fe9fc-c935-430b-a003-ffe1425efeca_org.jpg"),
        &fixture("sparrow/thumbs_up/0.jpg"),
        "--water",
        "1C",
        "--range",
        "2",
        "--out",
        views.to_str().unwrap(),
    ]);
    let files: Vec<&str> = stdout.lines().collect();
    assert_eq!(files.len(), 2, "{stdout}");
    assert!(files.iter().all(|f| f.ends_with("-1C-2m.png") && std::path::Path::new(f).exists()));
    let hands = |mode: &str| {
        let out = dir.join(format!("{mode}.jsonl"));
        let mut args = vec!["hands", "--enhance", mode, "--out", out.to_str().unwrap()];
        args.extend(files.iter().copied());
        ok(&args);
        lines(&out)
    };
    let (auto, off) = (hands("auto"), hands("off"));
    assert_eq!(auto.len(), 2);
    for (a, o) in auto.iter().zip(&off) {
        assert_eq!(a["enhanced"], true, "judged underwater: {}", a["file"]);
        assert!(o.get("enhanced").is_none());
        assert_eq!(a["hands"].as_array().unwrap().len(), 1, "found with conditioning: {}", a["file"]);
        assert_eq!(o["hands"].as_array().unwrap().len(), 0, "not found without: {}", o["file"]);
        // Size of the frame, not of the half-resolution view perception saw.
        assert_eq!((a["width"].clone(), a["height"].clone()), (o["width"].clone(), o["height"].clone()));
    }
    // The same seed renders the same view; an existing output is not overwritten.
    fail(
        &[
            "underwater",
            "render",
            &fixture("sparrow/thumbs_up/0.jpg"),
            "--water",
            "1C",
            "--range",
            "2",
            "--out",
            views.to_str().unwrap(),
        ],
        "is not empty",
    );
}

#[test]
fn the_demo_session_under_water_still_gives_its_commands() {
    let land = tmp("demo-land");
    let water = tmp("demo-water");
    let off = tmp("demo-off");
    let commands = |dir: &std::path::Path| -> Vec<String> {
        lines(&dir.join("run/commands.jsonl"))
            .iter()
            .map(|c| c["command"].as_str().unwrap().to_string())
            .collect()
    };
    ok(&["demo", "--out", land.to_str().unwrap(), "--force"]);
    ok(&["demo", "--water", "1C:2", "--out", water.to_str().unwrap(), "--force"]);
    ok(&["demo", "--water", "1C:2", "--enhance", "off", "--out", off.to_str().unwrap(), "--force"]);
    let expected = commands(&land);
    assert!(expected.len() >= 10 && expected.contains(&"track".to_string()), "{expected:?}");
    assert_eq!(commands(&water), expected, "the water run gives the land run's commands");
    assert!(commands(&off).is_empty(), "without conditioning nothing is seen: {:?}", commands(&off));
    // The recording says which frames were conditioned: every frame of the water run (the
    // photos are underwater views), none of the land run.
    let rec = lines(&water.join("run/recognitions.jsonl"));
    assert!(!rec.is_empty() && rec.iter().all(|r| r["enhanced"] == true));
    assert!(lines(&land.join("run/recognitions.jsonl")).iter().all(|r| r.get("enhanced").is_none()));
}

#[test]
fn evaluate_compares_conditioning_off_and_auto_and_says_it_is_a_simulation() {
    let out = tmp("eval");
    let o = out.join("r");
    ok(&[
        "underwater",
        "evaluate",
        &fixture("sparrow/thumbs_up"),
        &fixture("sparrow/open_palm"),
        "--labels",
        &root().join("data/landmarks/sparrow/landmarks.csv").display().to_string(),
        "--water",
        "1C",
        "--ranges",
        "2",
        "--ablate",
        "",
        "--vary",
        "veil=1.6",
        "--vary-at",
        "1C:2",
        "--out",
        o.to_str().unwrap(),
    ]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("underwater.json")).unwrap()).unwrap();
    assert!(json["note"].as_str().unwrap().starts_with("SIMULATED"));
    assert_eq!(json["land"]["photos"], 16);
    assert_eq!(json["land"]["auto_conditioned"], 0);
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    let (off, auto) = (&rows[0], &rows[1]);
    assert_eq!((off["variant"].as_str(), auto["variant"].as_str()), (Some("off"), Some("auto")));
    assert_eq!(off["land_hands"], 16);
    let f = |r: &serde_json::Value| r["found_rate"].as_f64().unwrap();
    assert!(f(auto) >= 0.8 && f(auto) > f(off) + 0.4, "off {} auto {}", f(off), f(auto));
    assert!(auto["gesture_view"].as_u64().unwrap() > off["gesture_view"].as_u64().unwrap());
    // The departures: the defaults again (the same views: the main table's numbers), then the
    // brighter veil, which costs hands but leaves the conditioning far ahead of none.
    let deps = json["departures"].as_array().unwrap();
    let names: Vec<(&str, &str)> =
        deps.iter().map(|r| (r["view"].as_str().unwrap(), r["variant"].as_str().unwrap())).collect();
    assert_eq!(names, [("default", "off"), ("default", "auto"), ("veil 1.6", "off"), ("veil 1.6", "auto")]);
    assert_eq!(
        (deps[0]["found"].clone(), deps[1]["found"].clone()),
        (off["found"].clone(), auto["found"].clone())
    );
    assert!(
        f(&deps[3]) >= 0.5 && f(&deps[3]) > f(&deps[2]) + 0.4,
        "veil 1.6: {} {}",
        f(&deps[2]),
        f(&deps[3])
    );
    assert!(f(&deps[3]) <= f(auto), "a brighter veil is not easier");
    let md = std::fs::read_to_string(o.join("report.md")).unwrap();
    assert!(md.contains("SIMULATED") && md.contains("| 1C | 2 m | auto |") && md.contains("views.jpg"));
    assert!(
        md.contains("## Waters that differ from the renderer's defaults") && md.contains("| veil 1.6 | **")
    );
    let csv = std::fs::read_to_string(o.join("underwater.csv")).unwrap();
    assert!(csv.lines().any(|l| l.starts_with("departure,\"veil 1.6\",1C,2,\"auto\"")), "{csv}");
    for f in ["views.jpg", "views-auto.jpg", "underwater.csv"] {
        assert!(o.join(f).metadata().unwrap().len() > 100, "{f}");
    }
}

#[test]
fn bad_water_ranges_and_modes_are_named() {
    let out = tmp("bad");
    let photo = fixture("sparrow/peace/0.jpg");
    let o = out.join("x");
    let r = |extra: &[&str], needle: &str| {
        let mut args = vec!["underwater", "render", photo.as_str(), "--out", o.to_str().unwrap()];
        args.extend_from_slice(extra);
        fail(&args, needle);
    };
    r(&["--water", "harbour", "--range", "2"], "unknown water type \"harbour\": expected one of I, IA, IB");
    r(&["--water", "3C", "--range", "0"], "range 0: must be in (0, 20] m");
    r(&["--water", "3C", "--range", "25"], "range 25: must be in (0, 20] m");
    r(&["--water", "3C", "--range", "2", "--depth", "-3"], "depth -3: must be in [0, 60] m");
    r(&["--water", "3C", "--range", "-1"], "range -1: must be in (0, 20] m");
    r(&["--water", "3C", "--range", "2", "--veil", "9"], "veil 9: must be in [0, 4]");
    r(&["--water", "3C", "--range", "2", "--attenuation", "5"], "attenuation 5: must be in [0.25, 4]");
    r(&["--water", "3C", "--range", "2", "--veil-tint", "2"], "veil tint 2: must be in [-1, 1]");
    r(&["--water", "3C", "--range", "2", "--noise", "-1"], "--noise -1: must be in [0, 50]");
    let e = |extra: &[&str], needle: &str| {
        let mut args = vec!["underwater", "evaluate", photo.as_str(), "--out", o.to_str().unwrap()];
        args.extend_from_slice(extra);
        fail(&args, needle);
    };
    e(&["--vary", "fog=1"], "--vary \"fog=1\": \"fog=1\": expected standard or NAME=V1,V2");
    e(&["--vary", "veil=0.4,9"], "--vary \"veil=0.4,9\": veil 9: must be in [0, 4]");
    e(&["--vary", "veil=1", "--vary-at", ""], "--vary needs at least one --vary-at cell");
    e(&["--vary", "veil=1", "--vary-at", "1C"], "--vary-at \"1C\"");
    fail(&["demo", "--water", "3C", "--out", o.to_str().unwrap()], "expected TYPE:RANGE");
    fail(&["demo", "--water", "9Z:2", "--out", o.to_str().unwrap()], "unknown water type \"9Z\"");
    fail(
        &["hands", photo.as_str(), "--enhance", "sometimes", "--out", o.to_str().unwrap()],
        "invalid value 'sometimes' for '--enhance",
    );
    fail(&["run", "--source", photo.as_str(), "--enhance", "maybe"], "[possible values: auto, on, off]");
    assert!(!o.exists(), "nothing written on a refusal");
}
