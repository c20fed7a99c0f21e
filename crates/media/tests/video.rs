//! GStreamer sources on a real H.264 video (feature `video`): frame count and container timestamps,
//! decoding past a corrupted middle with the missing frames marked, and clear errors for files that
//! are not video.
#![cfg(feature = "video")]
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use diversign_media::open_source;
use std::path::PathBuf;

fn video() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/video/landmarker_test_video.mp4"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("diversign-media-video-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn decodes_every_frame_with_container_timestamps() {
    let mut src = open_source(video().to_str().unwrap(), 30.0).unwrap();
    let mut ts = Vec::new();
    while let Some(f) = src.next_frame() {
        let img = f.image.expect("every frame of the intact file decodes");
        assert_eq!((img.width, img.height), (640, 360));
        assert!(f.error.is_none() && !f.stalled);
        ts.push(f.t.0);
    }
    assert_eq!(ts.len(), 202, "the file has 202 frames");
    // 25 fps: PTS 80 ms, 120 ms, … (the container's own clock, not processing time).
    assert_eq!(ts[0], 80_000);
    assert!(ts.windows(2).all(|w| w[1] - w[0] == 40_000), "{:?}", &ts[..5]);
}

#[test]
fn corrupt_middle_is_decoded_past_with_missing_frames_marked() {
    let mut bytes = std::fs::read(video()).unwrap();
    let m = bytes.len() / 2;
    bytes[m..m + 4000].fill(0xaa);
    let p = tmp("corrupt.mp4");
    std::fs::write(&p, &bytes).unwrap();
    let mut src = open_source(p.to_str().unwrap(), 30.0).unwrap();
    let (mut ok, mut missing, mut last) = (0, 0, -1i64);
    while let Some(f) = src.next_frame() {
        assert!(f.t.0 > last, "timestamps increase");
        last = f.t.0;
        match f.image {
            Some(_) => ok += 1,
            None => {
                assert!(f.error.as_deref().unwrap_or("").contains("missing"), "{:?}", f.error);
                missing += 1;
            }
        }
    }
    assert!(missing >= 1, "the corruption shows as missing frames");
    assert!(ok >= 150, "decoding went on past the corruption: {ok} frames");
    assert!(last >= 8_000_000, "reached the end of the clip: {last} µs");
}

#[test]
fn not_a_video_is_a_clear_error() {
    let p = tmp("notes.mp4");
    std::fs::write(&p, b"this is not a video\n").unwrap();
    let e = open_source(p.to_str().unwrap(), 30.0).err().expect("error");
    assert!(e.to_string().contains("notes.mp4"), "{e}");
    let e = open_source("/nonexistent/clip.mp4", 30.0).err().expect("error");
    assert!(e.to_string().contains("/nonexistent/clip.mp4") && e.to_string().contains("no such file"), "{e}");
    let e = open_source("rtp://0.0.0.0", 30.0).err().expect("error");
    assert!(e.to_string().contains("HOST:PORT"), "{e}");
}
