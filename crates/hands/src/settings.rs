//! The hands graph as a user configures it (models, backend, thresholds, threads, re-detection,
//! thread pinning) and opening it: one place for what `hands`, `run`, `enroll`, `bench` and the
//! underwater evaluation all ask for.

use crate::tracker::{HandTracker, Options};
use crate::{models, BackendKind, HandsError, ModelKind, Precision};
use std::path::PathBuf;

/// When the inference threads are pinned to CPUs of their own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Pin {
    /// Pinned when frames arrive paced.
    #[default]
    Auto,
    /// Always pinned.
    On,
    /// Never pinned.
    Off,
}

/// CPU threads per model by default: the CPUs available, at most 4; one CPU fewer when a video
/// is decoded in software beside the models on a machine with 3 or more (docs/performance.md,
/// "Decoding": the models' threads split each operator evenly, so one waiting for the decoder's
/// CPU holds the others up).
pub fn default_threads(software_decoder_beside: bool) -> usize {
    let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    threads_for(cpus, software_decoder_beside)
}

/// [`default_threads`] on a machine with `cpus` CPUs.
pub fn threads_for(cpus: usize, software_decoder_beside: bool) -> usize {
    let left = if software_decoder_beside && cpus >= 3 { cpus - 1 } else { cpus };
    left.clamp(1, 4)
}

/// Everything that opens a hands graph. With the `clap` feature these are the binary's
/// perception flags, and the field docs their help.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct PerceptionSettings {
    /// Most hands to find (MediaPipe max_num_hands), 1–16.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 2, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u16).range(1..=16), usize::from)))]
    pub max_hands: usize,
    /// The models (MediaPipe's model_complexity).
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = ModelKind::Full))]
    pub model: ModelKind,
    /// Inference backend.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = BackendKind::Auto))]
    pub backend: BackendKind,
    /// Palm score threshold (min_detection_confidence).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.5))]
    pub min_detection_confidence: f32,
    /// Hand presence threshold (min_tracking_confidence).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.5))]
    pub min_tracking_confidence: f32,
    /// Model cache.
    #[cfg_attr(feature = "clap", arg(long))]
    pub models: Option<PathBuf>,
    /// CPU threads per model (LiteRT and XNNPACK backends). Default: the CPUs available, at most
    /// 4, one fewer on 3 or more CPUs while a video is decoded in software beside the models.
    #[cfg_attr(feature = "clap", arg(long))]
    pub threads: Option<usize>,
    /// Whether a video source is decoded in software beside the models (set by the caller from
    /// the source; the default thread count leaves that decoder a CPU).
    #[cfg_attr(feature = "clap", arg(skip))]
    pub software_decoder_beside: bool,
    /// Video mode: look for missing hands every N frames (1 = every frame, MediaPipe's behaviour;
    /// the default for `hands` and `bench`). `run` defaults to 5 with the --detect-on trigger: on
    /// the real-clip sessions nothing is missed or delayed up to 10 (docs/evaluation/redetection.md).
    #[cfg_attr(feature = "clap", arg(long))]
    pub redetect_every: Option<u32>,
    /// Run two hands' landmark models side by side (two extra single-threaded models).
    #[cfg_attr(feature = "clap", arg(long))]
    pub parallel_hands: bool,
    /// Pin LiteRT's worker threads and the graph thread to separate CPUs: on, off, or auto — when
    /// frames arrive paced (a live source, `--pace`), where unpinned the scheduler stacks the
    /// threads on one CPU between frames and frames take twice as long (docs/performance.md, "Thread pinning");
    /// frames processed back to back gain nothing from it.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = Pin::Auto))]
    pub pin: Pin,
    /// The models' arithmetic: float (MediaPipe's models) or int8 (derived by diversign, LiteRT
    /// only; measured against MediaPipe in docs/performance.md, "8-bit models").
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = Precision::Float))]
    pub precision: Precision,
    /// The small-hand search: zoom levels of the windows palm detection also looks in while fewer
    /// hands than --max-hands are found (2 to 4, e.g. `2,3`: windows 1/2 and 1/3 of the frame's
    /// short side), or `off` for MediaPipe's graph exactly. Image mode runs every window; video
    /// mode one per palm pass, round robin (two with nothing in view: --search-idle-windows), and
    /// after a hand is lost the windows around where it was among them (docs/perception.md "Hands
    /// at a distance").
    #[cfg_attr(feature = "clap", arg(long, value_name = "ZOOMS|off", default_value = DEFAULT_SEARCH, value_parser = crate::search::Zooms::parse))]
    pub search: crate::search::Zooms,
    /// The small-hand search's palm score threshold in its windows.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = crate::search::MIN_SCORE))]
    pub search_min_score: f32,
    /// The hand presence a hand only the small-hand search found needs (the whole frame's hands
    /// need --min-tracking-confidence).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = crate::search::MIN_PRESENCE))]
    pub search_min_presence: f32,
    /// Image mode: search only the windows where the whole frame's palm pass saw an anchor score
    /// at least this (0: every window).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = crate::search::GUIDE))]
    pub search_guide: f32,
    /// Video mode: the small-hand search's windows a palm pass runs while no hand is tracked and
    /// the whole frame shows none (1 to 8; one window otherwise). The default, 2, keeps such a
    /// frame within the cost of a frame with a hand in image mode (docs/perception.md).
    #[cfg_attr(feature = "clap", arg(long, value_name = "N", default_value_t = crate::search::IDLE_WINDOWS, value_parser = clap::value_parser!(u32).range(1..=crate::search::MAX_IDLE_WINDOWS as i64)))]
    pub search_idle_windows: u32,
    /// With no hand found, look for a person (MediaPipe's pose detector) every N frames — image
    /// mode: on every image without a hand — to say "a diver is in view but no hand is found"
    /// (dark gloves, hands too small or hidden: docs/perception.md); 0: never. A frame with a hand
    /// costs nothing more.
    #[cfg_attr(feature = "clap", arg(long, value_name = "N", default_value_t = PERSON_EVERY, value_parser = clap::value_parser!(u32).range(0..=10_000)))]
    pub person_every: u32,
    /// Hands from the body (MediaPipe Holistic's way): while fewer hands than --max-hands are
    /// found on a palm pass, the person detector, the pose landmark model and a hand region from
    /// each wrist; those hands need --search-min-presence (docs/perception.md "Hands from the
    /// body"). LiteRT only.
    #[cfg_attr(feature = "clap", arg(long, value_name = "on|off", default_value = "off", action = clap::ArgAction::Set, value_parser = parse_on_off))]
    pub hands_from_body: bool,
}

