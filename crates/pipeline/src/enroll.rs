//! Guided enrollment as a library: for each gesture the diver is asked to show it, a steady hand
//! (or two, for a two-hand gesture) is waited for, a few seconds are captured and checked
//! (`diversign_recognize::enroll` refuses bad captures and says why), and refused captures are
//! tried again. A script of `START END GESTURE` lines (seconds on the source's clock) replaces
//! the prompts for recorded clips. The frames come from a source through perception, or from
//! hands already found; the prompts go to the log and, when one is open, to a window.

use diversign_core::Vocabulary;
use diversign_hands::image::RgbImage;
use diversign_hands::landmark::HandLandmarks;
use diversign_hands::tracker::HandTracker;
use diversign_recognize::enroll::{check_capture, ScriptLine, Steadiness};
use diversign_recognize::{ClassSpec, Hand, Observation, RefSet, Sample};

/// Why an enrollment could not go on.
#[derive(Debug, thiserror::Error)]
pub enum EnrollError {
    /// Perception.
    #[error(transparent)]
    Hands(#[from] diversign_hands::HandsError),
    /// The window.
    #[error(transparent)]
    Media(#[from] diversign_media::MediaError),
    /// Building the personal set.
    #[error(transparent)]
    Recognize(#[from] diversign_recognize::RecognizeError),
    /// The source ended before a gesture was captured.
    #[error("{0}")]
    Ended(String),
    /// The plan or its input cannot be (the message names the flag or the file).
    #[error("{0}")]
    Plan(String),
    /// Nothing was captured.
    #[error("nothing was captured{0}")]
    Nothing(String),
}

/// One frame of the enrollment feed.
pub struct FeedFrame {
    /// Seconds on the source's clock.
    pub t: f64,
    /// The hands found.
    pub obs: Observation,
    /// The image, when the frames come from a source.
    pub image: Option<RgbImage>,
}

/// Where frames come from: a live or recorded source through perception, or hands already found.
pub enum Feed {
    /// A source through the water conditioning and the hands graph.
    Source {
        /// The frames.
        source: Box<dyn diversign_media::FrameSource>,
        /// The hands graph (video mode).
        tracker: Box<HandTracker>,
        /// The water conditioning in front of the tracker.
        cond: Box<diversign_enhance::Conditioner>,
        /// The last frame's hands.
        hands: Vec<HandLandmarks>,
    },
    /// Rows of landmarks, one per frame at `fps`.
    Landmarks {
        /// The rows left.
        rows: std::vec::IntoIter<Sample>,
        /// Their frame rate.
        fps: f64,
        /// Rows given so far.
        i: usize,
    },
}

impl Feed {
    /// Frames of `source` through the water conditioning (`enhance`) and `tracker` (video mode).
    pub fn source(
        source: Box<dyn diversign_media::FrameSource>,
        tracker: HandTracker,
        enhance: diversign_enhance::Mode,
    ) -> Feed {
        let mut cond = diversign_enhance::Conditioner::new(enhance);
        cond.set_stream(true);
        Feed::Source { source, tracker: Box::new(tracker), cond: Box::new(cond), hands: Vec::new() }
    }

    /// The rows of a landmark file (CSV or hands JSONL), one frame each at `fps`; none is an error.
    pub fn landmarks(path: &std::path::Path, fps: f64) -> Result<Feed, EnrollError> {
        let rows = diversign_recognize::read_samples(path)?;
        if rows.is_empty() {
            return Err(EnrollError::Plan(format!("{}: no rows", path.display())));
        }
        Ok(Feed::Landmarks { rows: rows.into_iter(), fps, i: 0 })
    }

    /// The next frame with its hands; `None` when the feed ends.
    pub fn next_frame(&mut self) -> Result<Option<FeedFrame>, EnrollError> {
        match self {
            Feed::Source { source, tracker, cond, hands } => {
                let Some(frame) = source.next_frame() else { return Ok(None) };
                let t = frame.t.secs();
                let Some(img) = frame.image else {
                    tracker.reset();
                    cond.reset();
                    let obs = Observation { width: 1, height: 1, hands: vec![] };
                    return Ok(Some(FeedFrame { t, obs, image: None }));
                };
                crate::see(cond, &mut **tracker, &img, hands)?;
                let obs = Observation {
                    width: img.width,
                    height: img.height,
                    hands: hands.iter().map(|h| Hand { points: h.landmarks }).collect(),
                };
                Ok(Some(FeedFrame { t, obs, image: Some(img) }))
            }
            Feed::Landmarks { rows, fps, i } => {
                let Some(s) = rows.next() else { return Ok(None) };
                let t = *i as f64 / *fps;
                *i += 1;
                Ok(Some(FeedFrame { t, obs: s.obs, image: None }))
            }
        }
    }
}

/// The window showing the prompts over the frames (feature `video`; without it none opens).
pub struct Window {
    #[cfg(feature = "video")]
    w: Option<diversign_media::video_out::VideoWriter>,
}

impl Window {
    /// No window.
    pub fn none() -> Window {
        Window {
            #[cfg(feature = "video")]
            w: None,
        }
    }

    /// A window on the GStreamer sink `sink` (feature `video`).
    #[cfg(feature = "video")]
    pub fn open(sink: &str) -> Result<Window, EnrollError> {
        Ok(Window { w: Some(diversign_media::video_out::VideoWriter::display(sink)?) })
    }

    /// Shows `lines` over the frame `f`, when there is a window and the frame has an image.
    fn show(&mut self, f: &FeedFrame, lines: &[String]) -> Result<(), EnrollError> {
        #[cfg(feature = "video")]
        if let (Some(w), Some(img)) = (&mut self.w, &f.image) {
            use diversign_media::annotate;
            let small = annotate::shrink(img, 960);
            let pts: Vec<[[f32; 3]; 21]> = f.obs.hands.iter().map(|h| h.points).collect();
            let ann = annotate::annotate(&small, &annotate::Annotation { hands: &pts, bbox: None, lines });
            w.push(&ann, diversign_core::Timestamp((f.t * 1e6) as i64))?;
        }
        #[cfg(not(feature = "video"))]
        let _ = (&f.image, lines);
        Ok(())
    }
}

/// The gestures to enroll: `given` (default: every gesture of `vocab`), each a gesture of it;
/// `name` (the person) non-empty, without commas or slashes.
pub fn check_plan(vocab: &Vocabulary, given: &[String], name: &str) -> Result<Vec<String>, EnrollError> {
    use diversign_core::text::quoted;
    if name.trim().is_empty() || name.contains([',', '/']) {
        return Err(EnrollError::Plan(format!(
            "--name {}: expected a non-empty name without commas or slashes",
            quoted(name)
        )));
    }
    let known: Vec<String> = vocab.gestures().iter().map(|g| g.name.clone()).collect();
    let gestures = if given.is_empty() { known.clone() } else { given.to_vec() };
    if let Some(g) = gestures.iter().find(|g| vocab.id(g).is_none()) {
        return Err(EnrollError::Plan(format!(
            "--gestures: {} is not a gesture of the vocabulary ({})",
            quoted(g),
            known.join(", ")
        )));
    }
    Ok(gestures)
}

/// What an enrollment asks for.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The enrolled person (the `session` of their rows).
    pub name: String,
    /// Gestures to enroll, in order.
    pub gestures: Vec<String>,
    /// Seconds captured per gesture.
    pub seconds: f64,
    /// Seconds of a steady hand before a capture starts.
    pub steady: f64,
    /// Tries per gesture before going on without it.
    pub attempts: usize,
    /// How the source is named in the rows' origin and in messages.
    pub source_name: String,
    /// Non-interactive: the script's file name and its lines.
    pub script: Option<(String, Vec<ScriptLine>)>,
    /// The source is live (a camera, a stream): a recorded one plays once, so guided
    /// enrollment's end of source points to `--script`.
    pub live: bool,
}

/// What an enrollment captured.
#[derive(Debug, Default)]
pub struct Enrolled {
    /// The captured rows.
    pub captured: Vec<Sample>,
    /// One line per capture kept.
    pub summary: Vec<String>,
    /// Gestures not captured, each with why.
    pub missing: Vec<(String, String)>,
}

impl Enrolled {
    /// The personal set: `base` plus the captures, rebuilt and recalibrated. Nothing captured is
    /// an error saying why.
    pub fn into_set(&self, base: &RefSet, vocab: &Vocabulary) -> Result<RefSet, EnrollError> {
        if self.captured.is_empty() {
            if self.missing.is_empty() {
                return Err(EnrollError::Nothing(" (no script line names one of --gestures)".into()));
            }
            // The gestures missing for one reason are named together, the reason once.
            let mut parts: Vec<(Vec<&str>, &str)> = Vec::new();
            for (g, w) in &self.missing {
                match parts.last_mut() {
                    Some((gs, last)) if *last == w.as_str() => gs.push(g),
                    _ => parts.push((vec![g.as_str()], w.as_str())),
                }
            }
            let why: Vec<String> = parts.iter().map(|(gs, w)| format!("{}: {w}", gs.join(", "))).collect();
            return Err(EnrollError::Nothing(format!(" ({})", why.join("; "))));
        }
        let spec = |g: &str| ClassSpec::of(vocab, g);
        Ok(base.with_added(self.captured.clone(), &spec)?)
    }
}

impl Enrolled {
    /// When gestures are missing: a line per missing gesture with why, and the error saying how
    /// to add them to `out` (the set written with the others) for `name`.
    pub fn incomplete(&self, out: &std::path::Path, name: &str) -> Option<(Vec<String>, String)> {
        if self.missing.is_empty() {
            return None;
        }
        let names: Vec<&str> = self.missing.iter().map(|(g, _)| g.as_str()).collect();
        let lines = self.missing.iter().map(|(g, why)| format!("missing: {g} — {why}")).collect();
        let out = out.display();
        let error = format!(
            "enrollment incomplete: {} not captured (the others are in {out}); add them with `diversign enroll --refset {out} --gestures {} --name {name} --out NEW.csv`",
            names.join(", "),
            names.join(",")
        );
        Some((lines, error))
    }
}

/// One enrollment: the plan, where frames come from, what has been captured so far.
pub struct Enrollment<'a> {
    plan: &'a Plan,
    vocab: &'a Vocabulary,
    base: &'a RefSet,
    feed: Feed,
    win: Window,
    log: &'a mut dyn FnMut(String),
    done: Enrolled,
}

impl<'a> Enrollment<'a> {
    /// An enrollment of `plan` against the `base` set, frames from `feed`, prompts to `log` and
    /// `win`.
    pub fn new(
        plan: &'a Plan,
        vocab: &'a Vocabulary,
        base: &'a RefSet,
        feed: Feed,
        win: Window,
        log: &'a mut dyn FnMut(String),
    ) -> Enrollment<'a> {
        Enrollment { plan, vocab, base, feed, win, log, done: Enrolled::default() }
    }

