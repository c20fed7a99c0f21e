//! Hands at a distance, through the binary (needs `diversign models fetch`): `diversign distance`
//! on two real photos shrunk so that their hand is 17 px wide — MediaPipe's graph loses both
//! hands, the small-hand search (the default) finds both, with their landmarks where the
//! full-size landmarks say; 23 px hands in SIMULATED water found in the conditioning's fine view;
//! the video mode's search through `hands --video`; the landmark-quality
//! gate on a shrunk fist that the references would take for a thumbs-up, through `distance` and
//! `run`; bad flags.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

mod common;
use common::{fail, ok, root, tmp};

fn fixture(rel: &str) -> String {
    root().join("crates/hands/tests/fixtures").join(rel).display().to_string()
}

#[test]
fn the_search_finds_hands_mediapipe_s_graph_loses_at_17_px() {
    let dir = tmp("distance");
    let out = dir.join("d");
    let photos = [fixture("sparrow/open_palm/0.jpg"), fixture("sparrow/thumbs_up/0.jpg")];
    ok(&[
        "distance",
        &photos[0],
        &photos[1],
        "--widths",
        "17",
        "--water",
        "land",
        "--views",
        "--out",
        out.to_str().unwrap(),
    ]);
    let d = distance_json(&out);
    let rows = d["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2, "{d}");
    let (mp, ours) = (&rows[0], &rows[1]);
    assert!(mp["system"].as_str().unwrap().starts_with("mediapipe graph"), "{mp}");
    assert!(ours["system"].as_str().unwrap().starts_with("diversign (search 2,3"), "{ours}");
    // One hand in each photo, 17 px wide in the shrunk frame.
    assert_eq!((&mp["hands"], &mp["found"], &mp["width_px"]), (&2.into(), &0.into(), &17.0.into()), "{mp}");
    assert_eq!(
        (&ours["hands"], &ours["found"], &ours["false_frames"]),
        (&2.into(), &2.into(), &0.into()),
        "{ours}"
    );
    assert!(ours["landmark_error_pct"].as_f64().unwrap() < 15.0, "{ours}");
    assert!(std::fs::read_to_string(out.join("report.md")).unwrap().contains("| land | 17 |"));
    // The views: one PNG per photo, named in views.jsonl.
    let index = std::fs::read_to_string(out.join("views.jsonl")).unwrap();
    assert_eq!(index.lines().count(), 2, "{index}");
    let view = out.join("views/17px/000.png");
    assert!(view.is_file());
    // Video mode: the shrunk frame, again and again; the search looks in one window a frame, so
    // the hand is found within a cycle of the windows (12 + 20 for 480 × 360) and then tracked.
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..40 {
        std::fs::copy(&view, frames.join(format!("{i:04}.png"))).unwrap();
    }
    let v = dir.join("v.jsonl");
    ok(&["hands", "--video", frames.to_str().unwrap(), "--out", v.to_str().unwrap()]);
    let counts: Vec<usize> = std::fs::read_to_string(&v)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["hands"].as_array().unwrap().len())
        .collect();
    assert_eq!(counts.len(), 40);
    let first = counts.iter().position(|&n| n == 1).expect("found in video mode");
    assert!(first < 33, "found at frame {first}: {counts:?}");
    assert!(counts[first..].iter().all(|&n| n == 1), "then tracked: {counts:?}");
    // With the search off (MediaPipe's graph), never.
    ok(&[
        "hands",
        "--search",
        "off",
        "--video",
        frames.to_str().unwrap(),
        "--out",
        v.to_str().unwrap(),
        "--force",
    ]);
    assert!(std::fs::read_to_string(&v).unwrap().lines().all(|l| l.contains("\"hands\":[]")));
}

/// The row of the system whose name starts with `system` in `out`/distance.json.
/// The evaluation's distance.json in `out`.
fn distance_json(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("distance.json")).unwrap()).unwrap()
}

