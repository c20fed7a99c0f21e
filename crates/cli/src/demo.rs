//! `diversign demo`: the main job on the bundled default input — real photos arranged as a diver
//! session run through the whole pipeline into the simulator (recorded), then the real-clip
//! sessions replayed under the five conditions, and one HTML report.

use anyhow::{Context, Result};
use clap::Args;
use diversign_eval::replay_dir;
use diversign_eval::underwater::View;
use diversign_interact::Settings;
use diversign_media::SourceSpec;
use diversign_pipeline::control::Controller;
use diversign_pipeline::run::{Built, RunSpec};
use std::path::{Path, PathBuf};

/// Arguments of `diversign demo`.
#[derive(Args, Clone, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Replace the outputs of an earlier demo in --out (input/, run/, annotated/, real-sessions/,
    /// report.html), once everything the demo needs has loaded; nothing else in the folder is
    /// touched.
    #[arg(long)]
    pub force: bool,
    /// With --serve, the photo session is played at its own pace (about 25 s) while the console
    /// shows it.
    #[command(flatten)]
    pub console: crate::console::ServeArgs,
    #[command(flatten)]
    pub enhance: crate::hands::EnhanceArgs,
    #[command(flatten)]
    pub perception: crate::hands::PerceptionArgs,
    /// Play the photo session as SIMULATED underwater views: TYPE:RANGE, a Jerlov water type
    /// (I, IA, IB, II, III, 1C, 3C, 5C, 7C, 9C) and a range in metres (for example 1C:2).
    #[arg(long, value_parser = parse_water)]
    pub water: Option<View>,
}

fn parse_water(s: &str) -> Result<View, String> {
    View::parse(s).map_err(|e| e.to_string())
}

/// What the demo writes into its output folder.
const OUTPUTS: [&str; 5] = ["input", "run", "annotated", "real-sessions", "report.html"];

/// Runs the demo.
pub fn run(a: DemoArgs) -> Result<()> {
    let existing: Vec<PathBuf> = OUTPUTS.iter().map(|o| a.out.join(o)).filter(|p| p.exists()).collect();
    if !existing.is_empty() && !a.force {
        let list: Vec<String> = existing.iter().map(|p| p.display().to_string()).collect();
        anyhow::bail!(
            "{} already exist(s) (an earlier demo?); add --force to replace the demo's outputs, or give another --out",
            list.join(", ")
        );
    }
    // Everything that can fail before the run loads first (the models, the reference set), so
    // that a demo that cannot run deletes nothing.
    let spec = photo_session(&a);
    let loaded = spec.load(&mut |n| eprintln!("{n}"))?;
    for p in &existing {
        let r = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
        r.with_context(|| format!("replacing {}", p.display()))?;
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    // The input is compiled in: the demo runs from any folder, without the source tree.
    let (playlist, sessions) = diversign_eval::demo_input::write(&a.out.join("input"), a.water.as_ref())?;
    if let Some(v) = &a.water {
        println!("the photos play as SIMULATED underwater views: Jerlov {} at {} m (ambient light after {} m, veil {}); conditioning {}", v.water, v.range_m, v.depth_m, v.veil, a.enhance.enhance);
    }
    println!("diversign demo 1/2: real photos as a diver session ({}) → hands → recognition → {} logic → simulator", playlist.display(), spec.config.condition);
    let built = loaded.build(&spec, &mut |n| eprintln!("{n}"))?;
    let rec = a.out.join("run");
    let replay_out = real_sessions(&a, built, &sessions)?;
    let html = a.out.join("report.html");
    let page = diversign_eval::report::Page {
        title: "diversign demo".into(),
        made: diversign_core::utc_now(),
        commit: env!("DIVERSIGN_COMMIT").into(),
        notes: vec![
            (rec.clone(), "Real photos of several people, on land, arranged as a diver session into the simulator: a demonstration of the pipeline, not a measurement.".into()),
            (replay_out.clone(), "Real landmark clips of one scuba diver, recorded on land (data/sessions/real): the sessions the formed logic was designed on, so its figures here are not a held-out test (data/sessions/real-even is; docs/evaluation). The paper's Table III comes from other divers in a pool and a tank.".into()),
        ],
    };
    let page = diversign_eval::report::html(&[rec, replay_out], &page, &a.out)?;
    diversign_core::files::write_new(&html, page.as_bytes(), false)?;
    println!("results in {} (report: {})", a.out.display(), html.display());
    Ok(())
}

/// Part 1: the photo session (a playlist the demo writes into its input folder) through the
/// bundled vocabulary and reference set and the default perception into the simulator, recorded
/// into run/ and annotated into annotated/; paced when the console serves it.
fn photo_session(a: &DemoArgs) -> RunSpec {
    let playlist = a.out.join("input").join(diversign_eval::demo_input::PLAYLIST);
    let mut spec = RunSpec::new(SourceSpec::Playlist(playlist), a.perception.clone());
    spec.config.pace = a.console.serve.is_some();
    spec.config.enhance = a.enhance.enhance;
    spec.record = Some(a.out.join("run"));
    spec.annotate = Some(a.out.join("annotated"));
    spec.annotate_width = 480;
    spec.name = a.console.name.clone();
    spec.described.insert("demo".into(), true.into());
    spec.described.insert("water".into(), a.water.map(|v| format!("{}:{}", v.water, v.range_m)).into());
    spec
}

/// Part 1 run (built: recorded and annotated); then part 2, the real-clip sessions replayed
/// under every condition. Returns part 2's folder.
fn real_sessions(a: &DemoArgs, built: Built, sessions: &Path) -> Result<PathBuf> {
    let Built { pipeline, mut session, info } = built;
    let recording = session.recorder.as_ref().map(|r| r.dir().display().to_string());
    let console = crate::console::start(&a.console, &pipeline, &info, recording)?;
    session.controller = console.as_ref().map(|_| Controller::new(a.console.record_root.clone(), info));
    session.linger = a.console.linger;
    let cmds =
        crate::run::drive_with(pipeline, &mut crate::run::Outputs { session, console, publisher: None })?
            .commands;
    println!("\ncommands:");
    for (t, c) in &cmds {
        println!("  {t:>6.2} s  {c}");
    }
    let job = replay_dir::ReplayJob {
        log: sessions.join("recognitions.jsonl"),
        trials: Some(sessions.join("trials.csv")),
        condition: None,
        settings: Settings::from_vocabulary(&diversign_core::Vocabulary::default_set()),
        unknown_label_as_reject: false,
        states: true,
        out: a.out.join("real-sessions"),
        force: false,
    };
    println!("\ndiversign demo 2/2: recognizer output on real held-out landmark clips ({}), replayed under the paper's four conditions and diversign's formed", job.log.display());
    if let Some(md) =
        replay_dir::run(&job, &diversign_core::Vocabulary::default_set(), &mut |w| eprintln!("{w}"))?
    {
        println!("\n{md}");
    }
    Ok(job.out)
}
