//! Frames in, recordings out: frame sources behind one trait (image files, a folder of frames, a
//! playlist of stills with durations) with timestamps from the source, and session recording
//! (append + flush per record, so a killed run leaves valid files up to its last line), and
//! annotated frames (landmarks, box, label, logic state drawn on the frame).
//!
//! Video files, V4L2 cameras and RTP streams go through GStreamer behind the `video` feature;
//! without it, asking for them is a clear error.

pub mod annotate;
pub mod record;
pub mod source;
#[cfg(feature = "video")]
pub mod video;

pub use record::Recorder;
pub use source::{is_video, open_source, open_source_with, Frame, FrameSource, MediaError};
