//! Frames in, recordings out: frame sources behind one trait (image files, a folder of frames, a
//! playlist of stills with durations) with timestamps from the source, and session recording
//! (append + flush per record, so a killed run leaves valid files up to its last line), and
//! annotated frames (landmarks, box, label, logic state drawn on the frame).
//!
//! Video files, V4L2 cameras and RTP streams need GStreamer, which this build does not include
//! yet; asking for them is a clear error.

pub mod annotate;
pub mod record;
pub mod source;

pub use record::Recorder;
pub use source::{open_source, Frame, FrameSource, MediaError};
