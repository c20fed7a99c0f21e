//! `diversign demo`: the main job on the bundled default input — real photos arranged as a diver
//! session run through the whole pipeline into the simulator (recorded), then the real-clip
//! sessions replayed under the four conditions, and one HTML report.

use crate::replay::{run_replay, ReplayArgs};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `diversign demo`.
#[derive(Args, Clone, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Replace the outputs of an earlier demo in --out (run/, annotated/, real-sessions/,
    /// report.html); nothing else in the folder is touched.
    #[arg(long)]
    pub force: bool,
    /// With --serve, the photo session is played at its own pace (about 25 s) while the console
    /// shows it.
    #[command(flatten)]
    pub console: crate::console::ServeArgs,
}

/// What the demo writes into its output folder.
const OUTPUTS: [&str; 5] = ["input", "run", "annotated", "real-sessions", "report.html"];

/// Writes the run's figures and tables for the report: the recognition timeline with the commands,
/// the vehicle's track, and commands.csv.
fn plot_run(rec: &std::path::Path) -> Result<()> {
    use diversign_eval::plot::{svg, Chart, Series};
    let read = |f: &str| -> Result<Vec<serde_json::Value>> {
        let text = std::fs::read_to_string(rec.join(f)).with_context(|| format!("reading {f}"))?;
        Ok(text.lines().filter_map(|l| serde_json::from_str(l).ok()).collect())
    };
    let recs = read("recognitions.jsonl")?;
    let states = read("states.jsonl")?;
    let cmds = read("commands.jsonl")?;
    let labels =
        ["NONE", "REJECT", "Hold", "Diving", "Surfacing", "Tracking", "Left", "Right", "SurfacingTop"];
    let mut series: Vec<Series> = labels
        .iter()
        .enumerate()
        .map(|(i, l)| Series {
            name: format!("{i}: {l}"),
            points: recs
                .iter()
                .filter(|r| r["label"] == *l)
                .filter_map(|r| Some((r["t"].as_f64()?, i as f64)))
                .collect(),
        })
        .filter(|s| !s.points.is_empty())
        .collect();
    series.push(Series {
        name: "command issued".into(),
        points: cmds.iter().filter_map(|c| Some((c["t"].as_f64()?, -1.0))).collect(),
    });
    let ch = Chart {
        title: "Recognition per frame (label index) and commands (at −1)".into(),
        x_label: "time (s)".into(),
        y_label: "label".into(),
        lines: false,
    };
    std::fs::write(rec.join("timeline.svg"), svg(&ch, &series))?;
    let pose = |k: usize| -> Vec<(f64, f64)> {
        states.iter().filter_map(|s| Some((s["t"].as_f64()?, s["pose"].get(k)?.as_f64()?))).collect()
    };
    let track = vec![
        Series { name: "depth (m)".into(), points: pose(2) },
        Series { name: "east / vehicle right (m)".into(), points: pose(1) },
        Series { name: "heading (rad)".into(), points: pose(3) },
    ];
    let ch = Chart {
        title: "Simulated vehicle track".into(),
        x_label: "time (s)".into(),
        y_label: "m / rad".into(),
        lines: true,
    };
    std::fs::write(rec.join("vehicle_track.svg"), svg(&ch, &track))?;
    let mut csv = String::from("t,command\n");
    for c in &cmds {
        csv.push_str(&format!("{},{}\n", c["t"], c["command"].as_str().unwrap_or("")));
    }
    std::fs::write(rec.join("commands.csv"), csv)?;
    Ok(())
}

/// Copies the annotated frame at each command time into `to`, named by time and command(s), so the
/// report shows what the camera saw when each command was issued.
fn key_frames(annotated: &std::path::Path, to: &std::path::Path, cmds: &[(f64, String)]) -> Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    let mut by_t: Vec<(f64, Vec<&str>)> = Vec::new();
    for (t, c) in cmds {
        match by_t.last_mut() {
            Some((lt, v)) if (*lt - t).abs() < 1e-9 => v.push(c),
            _ => by_t.push((*t, vec![c])),
        }
    }
    for (k, (t, cs)) in by_t.iter().enumerate() {
        let src = annotated.join(crate::run::annotated_file(*t));
        let dst = to.join(format!("{k:02}-{t:06.2}s-{}.jpg", cs.join("+")));
        std::fs::copy(&src, &dst)
            .with_context(|| format!("copying {} to {}", src.display(), dst.display()))?;
    }
    Ok(())
}

