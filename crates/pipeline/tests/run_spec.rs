//! A run built from its typed specification (`pipeline::run::RunSpec`, what `run`, `demo` and
//! `bench latency` build through): what may fail is refused while loading, before any output
//! exists, and a built run records its one description in config.json.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_hands::PerceptionSettings;
use diversign_media::SourceSpec;
use diversign_pipeline::run::RunSpec;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("diversign-run-spec-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Three of the repository's photos as a folder source.
fn frames(dir: &Path) -> SourceSpec {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hands/tests/fixtures/drone/left");
    let f = dir.join("frames");
    std::fs::create_dir_all(&f).unwrap();
    let mut photos: Vec<_> = std::fs::read_dir(&src).unwrap().map(|e| e.unwrap().path()).collect();
    photos.sort();
    let photos: Vec<_> =
        photos.into_iter().filter(|p| p.extension().is_some_and(|e| e == "jpg")).take(3).collect();
    assert_eq!(photos.len(), 3);
    for p in photos {
        std::fs::copy(&p, f.join(p.file_name().unwrap())).unwrap();
    }
    SourceSpec::parse(f.to_str().unwrap()).unwrap()
}

#[test]
fn what_cannot_run_is_refused_while_loading_and_nothing_is_written() {
    let d = tmp("refused");
    let mut spec = RunSpec::new(frames(&d), PerceptionSettings::default());
    spec.record = Some(d.join("rec"));
    spec.annotate = Some(d.join("annotated"));
    spec.config.detect_on = Some("Waving".into());
    let e = spec.load(&mut |_| {}).err().map(|e| e.to_string());
    assert_eq!(e.as_deref(), Some("--detect-on \"Waving\": not a gesture of the vocabulary (or `none`)"));
    spec.config.detect_on = None;
    spec.refset = Some(d.join("no-such-set.csv"));
    let e = spec.load(&mut |_| {}).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("no-such-set.csv"), "{e}");
    assert!(!d.join("rec").exists() && !d.join("annotated").exists(), "nothing written");
}

#[test]
fn a_built_run_records_its_description_with_the_run_defaults() {
    let d = tmp("built");
    let mut spec = RunSpec::new(frames(&d), PerceptionSettings::default());
    spec.record = Some(d.join("rec"));
    spec.name = "bench-rov".into();
    spec.described.insert("demo".into(), true.into());
    let mut notes = Vec::new();
    let built = spec.build(&mut |n| notes.push(n)).unwrap_or_else(|e| panic!("{e}"));
    assert!(built.session.recorder.is_some() && built.session.controller.is_none());
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("rec/config.json")).unwrap()).unwrap();
    // Through text, as the file is written (`to_value` would widen the gate's f32s).
    let described: serde_json::Value =
        serde_json::from_str(&serde_json::to_string(&built.info).unwrap()).unwrap();
    assert_eq!(config, described, "config.json is the run's description");
    let typed: diversign_pipeline::wire::RunInfo = serde_json::from_value(config.clone()).unwrap();
    assert_eq!(typed, built.info, "and reads back as it");
    assert_eq!(typed.gestures.len(), 7, "with the bundled vocabulary's gesture card");
    // The recorder (media's) writes the files the wire's readers look for, by their names.
    let mut written: Vec<String> = std::fs::read_dir(d.join("rec"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    let f = diversign_pipeline::wire::files::CONFIG;
    let mut named = vec![
        f,
        diversign_pipeline::wire::files::RECOGNITIONS,
        diversign_pipeline::wire::files::COMMANDS,
        diversign_pipeline::wire::files::STATES,
    ];
    named.sort();
    assert_eq!(written, named, "a recording begins with its description and three record files");
    assert_eq!(config["source"].as_str(), Some(d.join("frames").to_str().unwrap()));
    assert_eq!(config["redetect_every"].as_u64(), Some(5), "a run's re-detection cadence");
    assert_eq!(config["condition"].as_str(), Some("formed"));
    assert_eq!(config["vehicle"].as_str(), Some("sim"));
    assert_eq!((config["name"].as_str(), config["demo"].as_bool()), (Some("bench-rov"), Some(true)));
    assert_eq!((config["decoder"].as_str(), config["decode_width"].as_u64()), (Some("auto"), None));
    // Stills decode nothing in software beside the models: no thread is left to a decoder.
    assert!(!spec.run_perception().software_decoder_beside);
    assert!(notes.iter().all(|n| !n.starts_with("threads:")), "{notes:?}");
}
