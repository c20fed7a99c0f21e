//! Hand perception: MediaPipe Hands 0.10.14 (legacy `solutions.hands` graph) reimplemented in
//! Rust on the original model files — palm detection, rotated hand ROI, 21 landmarks, world
//! landmarks, handedness and ROI-from-landmarks tracking, for up to two hands.

pub mod affinity;
pub mod backend;
pub mod body;
pub mod calibrate;
pub mod digest;
pub mod image;
pub mod landmark;
pub mod litert;
pub mod models;
pub mod palm;
pub mod pose;
pub mod roi;
pub mod search;
pub mod settings;
pub mod ssd;
pub mod tflite;
pub mod tracker;
pub mod xnnpack;

/// Errors of the perception stage.
#[derive(Debug, thiserror::Error)]
pub enum HandsError {
    /// A file could not be read or written.
    #[error("{file}: {err}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error (not a `source`: its text is already in the message).
        err: std::io::Error,
    },
    /// A model file is missing, corrupt or not what the graph expects.
    #[error("model: {0}")]
    Model(String),
    /// The inference runtime failed.
    #[error("inference: {0}")]
    Inference(String),
    /// An input image is unusable.
    #[error("{0}")]
    Image(String),
    /// A setting is out of its range.
    #[error("{0}")]
    Settings(String),
}

pub use settings::{PerceptionSettings, Pin};

use std::path::Path;

/// Which model pair to use (MediaPipe `model_complexity` 1 = full, 0 = lite).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ModelKind {
    /// palm_detection_full + hand_landmark_full (model_complexity 1).
    Full,
    /// The lite models (model_complexity 0).
    Lite,
    /// palm_detection_full + hand_landmark_lite: the lite landmark model (about twice as fast as
    /// the full one) behind the full palm detector (the lite one gains little). No MediaPipe
    /// model_complexity has this pair.
    LiteLandmarks,
}

impl ModelKind {
    /// The name `--model` takes.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Full => "full",
            ModelKind::Lite => "lite",
            ModelKind::LiteLandmarks => "lite-landmarks",
        }
    }

    /// MediaPipe's `model_complexity` with the same landmark model (1 full, 0 lite); the pair of
    /// `LiteLandmarks` has no MediaPipe equivalent, so its palm detector differs from that one's.
    pub fn mediapipe_complexity(self) -> u8 {
        match self {
            ModelKind::Full => 1,
            ModelKind::Lite | ModelKind::LiteLandmarks => 0,
        }
    }
}

/// Inference backend choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum BackendKind {
    /// LiteRT when `models fetch` got its library, else the system's XNNPACK when installed,
    /// else tract.
    Auto,
    /// Google's LiteRT with XNNPACK, loaded from the model cache.
    #[cfg_attr(feature = "clap", value(name = "litert"))]
    LiteRt,
    /// Pure-Rust tract (3–4× LiteRT's time; docs/performance.md).
    Tract,
    /// The system's XNNPACK (Debian's `libxnnpack0`), the models built as its subgraphs.
    Xnnpack,
}

impl BackendKind {
    /// Parses `auto`, `tract`, `litert` or `xnnpack`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "auto" => Some(BackendKind::Auto),
            "tract" => Some(BackendKind::Tract),
            "litert" => Some(BackendKind::LiteRt),
            "xnnpack" => Some(BackendKind::Xnnpack),
            _ => None,
        }
    }
}

/// The arithmetic the models run in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Precision {
    /// 32-bit floats: MediaPipe's own models, as published.
    #[default]
    Float,
    /// 8-bit integers: models diversign derives from the float ones (LiteRT only; tract and
    /// XNNPACK run the float models). No faster on x86 with AVX2; meant for ARM (docs/performance.md).
    Int8,
}

/// The palm and landmark model files of `kind`.
pub fn model_files(kind: ModelKind) -> (&'static str, &'static str) {
    match kind {
        ModelKind::Full => ("palm_detection_full.tflite", "hand_landmark_full.tflite"),
        ModelKind::Lite => ("palm_detection_lite.tflite", "hand_landmark_lite.tflite"),
        ModelKind::LiteLandmarks => ("palm_detection_full.tflite", "hand_landmark_lite.tflite"),
    }
}

/// Loads a model with the chosen backend (`Auto` resolved already), `threads` CPU threads, in
/// `precision` (int8 with LiteRT only: tract and XNNPACK get the float model).
pub fn load_backend(
    dir: &Path,
    name: &str,
    kind: BackendKind,
    threads: usize,
    precision: Precision,
) -> Result<Box<dyn backend::Backend>, HandsError> {
    let bytes = match (precision, kind) {
        (Precision::Int8, BackendKind::LiteRt) => models::load_int8(dir, name)?,
        _ => models::load(dir, name)?,
    };
    backend_for(&bytes, dir, kind, threads)
}

