//! `diversign models …` and `diversign hands …`: perception at the edge.

use anyhow::{bail, Result};
use clap::{Args, Subcommand};
use diversign_enhance::Mode;
use diversign_hands::models;
use diversign_pipeline::detect;
use std::path::PathBuf;

/// `diversign models` subcommands.
#[derive(Subcommand, Debug)]
pub enum ModelsCmd {
    /// Download the pinned mediapipe==0.10.14 wheel with pip, extract and verify the models.
    Fetch(ModelsArgs),
    /// Check that the cached models are present and intact.
    Verify(ModelsArgs),
}

/// Where the models live.
#[derive(Args, Debug)]
pub struct ModelsArgs {
    /// Model cache (default: $DIVERSIGN_MODELS, else $XDG_CACHE_HOME/diversign/models).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Python interpreter that runs pip.
    #[arg(long, default_value = "python3")]
    pub python: String,
    /// Skip the LiteRT runtime (the tract backend needs only the models).
    #[arg(long)]
    pub no_litert: bool,
}

/// Runs a `diversign models` subcommand.
pub fn models_cmd(c: ModelsCmd) -> Result<()> {
    let lines = match c {
        ModelsCmd::Fetch(a) => {
            models::fetch_report(&a.dir.unwrap_or_else(models::cache_dir), &a.python, !a.no_litert)?
        }
        ModelsCmd::Verify(a) => models::verify_report(&a.dir.unwrap_or_else(models::default_dir))?,
    };
    for l in lines {
        println!("{l}");
    }
    Ok(())
}

/// The hands graph's flags.
pub type PerceptionArgs = diversign_hands::PerceptionSettings;

/// Opens the hands graph in image mode (`static_mode`) or video mode; `paced`: whether frames
/// will arrive paced (what `--pin auto` decides on). Notes go to stderr.
pub fn open(
    p: &PerceptionArgs,
    static_mode: bool,
    paced: bool,
) -> Result<diversign_hands::tracker::HandTracker> {
    Ok(p.open(static_mode, paced, &mut |n| eprintln!("{n}"))?)
}

/// A found hand as the evaluations take it: its landmarks and the landmark model's scores.
pub fn seen(h: &diversign_hands::landmark::HandLandmarks) -> diversign_eval::underwater::evaluate::Seen {
    diversign_eval::underwater::evaluate::Seen {
        landmarks: h.landmarks,
        quality: diversign_recognize::HandQuality { presence: h.presence, handedness: h.handedness_score },
    }
}

/// `--enhance`: image conditioning for water before perception.
#[derive(Args, Debug, Clone, Copy, Default)]
pub struct EnhanceArgs {
    /// Condition frames for water before perception (veil, colour cast, noise;
    /// docs/underwater.md): auto — only frames that look underwater (land frames go in untouched),
    /// on — every frame, off — none.
    #[arg(long, value_enum, default_value_t = Mode::Auto)]
    pub enhance: Mode,
}

/// Arguments of `diversign hands` (a fixed interface).
#[derive(Args, Debug)]
pub struct HandsArgs {
    /// Images, each processed independently (image mode).
    pub images: Vec<PathBuf>,
    /// A video, processed in video mode (tracking): a folder of frames (name order), a playlist,
    /// or with the `video` feature a video file, `v4l2:///dev/video0`, `rtp://…` or `gst:…`.
    #[arg(long)]
    pub video: Option<String>,
    /// Frame rate of the clock for folders of frames (their `t`).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// How video sources are decoded.
    #[command(flatten)]
    pub decoding: diversign_media::Decoding,
    /// Stop after this many frames (live sources run until interrupted otherwise).
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Output JSONL (the shape of MediaPipe's reference files).
    #[arg(long)]
    pub out: PathBuf,
    /// Overwrite --out if it exists.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub perception: PerceptionArgs,
    #[command(flatten)]
    pub enhance: EnhanceArgs,
}

/// Runs `diversign hands`.
pub fn hands(a: HandsArgs) -> Result<()> {
    match (&a.video, a.images.is_empty()) {
        (Some(_), false) => bail!("give images or --video, not both"),
        (None, true) => bail!("give one or more images, or --video SOURCE"),
        _ => {}
    }
    diversign_core::files::check_new(&a.out, a.force)?;
    let spec = a.video.as_deref().map(diversign_media::SourceSpec::parse).transpose()?;
    let paced = spec.as_ref().is_some_and(|s| s.is_live());
    // Images are independent (MediaPipe's static_image_mode); a video is tracked.
    let perception = match &spec {
        Some(spec) => diversign_pipeline::run::for_source(&a.perception, spec, &a.decoding),
        None => a.perception.clone(),
    };
    let mut tracker = open(&perception, a.video.is_none(), paced)?;
    eprintln!("backend: {}", tracker.backend_name());
    // Conditioning for water: images each on their own, a video as a stream.
    let mut cond = diversign_enhance::Conditioner::new(a.enhance.enhance);
    cond.set_stream(a.video.is_some());
    let warn = &mut |w: String| eprintln!("{w}");
    let (done, what) = match &spec {
        None => (detect::images(&a.images, &mut tracker, &mut cond, &a.out, a.force, warn)?, "images"),
        Some(spec) => {
            let stall = std::time::Duration::from_secs(1);
            let mut source = diversign_media::open_spec(spec, a.fps, stall, &a.decoding)?;
            if let Some(d) = source.decoding() {
                eprintln!("source: {d}");
            }
            let done = detect::stream(source.as_mut(), &mut tracker, &mut cond, a.max_frames, &a.out, warn)?;
            if done.failures > 0 {
                eprintln!("{} frame(s) could not be decoded", done.failures);
            }
            (done, "frames")
        }
    };
    let conditioned = match done.conditioned {
        0 => String::new(),
        n => format!(", {n} conditioned for water"),
    };
    let person = match done.person_without_hand {
        0 => String::new(),
        n => format!(", {n} with a diver in view but no hand found"),
    };
    eprintln!("wrote {} ({} {what}{conditioned}{person})", a.out.display(), done.count);
    Ok(())
}