fn row(out: &std::path::Path, system: &str) -> serde_json::Value {
    let d = distance_json(out);
    let rows = d["rows"].as_array().unwrap();
    rows.iter().find(|r| r["system"].as_str().unwrap().starts_with(system)).unwrap().clone()
}

#[test]
fn a_shrunk_fist_read_as_thumbs_up_is_reject_through_the_quality_gate() {
    // A fist (drone `emergency`, a shape outside the vocabulary) shrunk to a 23 px hand: the
    // bundled references take its landmarks (the larger of its two hands, through the whole
    // frame's palm box, in image mode as in video mode) for a thumbs-up, but the landmark model
    // cannot tell which hand it is (handedness 0.81), and the gate's default bar is 0.85.
    let dir = tmp("distance-gate");
    let photo = fixture("drone/emergency/2a528749-6861-40f9-beeb-72535fc40f96_org.jpg");
    let labels = root().join("data/landmarks/drone/landmarks.csv").display().to_string();
    let args = |out: &str| -> Vec<String> {
        [
            "distance", &photo, "--labels", &labels, "--widths", "23", "--water", "land", "--views", "--out",
            out,
        ]
        .map(String::from)
        .to_vec()
    };
    let gated = dir.join("gated");
    ok(&common::strs(&args(gated.to_str().unwrap())));
    let r = row(&gated, "diversign");
    assert_eq!(
        (&r["found"], &r["unknown_frames"], &r["unknown_accepted"], &r["poor_frames"], &r["gesture_wrong"]),
        (&2.into(), &1.into(), &0.into(), &1.into(), &0.into()),
        "{r}"
    );
    let frames = common::lines(&gated.join("frames.jsonl"));
    let shrunk = frames
        .iter()
        .find(|f| f["system"].as_str().unwrap().starts_with("diversign") && f["width_px"] == 23.0)
        .unwrap();
    assert_eq!(
        (&shrunk["label"], &shrunk["ungated"], &shrunk["gated"]),
        (&"fist".into(), &"Surfacing".into(), &"REJECT".into()),
        "{shrunk}"
    );
    assert_eq!(shrunk["poor"], "landmarks unsure (handedness 0.81)", "{shrunk}");
    // The bar off: the same frame is a wrong command.
    let open = dir.join("open");
    let mut a = args(open.to_str().unwrap());
    a.extend(["--gate-min-handedness".into(), "0".into()]);
    ok(&common::strs(&a));
    let r = row(&open, "diversign");
    assert_eq!(
        (&r["unknown_accepted"], &r["gesture_wrong"], &r["poor_frames"]),
        (&1.into(), &1.into(), &0.into()),
        "{r}"
    );
    // Another: a `left` shrunk to 12 px, read right by the references, but its handedness 0.83 is
    // under the bar: REJECT, said why; with the bar off, the gesture.
    let left = fixture("drone/left/1c619037-e9ca-4ed4-a281-8e83b7be7fd4_org.jpg");
    let at12 = |out: &std::path::Path, bar: &str| {
        ok(&[
            "distance",
            &left,
            "--labels",
            &labels,
            "--widths",
            "12",
            "--water",
            "land",
            "--out",
            out.to_str().unwrap(),
            "--gate-min-handedness",
            bar,
        ]);
        row(out, "diversign")
    };
    let r = at12(&dir.join("left-gated"), "0.85");
    assert_eq!(
        (&r["found"], &r["gesture_right"], &r["poor_frames"]),
        (&1.into(), &0.into(), &1.into()),
        "{r}"
    );
    let r = at12(&dir.join("left-open"), "0");
    assert_eq!(
        (&r["found"], &r["gesture_right"], &r["poor_frames"]),
        (&1.into(), &1.into(), &0.into()),
        "{r}"
    );

    // The same view through `run`: REJECT, and the recording says why.
    let view = gated.join("views/23px/000.png");
    let recs = common::record(&view, &dir.join("rec"));
    assert_eq!(recs.len(), 1);
    assert_eq!(
        (&recs[0]["label"], &recs[0]["candidate"]),
        (&"REJECT".into(), &"Surfacing".into()),
        "{}",
        recs[0]
    );
    assert_eq!(recs[0]["poor"], "landmarks unsure (handedness 0.81)");
    let rec = dir.join("rec-open");
    ok(&[
        "run",
        "--source",
        view.to_str().unwrap(),
        "--vehicle",
        "log",
        "--record",
        rec.to_str().unwrap(),
        "--gate-min-handedness",
        "0",
    ]);
    let recs = common::lines(&rec.join("recognitions.jsonl"));
    assert_eq!((&recs[0]["label"], recs[0].get("poor")), (&"Surfacing".into(), None), "{}", recs[0]);
    fail(
        &["run", "--source", view.to_str().unwrap(), "--gate-min-handedness", "2"],
        "--gate-min-handedness 2: must be 0 to 1",
    );
}

