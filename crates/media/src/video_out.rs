//! Frames out through GStreamer (feature `video`): an annotated video file (`.mp4` H.264, written
//! out when the run ends; `.mkv` H.264 in Matroska, readable up to the cut if the run is killed;
//! `.webm` VP8; `.avi` MJPEG) or a live window (`--show`, any sink element, `autovideosink` by default). Frames are
//! pushed with their source timestamps; every frame is fitted into the first frame's size (even
//! width and height, as encoders want). A window that cannot keep up drops frames instead of
//! holding up the pipeline; a file applies back-pressure so that no frame is lost.

use crate::frame::MediaError;
use crate::video::bus_error;
use crate::VIDEO_EXTENSIONS;
use diversign_core::image::RgbImage;
use diversign_core::Timestamp;
use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;
use std::path::Path;

/// A GStreamer pipeline fed frame by frame from an appsrc.
pub struct VideoWriter {
    name: String,
    pipeline: gst::Pipeline,
    src: gst_app::AppSrc,
    /// Set by the first frame: its time (time 0 of the output, µs) and the output size (the
    /// first frame's, rounded up to even).
    first: Option<(i64, u32, u32)>,
    last_pts: Option<u64>,
    finished: bool,
}

impl VideoWriter {
    /// A writer of the video file `path`; the container and codec follow the extension.
    pub fn file(path: &Path) -> Result<VideoWriter, MediaError> {
        let name = path.display().to_string();
        let bad = |msg: String| MediaError::Source { source_name: name.clone(), msg };
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let enc = match ext.as_str() {
            "mp4" => "x264enc speed-preset=veryfast tune=zerolatency bitrate=4000 ! video/x-h264,profile=high ! mp4mux",
            "mkv" => "x264enc speed-preset=veryfast tune=zerolatency bitrate=4000 ! matroskamux",
            "webm" => "vp8enc deadline=1 target-bitrate=4000000 ! webmmux",
            "avi" => "jpegenc quality=90 ! avimux",
            _ => return Err(bad(format!("unknown video extension (expected {})", VIDEO_EXTENSIONS.join(", ")))),
        };
        // GStreamer's parser takes the location as a quoted string.
        let loc = name.replace('\\', "\\\\").replace('"', "\\\"");
        let tail = format!(
            "videoconvert ! videorate ! video/x-raw,format=I420,framerate=30/1 ! {enc} ! filesink location=\"{loc}\""
        );
        Self::open(name.clone(), &tail, true)
    }

    /// A live window through `sink` (a sink element with its properties, e.g. `autovideosink`).
    pub fn display(sink: &str) -> Result<VideoWriter, MediaError> {
        let tail = format!("queue leaky=downstream max-size-buffers=2 ! videoconvert ! {sink} sync=false");
        Self::open(format!("--show {sink}"), &tail, false)
    }

    fn open(name: String, tail: &str, file: bool) -> Result<VideoWriter, MediaError> {
        let bad = |msg: String| MediaError::Source { source_name: name.clone(), msg };
        gst::init().map_err(|e| bad(format!("GStreamer: {e}")))?;
        // A file blocks the producer when its queue is full (no frame lost); a window does not.
        let desc = format!("appsrc name=src format=time block={file} max-bytes=67108864 ! {tail}");
        let pipeline = gst::parse::launch(&desc)
            .map_err(|e| bad(format!("pipeline {desc:?}: {e}")))?
            .downcast::<gst::Pipeline>()
            .map_err(|_| bad("not a pipeline".into()))?;
        let src = pipeline
            .by_name("src")
            .and_then(|e| e.downcast::<gst_app::AppSrc>().ok())
            .ok_or_else(|| bad("no appsrc".into()))?;
        if pipeline.set_state(gst::State::Playing).is_err() {
            let why = bus_error(&pipeline).unwrap_or_else(|| "cannot start the pipeline".into());
            let _ = pipeline.set_state(gst::State::Null);
            return Err(bad(why));
        }
        Ok(VideoWriter { name, pipeline, src, first: None, last_pts: None, finished: false })
    }