    /// Runs it to the end: the script's captures, or the prompts.
    pub fn run(mut self) -> Result<Enrolled, EnrollError> {
        match &self.plan.script {
            Some((file, lines)) => self.scripted(file, lines)?,
            None => self.guided()?,
        }
        Ok(self.done)
    }

    /// Hands needed by gesture `g` (a gesture of the vocabulary: the plan was checked).
    fn need(&self, g: &str) -> usize {
        self.vocab.id(g).map(|id| self.vocab.get(id).hands as usize).unwrap_or(1)
    }

    /// A captured frame as a reference row of the personal session.
    fn row(&self, g: &str, k: usize, t: f64, obs: Observation) -> Sample {
        Sample {
            label: Some(g.to_string()),
            group: format!("{}/{g}/{k}", self.plan.name),
            session: self.plan.name.clone(),
            pose: String::new(),
            obs,
            origin: format!("{}@{t:.3}s ({g} capture {k})", self.plan.source_name),
        }
    }

    /// The frames of one script line, `pending` holding the first frame past it.
    fn frames_of(
        &mut self,
        l: &ScriptLine,
        pending: &mut Option<FeedFrame>,
    ) -> Result<Vec<FeedFrame>, EnrollError> {
        let mut frames = Vec::new();
        loop {
            let f = match pending.take() {
                Some(f) => f,
                None => match self.feed.next_frame()? {
                    Some(f) => f,
                    None => break,
                },
            };
            if f.t < l.start {
                continue;
            }
            if f.t > l.end {
                *pending = Some(f);
                break;
            }
            frames.push(f);
        }
        Ok(frames)
    }