/// Runs the demo.
pub fn run(a: DemoArgs) -> Result<()> {
    let existing: Vec<PathBuf> = OUTPUTS.iter().map(|o| a.out.join(o)).filter(|p| p.exists()).collect();
    if !existing.is_empty() {
        let list: Vec<String> = existing.iter().map(|p| p.display().to_string()).collect();
        if !a.force {
            anyhow::bail!(
                "{} already exist(s) (an earlier demo?); add --force to replace the demo's outputs, or give another --out",
                list.join(", ")
            );
        }
        for p in &existing {
            let r = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
            r.with_context(|| format!("replacing {}", p.display()))?;
        }
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    // The input is compiled in: the demo runs from any folder, without the source tree.
    let (playlist, session) = crate::demo_input::write(&a.out.join("input"))?;
    let rec = a.out.join("run");
    let annotated = a.out.join("annotated");
    println!("diversign demo 1/2: real photos as a diver session ({}) → hands → recognition → full logic → simulator", playlist.display());
    // The pipeline as a library: the bundled vocabulary and reference set, default perception,
    // the simulator, recorded and annotated.
    let vocab = diversign_core::Vocabulary::default_set();
    let refset = crate::refset::load_refset(None, &vocab)?;
    let perception = crate::hands::PerceptionArgs {
        redetect_every: Some(crate::run::RUN_REDETECT_EVERY),
        ..crate::hands::PerceptionArgs::default()
    };
    let mut tracker = perception.open(false, false)?;
    tracker.set_selection(diversign_hands::tracker::Selection::LargestPair);
    let sink = diversign_vehicle::open_sink(
        &diversign_vehicle::VehicleSpec::Sim,
        diversign_vehicle::Profile::default(),
    )?;
    let mut config = diversign_pipeline::Config::new(diversign_media::SourceSpec::Playlist(playlist.clone()));
    config.pace = a.console.serve.is_some();
    let recorder = diversign_pipeline::record::Recorder::create(
        &rec,
        &serde_json::json!({"source": format!("playlist:{}", playlist.display()), "fps": config.fps, "condition": "full", "vehicle": "sim", "demo": true, "backend": tracker.backend_name()}),
        Box::new(crate::hands::hand_json),
    )?;
    crate::files::out_dir(&annotated, false)?;
    let annotator = diversign_pipeline::annotate::Annotator::new(Some(annotated.clone()), 480);
    let pipeline = diversign_pipeline::Pipeline::new(config, vocab, refset, tracker, sink)?;
    let rec_dir = Some(rec.display().to_string());
    let console = crate::console::start(&a.console, &pipeline, "sim", rec_dir)?;
    let starter = console.as_ref().map(|_| {
        crate::console::RecordStarter::new(
            a.console.record_root.clone(),
            serde_json::json!({"demo": true, "vehicle": "sim"}),
        )
    });
    let out = crate::run::Outputs {
        recorder: Some(recorder),
        annotator,
        console,
        starter,
        linger: a.console.linger,
    };
    let (cmds, _) = crate::run::drive(pipeline, out)?;
    plot_run(&rec)?;
    key_frames(&annotated, &rec.join("frames-at-commands"), &cmds)?;
    println!("\ncommands:");
    for (t, c) in &cmds {
        println!("  {t:>6.2} s  {c}");
    }
    let replay_out = a.out.join("real-sessions");
    let args = ReplayArgs {
        log: session.join("recognitions.jsonl"),
        condition: "all".into(),
        trials: Some(session.join("trials.csv")),
        auth_window: None,
        confirm: Vec::new(),
        track_persistence: None,
        vocabulary: None,
        unknown_label_as_reject: false,
        states: true,
        out: replay_out.clone(),
        force: false,
    };
    println!("\ndiversign demo 2/2: recognizer output on real held-out landmark clips ({}), replayed under all four conditions", args.log.display());
    if let Some(md) = run_replay(&args)? {
        println!("\n{md}");
    }
    let html = a.out.join("report.html");
    let page = diversign_eval::report::html(&[rec, replay_out], "diversign demo")?;
    crate::files::write_new(&html, page.as_bytes(), false)?;
    println!("results in {} (report: {})", a.out.display(), html.display());
    Ok(())
}