#[test]
fn a_window_s_side_view_of_a_palm_the_whole_frame_found_leaves_that_hand_as_it_is() {
    // A clip frame shrunk to a 48 px hand: MediaPipe's graph finds it (a weak palm, 0.51, whose
    // hand is sure, presence 0.94). A window sees the same palm from the side, box beside box
    // (their IoU is small) but with nearly the same hand region; kept as another palm, it took
    // that region in the tracker's association and, short of the search's presence bar, lost the
    // hand (found 0 before the fix). The search must leave MediaPipe's hand as it is.
    let dir = tmp("distance-side-view");
    let out = dir.join("d");
    ok(&[
        "distance",
        &fixture("gesture_test_video/0025.jpg"),
        "--widths",
        "48",
        "--water",
        "land",
        "--views",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (mp, ours) = (row(&out, "mediapipe graph"), row(&out, "diversign"));
    assert_eq!((&mp["hands"], &mp["found"]), (&1.into(), &1.into()), "{mp}");
    assert_eq!(
        (&ours["hands"], &ours["found"], &ours["false_frames"]),
        (&1.into(), &1.into(), &0.into()),
        "{ours}"
    );
    // Through `hands`: the defaults give MediaPipe's hand exactly.
    let view = out.join("views/48px/000.png").display().to_string();
    let (on, off) = (dir.join("on.jsonl"), dir.join("off.jsonl"));
    ok(&["hands", &view, "--out", on.to_str().unwrap()]);
    ok(&["hands", &view, "--search", "off", "--out", off.to_str().unwrap()]);
    let (on, off) = (common::lines(&on), common::lines(&off));
    assert_eq!(off[0]["hands"].as_array().unwrap().len(), 1, "{}", off[0]);
    assert_eq!(on[0]["hands"], off[0]["hands"]);
}

#[test]
fn bad_distance_and_search_flags_are_clear_errors() {
    let p = fixture("sparrow/open_palm/0.jpg");
    let o = tmp("distance-bad").join("o").display().to_string();
    fail(&["distance", &p, "--widths", "2", "--out", &o], "--widths 2: each width must be 4 to 1000 pixels");
    fail(&["distance", &p, "--water", "sea:3", "--out", &o], "--water \"sea:3\"");
    fail(&["distance", &p, "--still", "1", "--out", &o], "--still <N>");
    fail(&["distance", &p, "--clips", "--out", &o], "is not a folder of frames");
    fail(
        &["distance", &p, "--still", "4", "--views", "--out", &o],
        "--views and --compare-search are for photos",
    );
    fail(&["distance", &p, "--still", "4", "--clips", "--out", &o], "cannot be used with");
    fail(&["distance", &p, "--still", "4", "--drift", "5", "--out", &o], "--drift 5: 0 to 4 pixels a frame");
    fail(
        &["distance", &p, "--still", "4", "--drift", "NaN", "--out", &o],
        "--drift NaN: 0 to 4 pixels a frame",
    );
    fail(
        &["distance", &p, "--drift", "1", "--out", &o],
        "--drift is for video mode: give --clips or --still",
    );
    fail(
        &["distance", &p, "--still", "4", "--hand-motion", "4.5", "--out", &o],
        "--hand-motion 4.5: 0 to 4 pixels a frame",
    );
    fail(
        &["distance", &p, "--still", "4", "--hand-motion", "inf", "--out", &o],
        "--hand-motion inf: 0 to 4 pixels a frame",
    );
    fail(
        &["distance", &p, "--hand-motion", "1", "--out", &o],
        "--hand-motion is for video mode: give --clips or --still",
    );
    fail(
        &["distance", &p, "--still", "4", "--hand-zoom", "6", "--out", &o],
        "--hand-zoom 6: 0 to 5 percent a frame",
    );
    fail(
        &["distance", &p, "--still", "4", "--hand-zoom=-1", "--out", &o],
        "--hand-zoom -1: 0 to 5 percent a frame",
    );
    fail(
        &["distance", &p, "--hand-zoom", "2", "--out", &o],
        "--hand-zoom is for video mode: give --clips or --still",
    );
    fail(&["hands", &p, "--search", "5", "--out", &o], "zoom 5: each level must be 2 to 4");
    fail(&["hands", &p, "--search", "2,x", "--out", &o], "expected zoom levels such as 2,3");
    fail(
        &["hands", &p, "--search-min-presence", "1.5", "--out", &o],
        "--search-min-presence 1.5: must be in [0, 1]",
    );
}

/// Hands from the body (MediaPipe Holistic's way): a drone photo shrunk to a 23 px hand, where
/// MediaPipe's graph finds no hand (only the person), gives both hands through the person's pose,
/// where the small-hand search finds them; a bad value is named; on tract (no person model) it is
/// off, and the start says so.
#[test]
fn hands_from_the_body_find_the_hands_the_palm_detector_loses() {
    let dir = tmp("body-hands");
    let photo = fixture("drone/closer/00563275-6798-425b-b5df-a0cf1d315270_org.jpg");
    let labels = root().join("data/landmarks/drone/landmarks.csv").display().to_string();
    let views = dir.join("views");
    ok(&[
        "distance",
        &photo,
        "--labels",
        &labels,
        "--widths",
        "23",
        "--water",
        "land",
        "--views",
        "--out",
        views.to_str().unwrap(),
    ]);
    let view = views.join("views/23px/000.png").display().to_string();
    let hands = |name: &str, extra: &[&str]| -> serde_json::Value {
        let out = dir.join(name);
        let mut a = vec!["hands", view.as_str(), "--out", out.to_str().unwrap()];
        a.extend(extra);
        ok(&a);
        common::lines(&out).remove(0)
    };
    let graph = hands("graph.jsonl", &["--search", "off"]);
    assert_eq!(graph["hands"].as_array().unwrap().len(), 0, "{graph}");
    assert!(graph["person"]["score"].as_f64().unwrap() > 0.9, "{graph}");
    let body = hands("body.jsonl", &["--search", "off", "--hands-from-body", "on"]);
    let search = hands("search.jsonl", &[]);
    let wrists = |l: &serde_json::Value| -> Vec<[f64; 2]> {
        let mut w: Vec<[f64; 2]> = l["hands"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| [h["landmarks"][0][0].as_f64().unwrap(), h["landmarks"][0][1].as_f64().unwrap()])
            .collect();
        w.sort_by(|a, b| a[0].total_cmp(&b[0]));
        w
    };
    let (b, s) = (wrists(&body), wrists(&search));
    assert_eq!((b.len(), s.len()), (2, 2), "body {body}\nsearch {search}");
    for (p, q) in b.iter().zip(&s) {
        // 640 × 480: the same wrists within 3 px.
        let d = ((p[0] - q[0]) * 640.0).hypot((p[1] - q[1]) * 480.0);
        assert!(d < 3.0, "wrist {p:?} from the body, {q:?} from the search: {d} px");
    }
    // The body's hands need the search's presence bar: at 1 none is sure enough.
    let strict =
        hands("strict.jsonl", &["--search", "off", "--hands-from-body", "on", "--search-min-presence", "1"]);
    assert_eq!(strict["hands"].as_array().unwrap().len(), 0, "{strict}");
    assert!(body.get("person").is_none(), "hands found: no person line: {body}");
    fail(
        &["hands", &view, "--out", "x.jsonl", "--hands-from-body", "maybe"],
        "\"maybe\": expected on or off",
    );
    // Asked for where it cannot run (tract has no person model): an error, nothing written.
    let out = dir.join("tract.jsonl");
    fail(
        &["hands", &view, "--out", out.to_str().unwrap(), "--hands-from-body", "on", "--backend", "tract"],
        "--hands-from-body on needs the person detector, and the tract backend has no person detection",
    );
    assert!(!out.exists());
}

/// Two development photos of the diving sign (three hands) shrunk so that their hand is 23 px
/// wide, in SIMULATED pool water at 3 m and coastal water at 2 m: the conditioning's
/// half-resolution blur wipes such a hand out (the build before the fine view found 2 and 0 of the
/// three, 1 and 0 of the two gestures; MediaPipe's graph none). The search's windows look at the
/// fine view (the stretch at full resolution, lightly denoised) and a small hand's crop that gives
/// no hand is tried again there: all three found in both waters, one gesture of two read right in
/// each (with the crop retry alone: 3 and 2 found, 2 and 1 right), no wrong one, no false hand in
/// the shrunk frames.
#[test]
fn a_23_px_hand_in_water_lost_to_the_blur_is_found_in_the_fine_view() {
    let out = tmp("distance-fine").join("d");
    let photos = [
        fixture("drone/down/0388310d-c0ed-4333-8892-8cf561b9752d_org.jpg"),
        fixture("drone/down/001731f9-0cc0-4ae0-9334-a5005c4d6c1a_org.jpg"),
    ];
    let labels = root().join("data/landmarks/drone/landmarks.csv").display().to_string();
    let mut args = vec!["distance"];
    args.extend(photos.iter().map(String::as_str));
    args.extend([
        "--labels",
        &labels,
        "--water",
        "IB:3,1C:2",
        "--widths",
        "23",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&args);
    let d = distance_json(&out);
    let rows = d["rows"].as_array().unwrap();
    let got: Vec<(String, String, u64, u64, u64, u64, u64)> = rows
        .iter()
        .map(|r| {
            let n = |k: &str| r[k].as_u64().unwrap();
            let name = r["system"].as_str().unwrap().split(' ').next().unwrap().to_string();
            let water = r["water"].as_str().unwrap().to_string();
            (name, water, n("hands"), n("found"), n("gesture_right"), n("gesture_wrong"), n("false_frames"))
        })
        .collect();
    let row = |s: &str, w: &str, f, g| (s.to_string(), w.to_string(), 3, f, g, 0, 0);
    assert_eq!(
        got,
        [
            row("mediapipe", "IB at 3 m", 0, 0),
            row("mediapipe", "1C at 2 m", 0, 0),
            row("diversign", "IB at 3 m", 3, 1),
            row("diversign", "1C at 2 m", 3, 1),
        ],
        "{d}"
    );
}

/// Video mode on a still scene (`--still`): two drone photos shrunk to a 23 px hand in SIMULATED
/// coastal water at 2 m, each a clip of 34 frames with fresh sensor noise: averaging over frames
/// (the default in a stream) finds 64 of the 69 hands the full-size clips give (without it 47;
/// both 58 and 31 with one search window a frame while nothing is tracked; MediaPipe's graph none
/// of its 85, which count a hand twice on some frames: see
/// `a_small_tracked_hand_found_again_by_a_new_palm_is_one_hand`), no false hand in either. With
/// `--max-hands 1`, where a tracked hand ends the search, the small tracked hand keeps the
/// averaging on. With the camera drifting (`--drift`) the average follows the scene.
#[test]
fn averaging_over_frames_finds_small_hands_in_noisy_water_that_one_frame_loses() {
    // The two photos as still clips of 34 frames, 23 px, coastal water at 2 m, into `name`.
    let still = |name: &str, extra: &[&str]| {
        let out = tmp(name).join("d");
        let photos = [
            fixture("drone/down/0388310d-c0ed-4333-8892-8cf561b9752d_org.jpg"),
            fixture("drone/down/001731f9-0cc0-4ae0-9334-a5005c4d6c1a_org.jpg"),
        ];
        let mut args = vec!["distance", &photos[0], &photos[1], "--still", "34", "--water", "1C:2"];
        args.extend(["--widths", "23", "--out", out.to_str().unwrap()]);
        args.extend(extra);
        ok(&args);
        out
    };
    let out = still("distance-still", &[]);
    let counts = |system: &str| {
        let r = row(&out, system);
        (
            r["frames"].as_u64().unwrap(),
            r["hands"].as_u64().unwrap(),
            r["found"].as_u64().unwrap(),
            r["false_frames"].as_u64().unwrap(),
        )
    };
    assert_eq!(counts("mediapipe graph"), (68, 85, 0, 0));
    assert_eq!(counts("diversign (search 2,3"), (68, 69, 64, 0));
    assert_eq!(counts("diversign without averaging"), (68, 69, 47, 0));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("(2 clips; clips processed in video mode"), "{md}");
    // With one hand wanted and tracked nothing is searched, but the tracked hand is small: the
    // frames are still averaged (59 of 68 when the averaging stopped with the search).
    let one = still("distance-still-one", &["--max-hands", "1"]);
    let r = row(&one, "diversign (search 2,3");
    assert_eq!(
        (r["hands"].as_u64(), r["found"].as_u64(), r["false_frames"].as_u64()),
        (Some(68), Some(64), Some(0))
    );
    let r = row(&one, "diversign without averaging");
    assert_eq!(r["found"].as_u64(), Some(47));
    // A drifting camera (`--drift 1`: the scene moves a pixel a frame): the average follows the
    // scene and still finds 64 (an average that did not follow it: 55; without the average 63 —
    // on these two clips the moving scene alone lets the windows see the hand in other noise);
    // at half a pixel a frame 64, without the average 47.
    let drift = still("distance-still-drift", &["--drift", "1"]);
    let r = row(&drift, "diversign (search 2,3");
    assert_eq!((r["found"].as_u64(), r["false_frames"].as_u64()), (Some(64), Some(0)));
    assert_eq!(row(&drift, "diversign without averaging")["found"].as_u64(), Some(63));
    let half = still("distance-still-drift-half", &["--drift", "0.5"]);
    assert_eq!(row(&half, "diversign (search 2,3")["found"].as_u64(), Some(64));
    assert_eq!(row(&half, "diversign without averaging")["found"].as_u64(), Some(47));
    let md = std::fs::read_to_string(drift.join("report.md")).unwrap();
    assert!(md.contains("The camera drifts: the shrunk scene moves 1 px a frame"), "{md}");
    let json = distance_json(&drift);
    assert_eq!(json["drift_px"].as_f64(), Some(1.0));
    assert!(json.get("hand_motion_px").is_none(), "the hands held still");
}

/// Video mode, the hands moving over a still scene (`--hand-motion 1`: each hand's box a pixel a
/// frame, SYNTHETIC), two drone photos as clips of 34 frames, 23 px, coastal water at 2 m: the
/// average follows the moving hand (its tracked region, and tile by tile before it is found) and
/// finds 63 of the 68 hands (the average before, which started the moving hand's blocks again,
/// 20 in a release build; without the average 6).
#[test]
fn the_average_follows_a_moving_hand() {
    let out = coastal_clips("distance-hand-moving", &["--hand-motion", "1"]);
    let r = row(&out, "diversign (search 2,3");
    assert_eq!(
        (r["hands"].as_u64(), r["found"].as_u64(), r["false_frames"].as_u64()),
        (Some(68), Some(63), Some(0))
    );
    assert_eq!(row(&out, "diversign without averaging")["found"].as_u64(), Some(6));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("The hands move over the still scene: each hand's box moves 1 px a frame"), "{md}");
    let json = distance_json(&out);
    assert_eq!(json["hand_motion_px"].as_f64(), Some(1.0));
}

/// `distance` on two drone photos as still clips of 34 frames, 23 px, coastal water at 2 m, with
/// `extra` flags; returns the output folder.
fn coastal_clips(name: &str, extra: &[&str]) -> std::path::PathBuf {
    let out = tmp(name).join("d");
    let photos = [
        fixture("drone/further/01d95249-331c-4665-abbc-8614ba725782_org.jpg"),
        fixture("drone/further/22eb1f3d-3313-4877-97dc-b2447e64dd86_org.jpg"),
    ];
    let o = out.to_str().unwrap().to_string();
    let mut args = vec![
        "distance", &photos[0], &photos[1], "--still", "34", "--water", "1C:2", "--widths", "23", "--out", &o,
    ];
    args.extend_from_slice(extra);
    ok(&args);
    out
}

/// Video mode, the hands coming closer and drawing back (`--hand-zoom 2`: each hand's box scaled
/// 2 % of its size a frame between 0.8 and 1.2 of it, SYNTHETIC), the two drone photos of the
/// test above, 23 px, coastal water at 2 m: the report says what was done and distance.json
/// records it; the average keeps 63 of the 68 hands (one frame with a false hand), without it 20
/// (a change in these counts is a change in what the average does with a hand whose size
/// changes).
#[test]
fn a_hand_coming_closer_is_evaluated_as_it_grows_and_shrinks() {
    let out = coastal_clips("distance-hand-zoom", &["--hand-zoom", "2"]);
    let r = row(&out, "diversign (search 2,3");
    assert_eq!(
        (r["hands"].as_u64(), r["found"].as_u64(), r["false_frames"].as_u64()),
        (Some(68), Some(63), Some(1))
    );
    assert_eq!(row(&out, "diversign without averaging")["found"].as_u64(), Some(20));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("The hands come closer and draw back: each hand's box is scaled about its centre, 2 % of its size a frame, back and forth between 0.8 and 1.2 of it"), "{md}");
    let json = distance_json(&out);
    assert_eq!(json["hand_zoom_pct"].as_f64(), Some(2.0));
    assert!(json.get("hand_motion_px").is_none(), "the hands did not move");
}

