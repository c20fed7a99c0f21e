//! Hand perception: MediaPipe Hands 0.10.14 (legacy `solutions.hands` graph) reimplemented in
//! Rust on the original model files — palm detection, rotated hand ROI, 21 landmarks, world
//! landmarks, handedness and ROI-from-landmarks tracking, for up to two hands.

pub mod backend;
pub mod image;
pub mod landmark;
pub mod models;
pub mod palm;
pub mod roi;
pub mod tflite;
pub mod tracker;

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
}

use std::path::Path;

/// Which model pair to use (MediaPipe `model_complexity` 1 = full, 0 = lite).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelKind {
    /// `palm_detection_full` + `hand_landmark_full`.
    Full,
    /// `palm_detection_lite` + `hand_landmark_lite`.
    Lite,
}

/// Inference backend choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendKind {
    /// Pure-Rust tract (always available).
    Tract,
}

/// Opens the hands graph: loads and verifies the models from `dir`, builds the backends.
pub fn open(
    dir: &Path,
    kind: ModelKind,
    backend: BackendKind,
    options: tracker::Options,
) -> Result<tracker::HandTracker, HandsError> {
    let (palm, lm) = match kind {
        ModelKind::Full => ("palm_detection_full.tflite", "hand_landmark_full.tflite"),
        ModelKind::Lite => ("palm_detection_lite.tflite", "hand_landmark_lite.tflite"),
    };
    let palm_bytes = models::load(dir, palm)?;
    let lm_bytes = models::load(dir, lm)?;
    let (p, l): (Box<dyn backend::Backend>, Box<dyn backend::Backend>) = match backend {
        BackendKind::Tract => (
            Box::new(backend::TractBackend::from_bytes(&palm_bytes)?),
            Box::new(backend::TractBackend::from_bytes(&lm_bytes)?),
        ),
    };
    Ok(tracker::HandTracker::new(palm::PalmDetector::new(p)?, landmark::HandLandmarker::new(l)?, options))
}
