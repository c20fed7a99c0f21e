//! `diversign bench hands`: per-stage latency of the hands graph on real frames, side by side with
//! MediaPipe itself (timed in the same run by `scripts/dev/time_mediapipe.py`) and the ratio.

use crate::hands::PerceptionArgs;
use anyhow::{bail, Context, Result};
use clap::Args;
use diversign_hands::image::RgbImage;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Arguments of `diversign bench hands`.
#[derive(Args, Debug)]
pub struct BenchHandsArgs {
    /// Frames for the video-mode run (default: the bundled landmarker_test_video frames).
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// Photos for the image-mode run (default: the bundled sparrow photos).
    #[arg(long)]
    pub photos: Option<PathBuf>,
    /// A Python with mediapipe==0.10.14 to time MediaPipe on the same frames (skipped if absent).
    #[arg(long)]
    pub mediapipe_python: Option<String>,
    /// Repeat each set this many times.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    #[command(flatten)]
    pub perception: PerceptionArgs,
}

fn fixtures() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../hands/tests/fixtures"))
}

fn images_under(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("reading {}", d.display()))? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e, "jpg" | "jpeg" | "png"))
            {
                out.push(p);
            }
        }
    }
    out.sort();
    if out.is_empty() {
        bail!("{}: no images", dir.display());
    }
    Ok(out)
}

fn median(v: &mut [Duration]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort();
    v[v.len() / 2].as_secs_f64() * 1e3
}

