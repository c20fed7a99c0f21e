//! `diversign demo`: the main job on the bundled default input.

use crate::replay::{run_replay, ReplayArgs};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `diversign demo`.
#[derive(Args, Clone, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

/// Replays the bundled real-clip sessions under all four conditions and prints the comparison
/// table (see `data/sessions/real/SOURCE.md`).
pub fn run(a: DemoArgs) -> Result<()> {
    let session = crate::data_dir().join("sessions/real");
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
        out: a.out.clone(),
    };
    println!(
        "diversign demo: {} — recognizer output on real held-out landmark clips, replayed under all four conditions",
        args.log.display()
    );
    if let Some(md) = run_replay(&args)? {
        println!("\n{md}");
    }
    println!("results in {}", a.out.display());
    Ok(())
}
