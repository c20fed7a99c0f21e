//! `diversign distance`: hands at working distance — the photos shrunk so that their largest
//! hand is a few tens of pixels wide, on land and in SIMULATED waters, MediaPipe's graph beside
//! diversign's defaults (docs/perception.md "Hands at a distance").

use crate::hands::{EnhanceArgs, PerceptionArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use diversign_enhance::{Conditioner, Mode};
use diversign_eval::distance::{self, Plan, System};
use diversign_eval::underwater::{outputs, View};
use diversign_hands::search::Zooms;
use std::cell::RefCell;
use std::path::PathBuf;

/// Arguments of `diversign distance`.
#[derive(Args, Debug)]
pub struct DistanceArgs {
    /// Land photos: files, or folders searched for .jpg/.jpeg/.png.
    #[arg(required = true)]
    pub photos: Vec<PathBuf>,
    /// The largest hand's width in the shrunk frames, pixels, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = vec![48.0, 34.0, 23.0, 17.0, 12.0])]
    pub widths: Vec<f32>,
    /// Where, comma-separated: `land`, or a SIMULATED water TYPE:RANGE (e.g. IB:3, I:2, 1C:2).
    #[arg(long, value_delimiter = ',', default_values = ["land", "IB:3", "I:2", "1C:2"])]
    pub water: Vec<String>,
    /// More small-hand search settings to compare beside the defaults (each a --search value,
    /// e.g. `2` `2,4`), with the conditioning as --enhance says.
    #[arg(long, num_args = 1.., value_parser = Zooms::parse)]
    pub compare_search: Vec<Zooms>,
    #[command(flatten)]
    pub perception: PerceptionArgs,
    #[command(flatten)]
    pub enhance: EnhanceArgs,
    /// Landmark CSVs whose `label` and `group` (source/file) name the gesture of each photo (for
    /// the gesture columns; photos without one count for hands only).
    #[arg(long, num_args = 1..)]
    pub labels: Vec<PathBuf>,
    /// Reference set of the gesture columns (default: the bundled one).
    #[arg(long)]
    pub refset: Option<PathBuf>,
    #[command(flatten)]
    pub gate: diversign_recognize::QualityGate,
    /// Output folder (distance.json, report.md, frames.jsonl: what the recognizer made of every
    /// labelled frame).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the shrunk land frames (as MediaPipe's graph's full-size hands sized them) as
    /// PNG under --out/views/WIDTHpx/, with views.jsonl naming each one's photo: for running
    /// another system (MediaPipe itself: scripts/dev/distance_mediapipe.py) on the same pixels.
    #[arg(long)]
    pub views: bool,
    /// Video mode: each folder of PHOTOS is a clip (its frames in name order), tracked frame
    /// after frame with the conditioning seeing a stream, the sensor's noise drawn afresh per
    /// frame; diversign without averaging over frames beside (no gesture or hand-free columns;
    /// averaging runs only with the small-hand search on, so with --search off the two are one).
    #[arg(long, conflicts_with = "still")]
    pub clips: bool,
    /// Video mode on a still scene: each photo a clip of N frames (2 to 100), the same picture
    /// with fresh sensor noise in every frame (a diver holding a gesture before a vehicle keeping
    /// station: the best case for averaging over frames).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(2..=100))]
    pub still: Option<u32>,
    /// Video mode (--clips, --still): the camera drifts, moving the shrunk scene PX pixels a
    /// frame (0 to 4) back and forth along a line from 12 px left and 6 px up of where it was to
    /// 12 px right and 6 px down (less where the picture nearly fills the frame) — a vehicle
    /// keeping station, wandering; the full-size reference does not move.
    #[arg(long, value_name = "PX", default_value_t = 0.0)]
    pub drift: f32,
    /// Video mode (--clips, --still): the hands move over the scene, each hand's box PX pixels a
    /// frame (0 to 4) back and forth along a line from 8 px up and 4 px left of where it was to 8
    /// px down and 4 px right — a diver's hand bobbing (SYNTHETIC: where the box was is filled
    /// with the colour around it).
    #[arg(long, value_name = "PX", default_value_t = 0.0)]
    pub hand_motion: f32,
    /// Video mode (--clips, --still): the hands come closer and draw back, each hand's box
    /// scaled about its centre PCT percent of its size a frame (0 to 5), back and forth between
    /// 0.8 and 1.2 of it, growing first (SYNTHETIC: bilinear, where the box was is filled with the
    /// colour around it); with --hand-motion it also moves.
    #[arg(long, value_name = "PCT", default_value_t = 0.0)]
    pub hand_zoom: f32,
    /// Replace the files of an earlier evaluation in --out.
    #[arg(long)]
    pub force: bool,
}

/// Runs `diversign distance`.
pub fn run(a: DistanceArgs) -> Result<()> {
    if a.widths.is_empty() || a.water.is_empty() {
        bail!("--widths and --water need at least one value each");
    }
    if let Some(w) = a.widths.iter().find(|w| !(w.is_finite() && **w >= 4.0 && **w <= 1000.0)) {
        bail!("--widths {w}: each width must be 4 to 1000 pixels");
    }
    a.gate.check()?;
    let waters = a
        .water
        .iter()
        .map(|s| match s.trim() {
            "land" => Ok(None),
            s => View::parse(s)
                .map(Some)
                .with_context(|| format!("--water {s:?} (land, or TYPE:RANGE such as IB:3)")),
        })
        .collect::<Result<Vec<_>>>()?;
    let video = a.clips || a.still.is_some();
    // A motion a frame: within its bound, and only where frames follow each other.
    for (flag, px, max, unit) in [
        ("--drift", a.drift, distance::MAX_DRIFT, "pixels"),
        ("--hand-motion", a.hand_motion, distance::MAX_HAND_MOTION, "pixels"),
        ("--hand-zoom", a.hand_zoom, distance::MAX_HAND_ZOOM, "percent"),
    ] {
        if !(px.is_finite() && (0.0..=max).contains(&px)) {
            bail!("{flag} {px}: 0 to {max} {unit} a frame");
        }
        if px > 0.0 && !video {
            bail!("{flag} is for video mode: give --clips or --still");
        }
    }
    if video {
        let clips = load_clips(&a)?;
        diversign_core::files::out_dir(&a.out, a.force)?;
        let d = run_clips(&a, &waters, &clips)?;
        return write(&a, &d, None);
    }
    diversign_core::files::out_dir(&a.out, a.force)?;
    let photos = outputs::photos(&a.photos, &a.labels)?;
    let vocab = diversign_core::Vocabulary::default_set();
    let refset = crate::refset::load_refset(a.refset.as_deref(), &vocab)?;
    if photos.is_empty() {
        bail!("no photos found in {:?}", a.photos);
    }
    let tracker = RefCell::new(crate::hands::open(&a.perception, true, false)?);
    eprintln!("hands at a distance: {} photos, backend {}", photos.len(), tracker.borrow().backend_name());
    // MediaPipe's graph (its results equal MediaPipe 0.10.14's: docs/perception.md), then
    // diversign as configured, then the settings compared.
    let body = a.perception.hands_from_body;
    let with_body = if body { ", hands from the body" } else { "" };
    let mut settings =
        vec![("mediapipe graph (search off, conditioning off)".to_string(), Zooms::OFF, Mode::Off, false)];
    settings.push((
        format!(
            "diversign (search {}, conditioning {:?}{with_body})",
            a.perception.search, a.enhance.enhance
        )
        .to_lowercase(),
        a.perception.search,
        a.enhance.enhance,
        body,
    ));
    for z in &a.compare_search {
        settings.push((
            format!("search {z}, conditioning {:?}{with_body}", a.enhance.enhance).to_lowercase(),
            *z,
            a.enhance.enhance,
            body,
        ));
    }
    let mut systems: Vec<System> = settings
        .into_iter()
        .map(|(name, zooms, mode, body)| {
            let mut cond = Conditioner::new(mode);
            let tracker = &tracker;
            let mut hands = Vec::new();
            System {
                name,
                perceive: Box::new(move |img, _| {
                    let mut t = tracker.borrow_mut();
                    t.set_search(zooms);
                    t.set_body_hands(body);
                    diversign_pipeline::see(&mut cond, &mut *t, img, &mut hands)
                        .map_err(|e| e.to_string())?;
                    Ok(hands.iter().map(crate::hands::seen).collect())
                }),
            }
        })
        .collect();
    let t0 = std::time::Instant::now();
    let gestures = vocab.gestures().iter().map(|g| g.name.clone()).collect();
    let plan = Plan { widths: a.widths.clone(), waters, gate: a.gate, gestures };
    let mut index = String::new();
    let mut save = |i: usize, width: f32, img: &diversign_core::image::RgbImage| -> Result<(), String> {
        if !a.views {
            return Ok(());
        }
        let rel = format!("views/{width}px/{i:03}.png");
        let png = diversign_media::annotate::encode_png(img).map_err(|e| e.to_string())?;
        diversign_core::files::write_new(&a.out.join(&rel), &png, a.force).map_err(|e| e.to_string())?;
        index.push_str(
            &serde_json::json!({"view": rel, "photo": photos[i].name, "width_px": width}).to_string(),
        );
        index.push('\n');
        Ok(())
    };
    let d = distance::evaluate(&photos, &plan, refset.classifier(), &mut systems, &mut save, &mut |m| {
        eprintln!("  {m} ({:.0} s)", t0.elapsed().as_secs_f64())
    })
    .map_err(|e| anyhow::anyhow!(e))?;
    write(&a, &d, Some(&index))
}

/// Writes the evaluation's files (`views`: the index of the shrunk frames written) and prints it.
fn write(a: &DistanceArgs, d: &distance::Distance, views: Option<&str>) -> Result<()> {
    if let (true, Some(index)) = (a.views, views) {
        diversign_core::files::write_new(&a.out.join("views.jsonl"), index.as_bytes(), a.force)?;
    }
    let mut lines = String::new();
    for f in &d.frames {
        lines.push_str(&serde_json::to_string(f)?);
        lines.push('\n');
    }
    diversign_core::files::write_new(&a.out.join("frames.jsonl"), lines.as_bytes(), a.force)?;
    let md = distance::markdown(d);
    let json = serde_json::to_string_pretty(d)?;
    diversign_core::files::write_new(&a.out.join("distance.json"), json.as_bytes(), a.force)?;
    diversign_core::files::write_new(&a.out.join("report.md"), md.as_bytes(), a.force)?;
    println!("{md}");
    eprintln!("results in {}", a.out.display());
    Ok(())
}

/// The clips of `--clips` (each folder's frames) or `--still` (each photo repeated).
fn load_clips(a: &DistanceArgs) -> Result<Vec<distance::Clip>> {
    if a.views || !a.compare_search.is_empty() {
        bail!("--views and --compare-search are for photos, not with --clips or --still");
    }
    let mut clips = Vec::new();
    if let Some(n) = a.still {
        for p in outputs::photos(&a.photos, &[])? {
            clips.push(distance::Clip { name: p.name, frames: vec![p.image; n as usize] });
        }
    } else {
        for dir in &a.photos {
            if !dir.is_dir() {
                bail!("--clips: {} is not a folder of frames", dir.display());
            }
            let frames = outputs::photos(std::slice::from_ref(dir), &[])?;
            clips.push(distance::Clip {
                name: dir.display().to_string(),
                frames: frames.into_iter().map(|p| p.image).collect(),
            });
        }
    }
    Ok(clips)
}

/// `--clips` / `--still`: the clips in video mode — MediaPipe's graph, diversign as configured,
/// and diversign without averaging over frames.
fn run_clips(
    a: &DistanceArgs,
    waters: &[Option<View>],
    clips: &[distance::Clip],
) -> Result<distance::Distance> {
    let tracker = RefCell::new(crate::hands::open(&a.perception, false, false)?);
    let n: usize = clips.iter().map(|c| c.frames.len()).sum();
    eprintln!(
        "hands at a distance, video mode: {} clips, {n} frames, backend {}",
        clips.len(),
        tracker.borrow().backend_name()
    );
    let defaults = diversign_enhance::Settings::default();
    let body = a.perception.hands_from_body;
    let with_body = if body { ", hands from the body" } else { "" };
    let (search, enhance) = (a.perception.search, a.enhance.enhance);
    let settings = [
        ("mediapipe graph (search off, conditioning off)".to_string(), Zooms::OFF, Mode::Off, defaults, false),
        (
            format!("diversign (search {search}, conditioning {enhance:?}{with_body})").to_lowercase(),
            search,
            enhance,
            defaults,
            body,
        ),
        (
            format!("diversign without averaging over frames (search {search}, conditioning {enhance:?}{with_body})")
                .to_lowercase(),
            search,
            enhance,
            diversign_enhance::Settings { average_frames: 1, ..defaults },
            body,
        ),
    ];
    let mut systems: Vec<distance::ClipSystem> = settings
        .into_iter()
        .map(|(name, zooms, mode, settings, body)| {
            let mut cond = Conditioner::with_settings(mode, settings);
            let tracker = &tracker;
            let mut hands = Vec::new();
            distance::ClipSystem {
                name,
                perceive: Box::new(move |img, first| {
                    let mut t = tracker.borrow_mut();
                    if first {
                        // (Setting the search starts it again — the first window, no hand
                        // lost from the clip before: only here.)
                        t.reset();
                        t.set_search(zooms);
                        t.set_body_hands(body);
                        cond.set_stream(true);
                    }
                    diversign_pipeline::see(&mut cond, &mut *t, img, &mut hands)
                        .map_err(|e| e.to_string())?;
                    Ok(hands.iter().map(crate::hands::seen).collect())
                }),
            }
        })
        .collect();
    let t0 = std::time::Instant::now();
    distance::evaluate_clips(
        clips,
        &a.widths,
        [a.drift, a.hand_motion, a.hand_zoom],
        waters,
        &mut systems,
        &mut |m| eprintln!("  {m} ({:.0} s)", t0.elapsed().as_secs_f64()),
    )
    .map_err(|e| anyhow::anyhow!(e))
}