/// Video mode, a 23 px hand held still (a drone photo shrunk, 24 frames): MediaPipe's graph
/// (`--search off`) reports it twice on every other frame — the region tracked from its landmarks
/// and a new palm's region of the same hand overlap by less than the association's IoU — and the
/// defaults report it once on every frame.
#[test]
fn a_small_tracked_hand_found_again_by_a_new_palm_is_one_hand() {
    let dir = tmp("distance-twice");
    let out = dir.join("d");
    let photo = fixture("drone/left/21236421-edef-461c-a09d-87d1adba24b1_org.jpg");
    ok(&["distance", &photo, "--widths", "23", "--water", "land", "--views", "--out", out.to_str().unwrap()]);
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..24 {
        std::fs::copy(out.join("views/23px/000.png"), frames.join(format!("{i:04}.png"))).unwrap();
    }
    let counts = |extra: &[&str]| hand_counts(&dir, &frames, extra);
    let mediapipe = counts(&["--search", "off"]);
    assert_eq!(mediapipe.len(), 24);
    assert_eq!(mediapipe.iter().filter(|&&n| n == 2).count(), 12, "{mediapipe:?}");
    let ours = counts(&[]);
    assert_eq!(ours, vec![1; 24], "one hand on every frame");
}

/// Hands per frame of `hands --video` on the frames in `frames`, with `extra` flags.
fn hand_counts(dir: &std::path::Path, frames: &std::path::Path, extra: &[&str]) -> Vec<usize> {
    let v = dir.join("v.jsonl");
    let mut args =
        vec!["hands", "--video", frames.to_str().unwrap(), "--out", v.to_str().unwrap(), "--force"];
    args.extend(extra);
    ok(&args);
    std::fs::read_to_string(&v)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["hands"].as_array().unwrap().len())
        .collect()
}