    /// The script: each line's frames are a capture, checked like a guided one.
    fn scripted(&mut self, file: &str, lines: &[ScriptLine]) -> Result<(), EnrollError> {
        let mut pending: Option<FeedFrame> = None;
        for (k, l) in lines.iter().enumerate() {
            if !self.plan.gestures.contains(&l.gesture) {
                continue;
            }
            let frames = self.frames_of(l, &mut pending)?;
            let need = self.need(&l.gesture);
            let good = match check_capture(self.vocab, &l.gesture, need, &observed(&frames), self.base) {
                Ok(good) => good,
                Err(why) => {
                    let why = format!(
                        "{file}:{}: the {} capture ({}–{} s) is refused: {why}",
                        l.line, l.gesture, l.start, l.end
                    );
                    (self.log)(why.clone());
                    // A later line may capture it after all.
                    let captured = self.done.captured.iter().any(|s| s.label.as_deref() == Some(&l.gesture));
                    if !captured {
                        self.done.missing.retain(|(g, _)| g != &l.gesture);
                        self.done.missing.push((l.gesture.clone(), why));
                    }
                    continue;
                }
            };
            self.done.missing.retain(|(g, _)| g != &l.gesture);
            self.done.summary.push(format!("{}: {} frames ({}–{} s)", l.gesture, good.len(), l.start, l.end));
            let rows: Vec<Sample> =
                good.into_iter().map(|(t, obs)| self.row(&l.gesture, k, t, obs)).collect();
            self.done.captured.extend(rows);
        }
        Ok(())
    }

