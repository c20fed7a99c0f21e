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
pub mod refset;

pub use augment::{Augmentation, ClassAugment};
pub use classifier::{Classifier, Decision, Gate, Outcome, Prediction};
pub use landmarks::{read_samples, Hand, Observation, Sample};
pub use refset::{CalibrateBy, Calibration, ClassSpec, RefSet};

/// Errors of the recognizer; every variant names the file and, where it can, the line.
#[derive(Debug, thiserror::Error)]
pub enum RecognizeError {
    /// A file could not be read or written.
    #[error("{file}: {err}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error (not a `source`: its text is already in the message).
        err: std::io::Error,
    },
    /// A line of an input file is wrong.
    #[error("{file}:{line}: {msg}")]
    Line {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// The input is inconsistent (the message says where).
    #[error("{0}")]
    Invalid(String),
}

impl RecognizeError {
    pub(crate) fn line(file: &str, line: usize, msg: impl Into<String>) -> Self {
        RecognizeError::Line { file: file.to_string(), line, msg: msg.into() }
    }

    /// Reading `file` as text failed: an I/O error, or bytes that are not UTF-8 on a line.
    pub(crate) fn text(file: &str, e: diversign_core::text::TextError) -> Self {
        match e {
            diversign_core::text::TextError::Io(err) => RecognizeError::Io { file: file.to_string(), err },
            e => RecognizeError::line(file, e.line().unwrap_or(0), e.to_string()),
        }
    }
}