/// `on` or `off`.
pub fn parse_on_off(s: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("{s:?}: expected on or off")),
    }
}

/// How often, in frames without a hand, the person detector runs by default (a third of a second
/// at 30 frames/s).
pub const PERSON_EVERY: u32 = 10;

/// Palm re-detection cadence, frames, of a run that issues commands (`run`, `demo`, `bench
/// latency`) unless `--redetect-every` says otherwise: with the pipeline's `detect_on` trigger
/// nothing is missed or delayed up to 10 on the real-clip sessions
/// (docs/evaluation/redetection.md). Image mode, `hands` and `bench hands` keep MediaPipe's 1.
pub const RUN_REDETECT_EVERY: u32 = 5;

/// The small-hand search's default zoom levels (docs/perception.md "Hands at a distance").
pub const DEFAULT_SEARCH: &str = "2,3";

impl Default for PerceptionSettings {
    /// The flags' defaults (the binary's tests check that the two agree).
    fn default() -> Self {
        PerceptionSettings {
            max_hands: 2,
            model: ModelKind::Full,
            backend: BackendKind::Auto,
            min_detection_confidence: 0.5,
            min_tracking_confidence: 0.5,
            models: None,
            threads: None,
            software_decoder_beside: false,
            redetect_every: None,
            parallel_hands: false,
            pin: Pin::Auto,
            precision: Precision::Float,
            search: crate::search::Zooms::parse(DEFAULT_SEARCH).unwrap_or(crate::search::Zooms::OFF),
            search_min_score: crate::search::MIN_SCORE,
            search_min_presence: crate::search::MIN_PRESENCE,
            search_guide: crate::search::GUIDE,
            search_idle_windows: crate::search::IDLE_WINDOWS,
            person_every: PERSON_EVERY,
            hands_from_body: false,
        }
    }
}

impl PerceptionSettings {
    /// These settings for a run that issues commands: palm re-detection every
    /// [`RUN_REDETECT_EVERY`] frames unless `--redetect-every` was given.
    pub fn for_commands(&self) -> PerceptionSettings {
        let mut p = self.clone();
        p.redetect_every.get_or_insert(RUN_REDETECT_EVERY);
        p
    }

