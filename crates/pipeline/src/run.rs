//! A run built in one place: from a typed [`RunSpec`] (what `run`, `demo` and `bench latency` ask
//! for) to the pipeline with its session outputs (the recording, annotated frames) and the run's
//! description, the one `config.json`, the console and Zenoh's `info` carry. Loading (the
//! vocabulary, the reference set, the models) is a step of its own, so that a caller can have
//! everything that may fail loaded before it touches a file. The live console and the Zenoh
//! publisher are started by their own crates on the built pipeline.

use crate::annotate::Annotator;
use crate::record::Recorder;
use crate::session::Session;
use crate::{Config, Pipeline, PipelineError};
use diversign_core::Vocabulary;
use diversign_hands::tracker::{HandTracker, Selection};
use diversign_hands::PerceptionSettings;
use diversign_media::{Decoding, SourceSpec};
use diversign_recognize::RefSet;
use diversign_vehicle::{open_sink, Profile, SinkOptions, VehicleSpec};
use diversign_wire::{GestureCard, RunInfo};
use serde_json::{Map, Value};
use std::path::PathBuf;

/// Everything a run is made of, typed: the source and how it is decoded, perception, the
/// vocabulary and reference set, the logic, the vehicle, and what the run writes.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// What the pipeline itself is given: the source and how it is decoded, its clock, the
    /// logic's condition, conditioning, the quality gate, pacing and the frame limit.
    pub config: Config,
    /// The hands graph as the user set it (a run's defaults are applied when it loads:
    /// [`PerceptionSettings::for_commands`], a CPU left to a software video decoder).
    pub perception: PerceptionSettings,
    /// Which hands are the diver's when more people are in view.
    pub diver: Selection,
    /// The vocabulary file (none: the bundled one).
    pub vocabulary: Option<PathBuf>,
    /// The reference set (none: the bundled one).
    pub refset: Option<PathBuf>,
    /// The vehicle sink.
    pub vehicle: VehicleSpec,
    /// A MAVLink vehicle is the diver's from the start.
    pub take_control: bool,
    /// Write into a non-empty annotation folder, over an annotated video, append to a log file.
    pub force: bool,
    /// Record the session into this folder.
    pub record: Option<PathBuf>,
    /// Annotated frames: a video file or a folder of JPEGs.
    pub annotate: Option<PathBuf>,
    /// Largest width of annotated frames, pixels.
    pub annotate_width: u32,
    /// The live window's GStreamer sink.
    pub show: Option<String>,
    /// The vehicle's name (the console's title, Zenoh's key chunk).
    pub name: String,
    /// More of the run's description (the demo's water), added to [`Built::info`].
    pub described: Map<String, Value>,
}

impl RunSpec {
    /// A run of `source` with the defaults: the bundled vocabulary and reference set, the
    /// `formed` logic, the simulator, default perception, nothing recorded or annotated.
    pub fn new(source: SourceSpec, perception: PerceptionSettings) -> RunSpec {
        RunSpec {
            config: Config::new(source),
            perception,
            diver: Selection::LargestPair,
            vocabulary: None,
            refset: None,
            vehicle: VehicleSpec::Sim,
            take_control: false,
            force: false,
            record: None,
            annotate: None,
            annotate_width: 960,
            show: None,
            name: "rov".into(),
            described: Map::new(),
        }
    }

    /// The perception settings the run opens: a run's re-detection cadence, and a CPU left to a
    /// software video decoder, unless the user said otherwise.
    pub fn run_perception(&self) -> PerceptionSettings {
        for_source(&self.perception.for_commands(), &self.config.source, &self.config.decoding)
    }

    /// Loads what may fail before anything is written: the vocabulary, the reference set, the
    /// models; checks the logic's settings against the vocabulary. Notes (threads, backend) go
    /// to `note`.
    pub fn load(&self, note: &mut dyn FnMut(String)) -> Result<Loaded, PipelineError> {
        let vocab = match &self.vocabulary {
            Some(p) => Vocabulary::load(p).map_err(|e| PipelineError::Setup(e.to_string()))?,
            None => Vocabulary::default_set(),
        };
        let refset = diversign_recognize::select::load(self.refset.as_deref(), &vocab)
            .map_err(|e| PipelineError::Setup(e.to_string()))?;
        if let Some(g) = self.config.detect_on.as_deref().filter(|g| vocab.id(g).is_none()) {
            return Err(PipelineError::Setup(format!(
                "--detect-on {}: not a gesture of the vocabulary (or `none`)",
                diversign_core::text::quoted(g)
            )));
        }
        self.config.gate.check().map_err(|e| PipelineError::Setup(e.to_string()))?;
        let perception = self.run_perception();
        let mut tracker = perception.open(false, self.config.pace || self.config.source.is_live(), note)?;
        tracker.set_selection(self.diver);
        Ok(Loaded { vocab, refset, tracker, perception })
    }