struct Run {
    total: f64,
    p90: f64,
    stages: Vec<(&'static str, f64)>,
    decode: f64,
    palm_frames: usize,
    frames: usize,
}

fn run_ours(p: &PerceptionArgs, files: &[PathBuf], static_mode: bool, repeat: usize) -> Result<Run> {
    let mut tracker = p.open(static_mode)?;
    let mut decode = Vec::new();
    let imgs: Vec<RgbImage> = files
        .iter()
        .map(|f| {
            let s = Instant::now();
            let i = RgbImage::open(f);
            decode.push(s.elapsed());
            i
        })
        .collect::<Result<_, _>>()?;
    tracker.process(&imgs[0])?; // warm-up
    tracker.reset();
    let mut total = Vec::new();
    let mut st: Vec<Vec<Duration>> = vec![Vec::new(); 6];
    let mut palm_frames = 0;
    for _ in 0..repeat.max(1) {
        tracker.reset();
        for img in &imgs {
            let s = Instant::now();
            tracker.process(img)?;
            total.push(s.elapsed());
            let t = tracker.times;
            palm_frames += t.palm_ran as usize;
            for (k, d) in [t.palm_prep, t.palm_model, t.palm_post, t.crop, t.landmark_model, t.post]
                .into_iter()
                .enumerate()
            {
                st[k].push(d);
            }
        }
    }
    let frames = total.len();
    let mut sorted = total.clone();
    sorted.sort();
    let p90 = sorted[((frames - 1) as f64 * 0.9) as usize].as_secs_f64() * 1e3;
    let names = [
        "palm letterbox",
        "palm model",
        "palm decode+NMS",
        "landmark crop",
        "landmark model",
        "post + tracking",
    ];
    let stages = names.iter().zip(st.iter_mut()).map(|(n, v)| (*n, median(v))).collect();
    Ok(Run { total: median(&mut total), p90, stages, decode: median(&mut decode), palm_frames, frames })
}

fn run_mediapipe(python: &str, mode: &str, max_hands: usize, files: &[PathBuf]) -> Result<f64> {
    let script = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scripts/dev/time_mediapipe.py"));
    let out = Command::new(python)
        .arg(&script)
        .arg(mode)
        .arg(max_hands.to_string())
        .args(files)
        .output()
        .with_context(|| format!("running {python} {}", script.display()))?;
    if !out.status.success() {
        bail!("MediaPipe timing failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or("");
    let v: serde_json::Value =
        serde_json::from_str(line).with_context(|| format!("MediaPipe timing output {line:?}"))?;
    v["median_ms"].as_f64().context("median_ms missing")
}

/// One benchmark scenario: what runs, on which frames, and the ratio target against MediaPipe.
struct Scenario {
    name: &'static str,
    files: Vec<PathBuf>,
    static_mode: bool,
    max_hands: usize,
    redetect_every: u32,
    target: f64,
}

/// Runs `diversign bench hands`.
pub fn bench_hands(a: BenchHandsArgs) -> Result<()> {
    let frames = images_under(&a.frames.clone().unwrap_or_else(|| fixtures().join("landmarker_test_video")))?;
    let photos = images_under(&a.photos.clone().unwrap_or_else(|| fixtures().join("sparrow")))?;
    // A real frame with no hand in it (MediaPipe finds none), repeated.
    let empty = fixtures().join("drone/right/f43ab3a4-c3ff-4178-a349-9b7d7a4d36d6_org.jpg");
    let scenarios = [
        Scenario {
            name: "tracking one hand (max_hands 1)",
            files: frames.clone(),
            static_mode: false,
            max_hands: 1,
            redetect_every: 1,
            target: 0.5,
        },
        Scenario {
            name: "image mode, hand present",
            files: photos,
            static_mode: true,
            max_hands: a.perception.max_hands,
            redetect_every: 1,
            target: 0.5,
        },
        Scenario {
            name: "no hand in view",
            files: vec![empty; 40],
            static_mode: false,
            max_hands: a.perception.max_hands,
            redetect_every: 1,
            target: 0.5,
        },
        Scenario {
            name: "max_hands 2, one hand in view",
            files: frames,
            static_mode: false,
            max_hands: 2,
            redetect_every: a.perception.redetect_every.max(1),
            target: 0.3,
        },
    ];
    let backend = {
        let dir = a.perception.models.clone().unwrap_or_else(diversign_hands::models::default_dir);
        let kind = diversign_hands::BackendKind::parse(&a.perception.backend)
            .unwrap_or(diversign_hands::BackendKind::Auto);
        format!("{:?}", diversign_hands::resolve_backend(&dir, kind)).to_lowercase()
    };
    println!(
        "diversign bench hands — model {}, backend {backend}, {} thread(s) per model, re-detection every {} frame(s) in the two-hand scenario",
        a.perception.model, a.perception.threads, a.perception.redetect_every
    );
    println!("\n| scenario | frames | palm ran | diversign median ms | p90 | MediaPipe median ms | ratio | target |\n|---|---|---|---|---|---|---|---|");
    let mut details = String::new();
    for sc in &scenarios {
        let mut p = a.perception.clone();
        p.max_hands = sc.max_hands;
        p.redetect_every = sc.redetect_every;
        let r = run_ours(&p, &sc.files, sc.static_mode, a.repeat)?;
        let mode = if sc.static_mode { "image" } else { "video" };
        let mp = match &a.mediapipe_python {
            Some(py) => Some(run_mediapipe(py, mode, sc.max_hands, &sc.files)?),
            None => None,
        };
        let (mps, ratio) = match mp {
            Some(m) => {
                let q = r.total / m;
                (format!("{m:.2}"), format!("{q:.2} {}", if q <= sc.target { "✓" } else { "✗" }))
            }
            None => ("–".into(), "–".into()),
        };
        println!(
            "| {} ({mode}) | {} | {} | {:.2} | {:.2} | {mps} | {ratio} | ≤ {} |",
            sc.name, r.frames, r.palm_frames, r.total, r.p90, sc.target
        );
        details.push_str(&format!(
            "\n{}: per-stage medians, ms (decode {:.2} ms per image, not in the total):\n",
            sc.name, r.decode
        ));
        for (s, v) in &r.stages {
            details.push_str(&format!("  {s:<18} {v:.3}\n"));
        }
    }
    print!("{details}");
    if a.mediapipe_python.is_none() {
        println!("\n(MediaPipe not timed: pass --mediapipe-python PATH, a Python with mediapipe==0.10.14)");
    }
    Ok(())
}
