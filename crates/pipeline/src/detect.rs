//! `diversign hands` as a library: the hands found in images (each on its own, MediaPipe's
//! static_image_mode) or in a stream of frames (tracked), one JSON line per image or frame in
//! the shape of MediaPipe's reference files. Images are written whole once all are done (a
//! failure leaves the output as it was); a stream is written a line at a time and flushed, into
//! a new file, or a temporary one renamed at the end when it replaces a file.

use diversign_core::files::{self, OutputError};
use diversign_hands::landmark::HandLandmarks;
use diversign_hands::tracker::HandTracker;
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why detection stopped.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// Perception.
    #[error(transparent)]
    Hands(#[from] diversign_hands::HandsError),
    /// Reading an image or opening the source.
    #[error(transparent)]
    Media(#[from] diversign_media::MediaError),
    /// Writing the output.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// A number as the reference files print it: 7 significant digits.
fn round(v: f32) -> Value {
    let s = format!("{v:.7e}");
    serde_json::from_str::<Value>(&s.parse::<f64>().map(|f| f.to_string()).unwrap_or(s))
        .unwrap_or(Value::Null)
}

/// One hand as JSON.
pub fn hand_json(h: &HandLandmarks) -> Value {
    let pts = |p: &[[f32; 3]; 21]| -> Value {
        p.iter().map(|q| Value::Array(q.iter().map(|&v| round(v)).collect())).collect()
    };
    json!({
        "handedness": h.handedness,
        "handedness_score": round(h.handedness_score),
        "landmarks": pts(&h.landmarks),
        "world_landmarks": pts(&h.world_landmarks),
        "presence": round(h.presence),
        "roi": {"x_center": round(h.roi.x_center), "y_center": round(h.roi.y_center), "width": round(h.roi.width), "height": round(h.roi.height), "rotation": round(h.roi.rotation)},
    })
}

/// A person in view on an image or frame where no hand was found ("a diver is in view but no hand
/// is found"): the detector's score, the body's centre (image-normalised) and size (pixels).
pub fn person_json(p: &diversign_hands::pose::PersonSeen) -> Value {
    json!({"score": round(p.score), "center": [round(p.center[0]), round(p.center[1])],
           "body_px": crate::wire::round1(p.body_px)})
}

/// What a detection did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Detected {
    /// Images or frames written.
    pub count: usize,
    /// Of them, conditioned for water.
    pub conditioned: usize,
    /// Frames that could not be decoded (streams).
    pub failures: usize,
    /// Images or frames with a person in view and no hand found.
    pub person_without_hand: usize,
}

/// The hands of each of `images` (image mode) into `out` (replaced only if `force`); warnings
/// (a damaged image) go to `warn`.
pub fn images(
    images: &[PathBuf],
    tracker: &mut HandTracker,
    cond: &mut diversign_enhance::Conditioner,
    out: &Path,
    force: bool,
    warn: &mut dyn FnMut(String),
) -> Result<Detected, DetectError> {
    let mut text = String::new();
    let mut hands = Vec::new();
    let mut done = Detected::default();
    for p in images {
        let (img, damaged) = diversign_media::image::open_checked(p)?;
        if let Some(d) = &damaged {
            warn(format!("warning: {}: {d}", p.display()));
        }
        let conditioned = crate::see(cond, tracker, &img, &mut hands)?;
        let mut line = json!({"file": p.display().to_string(), "width": img.width, "height": img.height,
                          "hands": hands.iter().map(hand_json).collect::<Vec<_>>()});
        if let Some(d) = damaged {
            line["damaged"] = d.into();
        }
        if conditioned {
            line["enhanced"] = true.into();
            done.conditioned += 1;
        }
        if let Some(p) = tracker.person() {
            line["person"] = person_json(&p);
            done.person_without_hand += 1;
        }
        text.push_str(&line.to_string());
        text.push('\n');
        done.count += 1;
    }
    files::write_new(out, text.as_bytes(), force)?;
    Ok(done)
}

/// The hands of every frame of `source` (video mode, tracked) into `out`, a line per frame,
/// until the source ends or `max_frames`; warnings (a damaged or undecodable frame) go to `warn`.
pub fn stream(
    source: &mut dyn diversign_media::FrameSource,
    tracker: &mut HandTracker,
    cond: &mut diversign_enhance::Conditioner,
    max_frames: Option<usize>,
    out: &Path,
    warn: &mut dyn FnMut(String),
) -> Result<Detected, DetectError> {
    let tmp = files::temp_name(out);
    let target = if out.exists() { &tmp } else { out };
    let wrote = |e| OutputError::io("writing", target, e);
    let f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(target)
        .map_err(|e| OutputError::io("creating", target, e))?;
    let mut w = std::io::BufWriter::new(f);
    let mut done = Detected::default();
    let mut hands = Vec::new();
    while max_frames.is_none_or(|m| done.count < m) {
        let Some(frame) = source.next_frame() else { break };
        let n = done.count;
        let (width, height) = match &frame.image {
            Some(img) => {
                if let Some(note) = &frame.error {
                    warn(format!("warning: frame {n}: {note}"));
                }
                crate::see(cond, tracker, img, &mut hands)?;
                (img.width, img.height)
            }
            None => {
                // A bad frame is a frame without hands; tracking restarts after it.
                warn(format!("warning: frame {n}: {}", frame.error.as_deref().unwrap_or("no image")));
                tracker.reset();
                cond.reset();
                hands.clear();
                done.failures += 1;
                (0, 0)
            }
        };
        let mut line = json!({"frame": n, "file": frame.name, "t": frame.t.secs(), "width": width, "height": height,
                          "hands": hands.iter().map(hand_json).collect::<Vec<_>>()});
        if let (Some(_), Some(d)) = (&frame.image, &frame.error) {
            line["damaged"] = d.as_str().into();
        }
        if frame.image.is_some() && cond.report().applied {
            line["enhanced"] = true.into();
            done.conditioned += 1;
        }
        if let Some(p) = tracker.person().filter(|_| frame.image.is_some()) {
            line["person"] = person_json(&p);
            done.person_without_hand += 1;
        }
        writeln!(w, "{line}").and_then(|_| w.flush()).map_err(wrote)?;
        done.count += 1;
    }
    w.flush().map_err(wrote)?;
    drop(w);
    if target == tmp {
        std::fs::rename(&tmp, out).map_err(|e| OutputError::io("writing", out, e))?;
    }
    Ok(done)
}
