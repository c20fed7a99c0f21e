//! The console's flags (`run --serve`, `demo --serve`), starting it, and `diversign serve DIR`
//! (the controls a run applies between frames are `pipeline::control`'s).

use anyhow::{Context, Result};
use clap::Args;
use diversign_console::live::{LiveConsole, LiveOptions, RunInfo, Windows};
use diversign_pipeline::Pipeline;
use std::path::PathBuf;

/// The console's flags.
#[derive(Args, Debug, Clone, Default)]
pub struct ServeArgs {
    /// Serve the live console (annotated video, recognition, the logic's phase and countdowns,
    /// commands, vehicle, controls) and its JSON interface on ADDR (`PORT`, `HOST:PORT`; default
    /// 127.0.0.1:8080). Any address but loopback needs --token.
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080", value_name = "ADDR")]
    pub serve: Option<String>,
    /// The token every control request must carry (`Authorization: Bearer TOKEN`); 8 to 256
    /// visible ASCII characters. Without it the console's controls are open to this machine only.
    #[arg(long, value_name = "TOKEN")]
    pub token: Option<String>,
    /// Where recordings started from the console go: a new folder rec-001, rec-002, … inside.
    #[arg(long, default_value = "recordings", value_name = "DIR")]
    pub record_root: PathBuf,
    /// Keep the console serving this many seconds after the run ends (its final state stays
    /// readable; Ctrl-C ends it sooner).
    #[arg(long, default_value_t = 0.0, value_name = "SECONDS", value_parser = crate::args::range("seconds", crate::args::Bound::Closed(0.0), crate::args::Bound::Closed(86_400.0)))]
    pub linger: f64,
    /// This vehicle's name (shown by the console; the Zenoh keys are diversign/NAME/…).
    #[arg(long, default_value = "rov")]
    pub name: String,
}

/// Starts the live console for a pipeline described by `info` when `--serve` was given.
pub fn start(
    a: &ServeArgs,
    p: &Pipeline,
    info: &RunInfo,
    recording: Option<String>,
) -> Result<Option<LiveConsole>> {
    let Some(addr) = &a.serve else { return Ok(None) };
    let addr = diversign_console::http::resolve(addr).context("--serve")?;
    let info = info.clone();
    let windows = Windows::of(p);
    let recordings = Some(a.record_root.clone());
    let opts = LiveOptions { token: a.token.clone(), video_width: 640, info, windows, recording, recordings };
    let c = LiveConsole::start(addr, opts)?;
    eprintln!("console: {}", c.describe());
    Ok(Some(c))
}

/// Arguments of `diversign serve`.
#[derive(Args, Debug)]
pub struct ServeDirArgs {
    /// The folder of recordings and reports (for example the demo's output, out/demo).
    pub dir: PathBuf,
    /// Address to serve on (`PORT` or `HOST:PORT`).
    #[arg(long, default_value = "127.0.0.1:8090")]
    pub addr: String,
    /// Serve beyond this machine (any address but loopback): anyone who can reach it can read
    /// the recordings.
    #[arg(long)]
    pub public: bool,
}

/// Runs `diversign serve DIR` until interrupted.
pub fn serve_dir(a: ServeDirArgs) -> Result<()> {
    let addr = diversign_console::http::resolve(&a.addr).context("--addr")?;
    if !addr.ip().is_loopback() && !a.public {
        anyhow::bail!(
            "--addr {addr}: serving recordings beyond this machine lets anyone who can reach it read them; add --public to do so"
        );
    }
    let b = diversign_console::offline::Browser::new(&a.dir)?;
    let (sessions, reports) = b.scan();
    let server = b.serve(addr)?;
    eprintln!(
        "serve: {} — {} recording(s), {} report(s) at http://{}/ (Ctrl-C stops)",
        a.dir.display(),
        sessions.len(),
        reports.len(),
        server.addr()
    );
    let signals = diversign_pipeline::stop::Signals::install_for(&diversign_pipeline::stop::INTERRUPTING)?;
    while !signals.stopped() {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    drop(server);
    eprintln!("serve: stopped");
    Ok(())
}
