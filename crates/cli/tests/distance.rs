//! Hands at a distance, through the binary (needs `diversign models fetch`): `diversign distance`
//! on two real photos shrunk so that their hand is 17 px wide — MediaPipe's graph loses both
//! hands, the small-hand search (the default) finds both, with their landmarks where the
//! full-size landmarks say; the video mode's search through `hands --video`; bad flags.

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
    let d: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("distance.json")).unwrap()).unwrap();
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

#[test]
fn bad_distance_and_search_flags_are_clear_errors() {
    let p = fixture("sparrow/open_palm/0.jpg");
    let o = tmp("distance-bad").join("o").display().to_string();
    fail(&["distance", &p, "--widths", "2", "--out", &o], "--widths 2: each width must be 4 to 1000 pixels");
    fail(&["distance", &p, "--water", "sea:3", "--out", &o], "--water \"sea:3\"");
    fail(&["hands", &p, "--search", "5", "--out", &o], "zoom 5: each level must be 2 to 4");
    fail(&["hands", &p, "--search", "2,x", "--out", &o], "expected zoom levels such as 2,3");
    fail(
        &["hands", &p, "--search-min-presence", "1.5", "--out", &o],
        "--search-min-presence 1.5: must be in [0, 1]",
    );
}
