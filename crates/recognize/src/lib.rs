//! Gesture recognition from hand landmarks: features, reference sets (file format, build, edit,
//! audit, augmentation), and a brute-force KNN classifier with a calibrated rejection gate. Scoring
//! and the evaluation protocols live in `diversign-eval`.

pub mod audit;
pub mod augment;
pub mod calibration;
pub mod classifier;
pub mod enroll;
pub mod features;
pub mod knn;
pub mod landmarks;
pub mod quality;
pub mod refset;
pub mod select;

pub use augment::{Augmentation, ClassAugment};
pub use classifier::{Classifier, Decision, Gate, Outcome, Prediction};
pub use landmarks::{read_samples, Hand, Observation, Sample};
pub use quality::{HandQuality, Poor, QualityGate};
pub use refset::{CalibrateBy, Calibration, ClassSpec, RefSet};

/// Errors of the recognizer; every variant names the file and, where it can, the line.
#[derive(Debug, thiserror::Error)]
pub enum RecognizeError {
    /// A file could not be read, or a line of it is wrong.
    #[error(transparent)]
    File(#[from] diversign_core::text::FileError),
    /// The input is inconsistent (the message says where).
    #[error("{0}")]
    Invalid(String),
}

impl RecognizeError {
    pub(crate) fn line(file: &str, line: usize, msg: impl Into<String>) -> Self {
        RecognizeError::File(diversign_core::text::FileError::line(file, line, msg))
    }

    /// Reading `file` as text failed: an I/O error, or bytes that are not UTF-8 on a line.
    pub(crate) fn text(file: &str, e: diversign_core::text::TextError) -> Self {
        RecognizeError::File(diversign_core::text::FileError::text(file, e))
    }
}