    /// Threads per model: `--threads`, or the default for this machine and source.
    pub fn threads(&self) -> usize {
        self.threads.unwrap_or_else(|| default_threads(self.software_decoder_beside))
    }

    /// The model cache these settings read.
    pub fn models_dir(&self) -> PathBuf {
        self.models.clone().unwrap_or_else(models::default_dir)
    }

    /// Opens the graph in image mode (`static_mode`) or video mode, its threads pinned as
    /// [`Pin`] says; `paced`: whether frames will arrive paced (what `Auto` decides on). What the
    /// user should know (pinning refused, LiteRT not used) goes to `note`.
    pub fn open(
        &self,
        static_mode: bool,
        paced: bool,
        note: &mut dyn FnMut(String),
    ) -> Result<HandTracker, HandsError> {
        if self.max_hands == 0 {
            return Err(HandsError::Settings("--max-hands must be at least 1".into()));
        }
        if self.threads == Some(0) {
            return Err(HandsError::Settings("--threads 0: use at least 1 thread per model".into()));
        }
        if self.redetect_every == Some(0) {
            return Err(HandsError::Settings(
                "--redetect-every 0: use 1 (look for missing hands on every frame) or more".into(),
            ));
        }
        let most = crate::search::MAX_IDLE_WINDOWS;
        if !(1..=most).contains(&self.search_idle_windows) {
            return Err(HandsError::Settings(format!(
                "--search-idle-windows {}: must be 1 to {most}",
                self.search_idle_windows
            )));
        }
        for (flag, v) in [
            ("--min-detection-confidence", self.min_detection_confidence),
            ("--min-tracking-confidence", self.min_tracking_confidence),
            ("--search-min-score", self.search_min_score),
            ("--search-min-presence", self.search_min_presence),
            ("--search-guide", self.search_guide),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(HandsError::Settings(format!("{flag} {v}: must be in [0, 1]")));
            }
        }
        let options = Options {
            max_hands: self.max_hands,
            static_image_mode: static_mode,
            min_detection_confidence: self.min_detection_confidence,
            min_tracking_confidence: self.min_tracking_confidence,
            threads: self.threads(),
            redetect_every: self.redetect_every.unwrap_or(1),
            parallel_hands: self.parallel_hands,
            selection: Default::default(),
            precision: self.precision,
            search: self.search,
            search_min_score: self.search_min_score,
            search_min_presence: self.search_min_presence,
            search_guide: self.search_guide,
            search_idle_windows: self.search_idle_windows,
            person_every: self.person_every,
            body_hands: self.hands_from_body,
        };
        if self.threads.is_none() && self.threads() < default_threads(false) {
            note(format!(
                "threads: {} per model (one CPU left to the software video decoder)",
                self.threads()
            ));
        }
        let mut tracker = crate::open(&self.models_dir(), self.model, self.backend, options)?;
        let pin = match self.pin {
            Pin::On => true,
            Pin::Off => false,
            Pin::Auto => paced,
        };
        if pin {
            if let Err(e) = tracker.pin_threads() {
                note(format!("warning: {e}; the inference threads are left to the scheduler"));
            }
        }
        if let Some(why) = &tracker.backend_note {
            // Where LiteRT has no build (arm/v7), fetching cannot help: say only what runs.
            let hint =
                if models::litert_target().is_some() { "; `diversign models fetch` gets LiteRT" } else { "" };
            note(format!("backend auto: {why}; using tract (3–4× LiteRT's time{hint})"));
        }
        if let Some(why) = &tracker.person_note {
            note(format!("warning: {why}: a diver in view without a hand found will not be reported"));
        }
        if self.precision == Precision::Int8 && tracker.backend_name() != "litert" {
            note(format!("--precision int8 needs LiteRT: {} runs the float models", tracker.backend_name()));
        }
        Ok(tracker)
    }
}

#[cfg(test)]
mod tests {
    use super::threads_for;

    #[test]
    fn a_software_decoder_is_left_a_cpu_on_three_or_more() {
        // (CPUs, decoder beside) → threads per model.
        let table = [
            ((1, false), 1),
            ((1, true), 1),
            ((2, false), 2),
            ((2, true), 2),
            ((3, true), 2),
            ((4, false), 4),
            ((4, true), 3),
            ((8, true), 4),
            ((8, false), 4),
        ];
        for ((cpus, beside), want) in table {
            assert_eq!(threads_for(cpus, beside), want, "{cpus} CPUs, decoder beside: {beside}");
        }
    }
}