    /// Prompted: for each gesture, wait for a steady hand, capture, check; retry when refused.
    fn guided(&mut self) -> Result<(), EnrollError> {
        let gestures = self.plan.gestures.clone();
        for (gi, g) in gestures.iter().enumerate() {
            let need = self.need(g);
            let shape = self.vocab.id(g).map(|id| self.vocab.get(id).shape.clone()).unwrap_or_default();
            let prompt = format!(
                "[{}/{}] {g} — {shape}: show it with {need} hand{} and hold it steady",
                gi + 1,
                gestures.len(),
                if need == 1 { "" } else { "s" }
            );
            if let Some(why) = self.gesture(gi, g, need, &prompt)? {
                // The source ended (or the window failed): what was captured is kept; this
                // gesture and the ones after it are missing.
                for rest in &gestures[gi..] {
                    self.done.missing.push((rest.clone(), why.clone()));
                }
                return Ok(());
            }
        }
        Ok(())
    }

    /// The tries of one gesture: until a capture is kept or the attempts run out; `Some(why)`
    /// when waiting for a steady hand failed (the source ended) and enrollment cannot go on.
    fn gesture(
        &mut self,
        gi: usize,
        g: &str,
        need: usize,
        prompt: &str,
    ) -> Result<Option<String>, EnrollError> {
        for attempt in 1..=self.plan.attempts.max(1) {
            (self.log)(prompt.to_string());
            match self.wait_steady(prompt, g, need) {
                Ok(()) => {}
                // A recorded source will not come back: its gestures are found by their times
                // (--script), not by waiting.
                Err(EnrollError::Ended(why)) if !self.plan.live => {
                    return Ok(Some(format!(
                        "{why}; a recorded source plays once, and guided enrollment waits for each \
                         gesture in turn: enroll from a recording with --script FILE (lines \
                         `START END GESTURE`, seconds on the source's clock)"
                    )))
                }
                Err(e) => return Ok(Some(e.to_string())),
            }
            (self.log)(format!("  capturing {} s…", self.plan.seconds));
            let frames = self.capture(prompt)?;
            let why = match check_capture(self.vocab, g, need, &observed(&frames), self.base) {
                Ok(good) => {
                    (self.log)(format!("  {g}: {} frames captured", good.len()));
                    self.done.summary.push(format!("{g}: {} frames (attempt {attempt})", good.len()));
                    let rows: Vec<Sample> =
                        good.into_iter().map(|(t, obs)| self.row(g, gi * 100 + attempt, t, obs)).collect();
                    self.done.captured.extend(rows);
                    return Ok(None);
                }
                Err(why) => why,
            };
            (self.log)(format!("  refused: {why}"));
            if let Some(f) = frames.last() {
                self.win.show(f, &[prompt.to_string(), format!("REFUSED: {why}")])?;
            }
            if attempt >= self.plan.attempts {
                let why = format!("{attempt} capture(s) refused, the last because {why}");
                (self.log)(format!("  {g}: {why}; going on without it"));
                self.done.missing.push((g.to_string(), why));
            }
        }
        Ok(None)
    }