/// A drone photo shrunk so that its hand is 23 px (the whole frame's palm pass misses it), as a
/// 640 × 480 frame in `dir`.
fn small_hand_frame(dir: &std::path::Path) -> std::path::PathBuf {
    let out = dir.join("d");
    let photo = fixture("drone/down/0388310d-c0ed-4333-8892-8cf561b9752d_org.jpg");
    ok(&["distance", &photo, "--widths", "23", "--water", "land", "--views", "--out", out.to_str().unwrap()]);
    out.join("views/23px/000.png")
}

/// Video mode, nothing tracked and nothing seen by the whole frame's pass: the search runs two
/// windows a frame by default, so a 23 px hand that the sixth window finds (frame 5 at one window
/// a frame) is found on frame 2; MediaPipe's graph never finds it.
#[test]
fn with_nothing_in_view_two_windows_a_frame_find_a_small_hand_sooner() {
    let dir = tmp("distance-idle");
    let frame = small_hand_frame(&dir);
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..12 {
        std::fs::copy(&frame, frames.join(format!("{i:04}.png"))).unwrap();
    }
    let first = |c: &[usize]| c.iter().position(|&n| n > 0);
    let one = hand_counts(&dir, &frames, &["--search-idle-windows", "1"]);
    assert_eq!(one.len(), 12);
    assert_eq!(first(&one), Some(5), "{one:?}");
    let two = hand_counts(&dir, &frames, &[]);
    assert_eq!(first(&two), Some(2), "{two:?}");
    assert!(two[2..].iter().all(|&n| n == 1), "tracked from then on: {two:?}");
    assert_eq!(first(&hand_counts(&dir, &frames, &["--search", "off"])), None);
    for bad in ["0", "9"] {
        let why = format!("invalid value '{bad}' for '--search-idle-windows <N>': {bad} is not in 1..=8");
        fail(&["hands", "--video", frames.to_str().unwrap(), "--search-idle-windows", bad], &why);
    }
}