    /// Loads and builds the run.
    pub fn build(&self, note: &mut dyn FnMut(String)) -> Result<Built, PipelineError> {
        self.load(note)?.build(self, note)
    }
}

/// `p` for frames from `source` decoded as `decoding`: the default thread count leaves a software
/// H.264 decoder a CPU (what `run`, `hands --video` and `enroll` open the graph with).
pub fn for_source(p: &PerceptionSettings, source: &SourceSpec, decoding: &Decoding) -> PerceptionSettings {
    let mut p = p.clone();
    p.software_decoder_beside = diversign_media::decodes_in_software(source, decoding);
    p
}

/// What a run loaded: its vocabulary, reference set and opened hands graph.
pub struct Loaded {
    /// The vocabulary.
    pub vocab: Vocabulary,
    /// The reference set.
    pub refset: RefSet,
    /// The hands graph.
    pub tracker: HandTracker,
    /// The perception settings it was opened with.
    pub perception: PerceptionSettings,
}

/// A built run: the pipeline (its source open), the session's outputs, the run's description.
pub struct Built {
    /// The pipeline.
    pub pipeline: Pipeline,
    /// The recording (`record`) and the annotated frames; no controller, no linger (the caller
    /// adds them when it serves controls).
    pub session: Session,
    /// The run's description: `config.json`, the console's and Zenoh's `info`.
    pub info: RunInfo,
}

impl Loaded {
    /// Opens the vehicle, the annotation outputs, the recording and the source of `spec`; the
    /// source's decoding goes to `note`.
    pub fn build(self, spec: &RunSpec, note: &mut dyn FnMut(String)) -> Result<Built, PipelineError> {
        let sink = open_sink(
            &spec.vehicle,
            Profile::default(),
            SinkOptions { take_control: spec.take_control, force: spec.force },
        )?;
        let config = spec.config.clone();
        let annotator = Annotator::for_outputs(
            spec.annotate.as_deref(),
            spec.annotate_width,
            spec.show.as_deref(),
            spec.force,
        )?;
        let info = describe(spec, &self);
        let recorder = match &spec.record {
            Some(d) => Some(Recorder::create(d, &info)?),
            None => None,
        };
        let mut pipeline = Pipeline::new(config, self.vocab, self.refset, self.tracker, sink)?;
        if let Some(d) = pipeline.decoding() {
            note(format!("source: {d}"));
        }
        Ok(Built { pipeline, session: Session { recorder, annotator, controller: None, linger: 0.0 }, info })
    }
}

/// The run's description (config.json, the console's and Zenoh's `info`).
fn describe(spec: &RunSpec, loaded: &Loaded) -> RunInfo {
    let (t, p) = (&loaded.tracker, &loaded.perception);
    let c = &spec.config;
    let gestures = loaded
        .vocab
        .gestures()
        .iter()
        .map(|g| GestureCard {
            gesture: g.name.clone(),
            command: g.command.to_string(),
            hands: g.hands,
            shape: g.shape.clone(),
        })
        .collect();
    RunInfo {
        source: c.source.to_string(),
        fps: c.fps,
        condition: c.condition.as_str().to_string(),
        vehicle: spec.vehicle.to_string(),
        refset: spec.refset.clone(),
        backend: t.backend_name().to_string(),
        pinned: t.pinned().map(|p| p.to_string()),
        max_hands: p.max_hands,
        redetect_every: p.redetect_every,
        detect_on: c.detect_on.as_deref().unwrap_or("none").to_string(),
        diver: spec.diver.as_str().to_string(),
        annotate: spec.annotate.clone(),
        name: spec.name.clone(),
        enhance: c.enhance.as_str().to_string(),
        gate: c.gate,
        decoder: c.decoding.decoder.as_str().to_string(),
        decode_width: c.decoding.decode_width,
        version: env!("CARGO_PKG_VERSION").to_string(),
        gestures,
        started_at_s: None,
        started_by: None,
        run: None,
        recorded_by: None,
        more: Map::new(),
    }
    .with_more(&spec.described)
}