/// A backend of `kind` (`Auto` resolved already) running the model `bytes`, `threads` CPU
/// threads; LiteRT's library comes from the model cache `dir`.
pub fn backend_for(
    bytes: &[u8],
    dir: &Path,
    kind: BackendKind,
    threads: usize,
) -> Result<Box<dyn backend::Backend>, HandsError> {
    Ok(match kind {
        BackendKind::Tract | BackendKind::Auto => Box::new(backend::TractBackend::from_bytes(bytes)?),
        BackendKind::LiteRt => {
            let lib = litert::LiteRt::load(&models::litert_library(dir)?)?;
            Box::new(litert::LiteRtBackend::new(&lib, bytes, threads)?)
        }
        BackendKind::Xnnpack => Box::new(xnnpack::XnnpackBackend::new(bytes, threads)?),
    })
}

/// Resolves `Auto`: LiteRT when its library is cached and loads, else the system's XNNPACK when
/// its library loads (the armv7 machines LiteRT has no build for), else tract.
pub fn resolve_backend(dir: &Path, kind: BackendKind) -> BackendKind {
    resolve_backend_why(dir, kind).0
}

/// Resolves `Auto` like [`resolve_backend`], and says why LiteRT was not taken when it was not.
pub fn resolve_backend_why(dir: &Path, kind: BackendKind) -> (BackendKind, Option<String>) {
    match kind {
        BackendKind::Auto => match models::litert_library(dir).and_then(|p| litert::LiteRt::load(&p)) {
            Ok(_) => (BackendKind::LiteRt, None),
            Err(e) => match xnnpack::library() {
                Ok(_) => (BackendKind::Xnnpack, Some(e.to_string())),
                Err(_) => (BackendKind::Tract, Some(e.to_string())),
            },
        },
        k => (k, None),
    }
}

/// Opens the hands graph: loads and verifies the models from `dir`, builds the backends.
pub fn open(
    dir: &Path,
    kind: ModelKind,
    backend: BackendKind,
    options: tracker::Options,
) -> Result<tracker::HandTracker, HandsError> {
    let (palm, lm) = model_files(kind);
    let precision = options.precision;
    let (kind, why) = resolve_backend_why(dir, backend);
    let threads = options.threads.max(1);
    // The worker threads each model's runtime starts (only LiteRT with several threads starts
    // any), so that `HandTracker::pin_threads` can keep them on CPUs of their own.
    let snapshot = || match kind {
        BackendKind::LiteRt if threads > 1 => affinity::threads(),
        _ => Vec::new(),
    };
    let t0 = snapshot();
    let p = load_backend(dir, palm, kind, threads, precision)?;
    let t1 = snapshot();
    let l = load_backend(dir, lm, kind, threads, precision)?;
    let t2 = snapshot();
    let workers = vec![affinity::new_workers(&t0, &t1), affinity::new_workers(&t1, &t2)];
    let mut t =
        tracker::HandTracker::new(palm::PalmDetector::new(p)?, landmark::HandLandmarker::new(l)?, options)
            .with_workers(workers);
    if options.parallel_hands && options.max_hands >= 2 && kind == BackendKind::LiteRt {
        let a = landmark::HandLandmarker::new(load_backend(dir, lm, kind, 1, precision)?)?;
        let b = landmark::HandLandmarker::new(load_backend(dir, lm, kind, 1, precision)?)?;
        t = t.with_parallel_pair(a, b);
    }
    t.backend_note = why.map(|w| format!("LiteRT not used: {w}"));
    if options.person_every > 0 || options.body_hands {
        // One thread: it runs only on frames without a hand, beside nothing else.
        match load_backend(dir, pose::MODEL, kind, 1, Precision::Float).and_then(pose::PersonDetector::new) {
            Ok(p) => t = t.with_person(p),
            Err(e) => t.person_note = Some(format!("no person detection ({e})")),
        }
    }
    if options.body_hands {
        // Asked for by name: without it the option would do nothing, so that is an error.
        if let Some(why) = &t.person_note {
            return Err(HandsError::Settings(format!(
                "--hands-from-body on needs the person detector, and the {} backend has {why}; use \
                 --backend litert",
                t.backend_name()
            )));
        }
        let body = load_backend(dir, body::POSE_MODEL, kind, threads, Precision::Float).and_then(|p| {
            body::BodyHands::new(p, load_backend(dir, body::RECROP_MODEL, kind, 1, Precision::Float)?)
        })?;
        t = t.with_body(body);
    }
    Ok(t)
}
