//! The annotator: an [`Observer`] that draws each frame's landmarks, hand box, label, nearest
//! class and distance, the logic's state with its countdowns, and the last command, and writes
//! the frames into a folder of JPEGs (`DIR/<milliseconds>.jpg`) and/or GStreamer writers (a video
//! file, a live window; feature `video`). The console reuses [`overlay_lines`] and [`draw`].

use crate::{EndEvent, FrameEvent, Observer, PipelineError};
use diversign_core::image::RgbImage;
use diversign_media::annotate;
use std::path::PathBuf;

/// File name of the annotated frame at `t` seconds (milliseconds, zero-padded so names sort by time).
pub fn annotated_file(t: f64) -> String {
    format!("{:08}.jpg", (t * 1e3).round() as i64)
}

/// The text drawn on an annotated frame.
pub fn overlay_lines(f: &FrameEvent) -> Vec<String> {
    let t = f.t.secs();
    let mut v = vec![format!("T {t:.2} S  {}", f.label_name)];
    if f.enhanced {
        v[0].push_str("  WATER-CONDITIONED");
    }
    if f.person.is_some() {
        v[0].push_str("  DIVER IN VIEW, NO HAND");
    }
    if let (Some(d), Some(c)) = (f.prediction.decision, f.candidate) {
        v[0].push_str(&format!("  NEAREST {c} D={:.3} VOTES {}", d.distance, d.margin));
    }
    let st = &f.state;
    let mut st_line = format!("STATE {}", st.phase);
    if st.holding {
        st_line.push_str(" HOLDING");
    }
    if let Some(g) = st.confirming {
        st_line.push_str(&format!(" CONFIRMING {g}"));
    }
    if let Some(dl) = st.auth_deadline {
        st_line.push_str(&format!(" AUTH {:.1} S LEFT", (dl - t).max(0.0)));
    }
    if let Some(tu) = st.tracking_until {
        st_line.push_str(&format!(" TRACK {:.1} S LEFT", (tu - t).max(0.0)));
    }
    if f.paused {
        st_line.push_str(" PAUSED");
    }
    v.push(st_line);
    v.push(match f.last_command {
        Some((tc, c)) => format!("LAST {c} AT {:.2} S", tc.secs()),
        None => "LAST -".into(),
    });
    v
}

/// The frame of `f` as perception saw it (conditioned for water, when it was and the observer
/// asked for the picture: [`crate::Observer::wants_picture`]; the frame as it came otherwise),
/// shrunk to at most `width` pixels wide and annotated (`None` without image).
pub fn draw(f: &FrameEvent, width: u32) -> Option<RgbImage> {
    let img = f.seen.or(f.image)?;
    let hands: Vec<[[f32; 3]; 21]> = f.hands.iter().map(|h| h.landmarks).collect();
    // Shrink first so lines and text are drawn at the output's resolution; boxes are in the
    // frame's pixels.
    let small = annotate::fit(img, f.size.0, width);
    let k = small.width as f32 / f.size.0.max(1) as f32;
    let bbox = f.prediction.bbox.map(|b| b.map(|v| v * k));
    let lines = overlay_lines(f);
    Some(annotate::annotate(&small, &annotate::Annotation { hands: &hands, bbox, lines: &lines }))
}

/// Writes annotated frames into a folder and/or GStreamer writers.
pub struct Annotator {
    dir: Option<PathBuf>,
    width: u32,
    #[cfg(feature = "video")]
    videos: Vec<diversign_media::video_out::VideoWriter>,
}

impl Annotator {
    /// Annotated frames at most `width` wide into `dir` (an existing, empty folder).
    pub fn new(dir: Option<PathBuf>, width: u32) -> Annotator {
        Annotator {
            dir,
            width,
            #[cfg(feature = "video")]
            videos: Vec::new(),
        }
    }

    /// What `run --annotate PATH --show SINK` asks for: a video file when `path` ends in a video
    /// extension (feature `video`), otherwise a folder of JPEGs (created; an existing one must be
    /// empty unless `force`); and a live window on the GStreamer sink `show` (feature `video`).
    pub fn for_outputs(
        path: Option<&std::path::Path>,
        width: u32,
        show: Option<&str>,
        force: bool,
    ) -> Result<Annotator, PipelineError> {
        let out = |e: diversign_core::files::OutputError| PipelineError::Output(e.to_string());
        let video_file = path.filter(|p| diversign_media::is_video_path(p));
        #[cfg(not(feature = "video"))]
        {
            if let Some(p) = video_file {
                return Err(PipelineError::Output(format!(
                    "--annotate {}: writing video needs GStreamer: build with `--features video` (or give a folder)",
                    p.display()
                )));
            }
            if show.is_some() {
                return Err(PipelineError::Output(
                    "--show needs GStreamer: build with `--features video`".into(),
                ));
            }
        }
        let dir = match path {
            Some(d) if video_file.is_none() => {
                diversign_core::files::out_dir(d, force).map_err(out)?;
                Some(d.to_path_buf())
            }
            _ => None,
        };
        if let Some(p) = video_file {
            diversign_core::files::check_new(p, force).map_err(out)?;
        }
        #[allow(unused_mut)]
        let mut ann = Annotator::new(dir, width);
        #[cfg(feature = "video")]
        {
            use diversign_media::video_out::VideoWriter;
            if let Some(p) = video_file {
                ann = ann.with_video(VideoWriter::file(p)?);
            }
            if let Some(s) = show {
                ann = ann.with_video(VideoWriter::display(s)?);
            }
        }
        Ok(ann)
    }

    /// Also into a GStreamer writer (a video file or a window).
    #[cfg(feature = "video")]
    pub fn with_video(mut self, v: diversign_media::video_out::VideoWriter) -> Annotator {
        self.videos.push(v);
        self
    }

    /// Whether anything is written.
    pub fn wanted(&self) -> bool {
        #[cfg(feature = "video")]
        if !self.videos.is_empty() {
            return true;
        }
        self.dir.is_some()
    }
}

impl Observer for Annotator {
    fn wants_picture(&self) -> bool {
        self.wanted()
    }

    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        if !self.wanted() {
            return Ok(());
        }
        let Some(img) = draw(f, self.width) else { return Ok(()) };
        if let Some(d) = &self.dir {
            annotate::write_jpeg(&img, &d.join(annotated_file(f.t.secs())))
                .map_err(|e| PipelineError::Output(e.to_string()))?;
        }
        #[cfg(feature = "video")]
        for v in &mut self.videos {
            v.push(&img, f.t)?;
        }
        Ok(())
    }

    fn end(&mut self, _e: &EndEvent) -> Result<(), PipelineError> {
        // Completes the video file (a window just closes).
        #[cfg(feature = "video")]
        for v in std::mem::take(&mut self.videos) {
            v.finish()?;
        }
        Ok(())
    }
}