    /// Waits for `steady` seconds of `need` hands barely moving.
    fn wait_steady(&mut self, prompt: &str, g: &str, need: usize) -> Result<(), EnrollError> {
        let mut steady = Steadiness::default();
        let (mut seen, mut with_hands) = (0usize, 0usize);
        loop {
            let Some(f) = self.feed.next_frame()? else {
                let what = if with_hands == 0 {
                    format!("no hand in any of its {seen} frames")
                } else {
                    format!(
                        "{with_hands} of {seen} frames had hands, never {need} held steady for {} s",
                        self.plan.steady
                    )
                };
                return Err(EnrollError::Ended(format!(
                    "{}: the source ended before {g} was captured ({what})",
                    self.plan.source_name
                )));
            };
            seen += 1;
            with_hands += !f.obs.hands.is_empty() as usize;
            let held = steady.push(f.t, &f.obs, need);
            let status = match held {
                Some(s) => format!("STEADY {s:.1} S"),
                None => format!("WAITING FOR {need} STEADY HAND{}", if need == 1 { "" } else { "S" }),
            };
            self.win.show(&f, &[prompt.to_string(), status])?;
            if held.is_some_and(|s| s >= self.plan.steady) {
                return Ok(());
            }
        }
    }

    /// The next `seconds` of frames.
    fn capture(&mut self, prompt: &str) -> Result<Vec<FeedFrame>, EnrollError> {
        let seconds = self.plan.seconds;
        let mut frames: Vec<FeedFrame> = Vec::new();
        let mut t0 = None;
        while let Some(f) = self.feed.next_frame()? {
            let start = *t0.get_or_insert(f.t);
            let done = f.t - start >= seconds;
            let status = format!("CAPTURING {:.1} / {seconds:.1} S", f.t - start);
            self.win.show(&f, &[prompt.to_string(), status])?;
            frames.push(f);
            if done {
                break;
            }
        }
        Ok(frames)
    }
}

/// A capture's frames as the checks take them.
fn observed(frames: &[FeedFrame]) -> Vec<(f64, &Observation)> {
    frames.iter().map(|f| (f.t, &f.obs)).collect()
}