    /// Sends one frame shown at `t` (source time; the first frame is time 0 of the output).
    pub fn push(&mut self, img: &RgbImage, t: Timestamp) -> Result<(), MediaError> {
        let bad = |msg: String| MediaError::Source { source_name: self.name.clone(), msg };
        if let Some(e) = bus_error(&self.pipeline) {
            return Err(bad(e));
        }
        let src = &self.src;
        let (first, w, h) = *self.first.get_or_insert_with(|| {
            let (w, h) = ((img.width + 1) & !1, (img.height + 1) & !1);
            let caps = gst::Caps::builder("video/x-raw")
                .field("format", "RGB")
                .field("width", w as i32)
                .field("height", h as i32)
                .field("framerate", gst::Fraction::new(0, 1))
                .build();
            src.set_caps(Some(&caps));
            (t.0, w, h)
        });
        let mut pts = ((t.0 - first).max(0) as u64) * 1000;
        // Timestamps must increase; a repeated or earlier time is nudged one microsecond on.
        if let Some(last) = self.last_pts {
            pts = pts.max(last + 1000);
        }
        self.last_pts = Some(pts);
        let mut buf = gst::Buffer::from_mut_slice(fit(img, w, h));
        if let Some(b) = buf.get_mut() {
            b.set_pts(gst::ClockTime::from_nseconds(pts));
        }
        self.src.push_buffer(buf).map_err(|e| bad(format!("writing a frame: {e:?}")))?;
        Ok(())
    }

    /// Ends the stream and waits until the file is complete (or the window closed).
    pub fn finish(mut self) -> Result<(), MediaError> {
        self.close()
    }

    fn close(&mut self) -> Result<(), MediaError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let _ = self.src.end_of_stream();
        let mut result = Ok(());
        if let Some(bus) = self.pipeline.bus() {
            let until = gst::ClockTime::from_seconds(30);
            if let Some(m) = bus.timed_pop_filtered(until, &[gst::MessageType::Eos, gst::MessageType::Error])
            {
                if let gst::MessageView::Error(e) = m.view() {
                    result = Err(MediaError::Source {
                        source_name: self.name.clone(),
                        msg: e.error().to_string(),
                    });
                }
            }
        }
        let _ = self.pipeline.set_state(gst::State::Null);
        result
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// `img` as `w × h` RGB rows padded to 4 bytes (GStreamer's RGB stride): copied when the size
/// matches, otherwise scaled (nearest) to fit and centred on black.
fn fit(img: &RgbImage, w: u32, h: u32) -> Vec<u8> {
    let stride = ((w * 3 + 3) & !3) as usize;
    let mut out = vec![0u8; stride * h as usize];
    let s = (w as f32 / img.width.max(1) as f32).min(h as f32 / img.height.max(1) as f32);
    let (dw, dh) = ((img.width as f32 * s).round() as u32, (img.height as f32 * s).round() as u32);
    let (ox, oy) = ((w - dw.min(w)) / 2, (h - dh.min(h)) / 2);
    for y in 0..dh.min(h) {
        let sy = (((y as f32 + 0.5) / s) as u32).min(img.height - 1);
        let row = &mut out[(oy + y) as usize * stride..];
        for x in 0..dw.min(w) {
            let sx = (((x as f32 + 0.5) / s) as u32).min(img.width - 1);
            let i = (sy * img.width + sx) as usize * 3;
            let o = (ox + x) as usize * 3;
            row[o..o + 3].copy_from_slice(&img.data[i..i + 3]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_fitted_and_padded() {
        let img = RgbImage::new(3, 2, (0..18).collect()).unwrap();
        // Same height, one column wider: rows padded to 12 bytes, pixels copied unchanged.
        let out = fit(&img, 4, 2);
        assert_eq!(out.len(), 12 * 2);
        assert_eq!(&out[..9], &(0..9).collect::<Vec<u8>>()[..]);
        assert_eq!(&out[12..21], &(9..18).collect::<Vec<u8>>()[..]);
        let twice = RgbImage::new(2, 1, vec![10, 20, 30, 40, 50, 60]).unwrap();
        let out = fit(&twice, 4, 2);
        // Scaled ×2 to 4 × 2: each source pixel twice across, both rows.
        assert_eq!(&out[..12], &[10, 20, 30, 10, 20, 30, 40, 50, 60, 40, 50, 60]);
        assert_eq!(&out[12..24], &out[..12]);
        assert!(crate::is_video_path(Path::new("a/out.MP4")) && !crate::is_video_path(Path::new("a/frames")));
    }
}