/// Video mode: a 23 px hand tracked, then out of view for three frames (a blank frame), then back
/// where it was. The search looks around where the hand was lost first, so it is found on the
/// first frame it is back; before, the round robin went on from where it was and found it 8-11
/// frames later.
#[test]
fn a_small_hand_lost_for_a_moment_is_looked_for_where_it_was() {
    let dir = tmp("distance-lost");
    let frame = small_hand_frame(&dir);
    let blank = diversign_core::image::RgbImage::new(640, 480, vec![128; 640 * 480 * 3]).unwrap();
    let blank_png = dir.join("blank.png");
    std::fs::write(&blank_png, diversign_media::annotate::encode_png(&blank).unwrap()).unwrap();
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let seq = "HHHHHHHHBBBHHHHHHHHHHH";
    for (i, c) in seq.chars().enumerate() {
        let src = if c == 'H' { &frame } else { &blank_png };
        std::fs::copy(src, frames.join(format!("{i:04}.png"))).unwrap();
    }
    for extra in [&["--max-hands", "1"][..], &[]] {
        let c = hand_counts(&dir, &frames, extra);
        assert_eq!(c.len(), seq.len());
        let shown: String = c.iter().map(|n| n.to_string()).collect();
        assert_eq!(
            shown, "0011111100011111111111",
            "{extra:?}: found from frame 2, lost on the blank frames, found again at once"
        );
    }
}
