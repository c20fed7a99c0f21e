//! Zenoh in the binary: the flags (`run --publish zenoh`, `diversign watch`), the run's publisher
//! as one of its observers, and `diversign watch`, the shore-side monitor. The flags exist in
//! every build; without the `zenoh` feature the zenoh crate's calls say how to get it.

use anyhow::Result;
use clap::{Args, ValueEnum};
use diversign_pipeline::session::Outlet;
use diversign_pipeline::wire::RunInfo;
use serde_json::Value;
use std::path::PathBuf;

/// Where a run publishes its live session.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PublishTo {
    /// Zenoh (feature `zenoh`): keys `diversign/NAME/…`.
    Zenoh,
}

/// How this process joins Zenoh.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum ZenohMode {
    /// A peer: talks to the peers and routers it is told of (or finds by multicast without
    /// endpoints).
    #[default]
    Peer,
    /// A client of the router given with --zenoh-connect.
    Client,
    /// A router others connect to (a shore station without zenohd).
    Router,
}

/// Where and how to join Zenoh.
#[derive(Args, Debug, Clone, Default)]
pub struct JoinArgs {
    /// Connect to this Zenoh router or peer, `tcp/HOST:PORT` (repeatable; BlueOS's router:
    /// tcp/192.168.2.2:7447). With any endpoint given, multicast scouting is off.
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Listen for Zenoh peers on this endpoint, `tcp/HOST:PORT` (repeatable).
    #[arg(long = "zenoh-listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// How to join Zenoh.
    #[arg(long = "zenoh-mode", value_enum, default_value_t = ZenohMode::Peer)]
    pub mode: ZenohMode,
}

impl JoinArgs {
    fn given(&self) -> bool {
        !self.connect.is_empty() || !self.listen.is_empty() || self.mode != ZenohMode::Peer
    }

    fn join(&self) -> diversign_zenoh::Join {
        diversign_zenoh::Join {
            mode: match self.mode {
                ZenohMode::Peer => diversign_zenoh::Mode::Peer,
                ZenohMode::Client => diversign_zenoh::Mode::Client,
                ZenohMode::Router => diversign_zenoh::Mode::Router,
            },
            connect: self.connect.clone(),
            listen: self.listen.clone(),
        }
    }
}

/// The run's publishing flags.
#[derive(Args, Debug, Clone, Default)]
pub struct PublishArgs {
    /// Publish the live session (every frame's recognition, the logic's state, commands, the
    /// vehicle, a liveliness token) under diversign/NAME/ (feature `zenoh`).
    #[arg(long, value_enum)]
    pub publish: Option<PublishTo>,
    /// Apply controls (pause, record, mark) received on diversign/NAME/control; without it they
    /// are refused. Needs --token: each control must carry it (`"token": "TOKEN"` in its body),
    /// since any Zenoh peer that joins could send one.
    #[arg(long)]
    pub zenoh_control: bool,
    #[command(flatten)]
    pub join: JoinArgs,
}

/// A zenoh call's result, a build without Zenoh named by the command that needed it.
fn built<T>(r: Result<T, diversign_zenoh::ZenohError>, what: &str) -> Result<T> {
    match r {
        Err(e @ diversign_zenoh::ZenohError::NotBuilt) => anyhow::bail!("{what}: {e}"),
        r => Ok(r?),
    }
}

/// Checks the publishing flags against the run's `--token` (before anything is built).
pub fn check(a: &PublishArgs, token: Option<&str>) -> Result<()> {
    if a.publish.is_none() && (a.zenoh_control || a.join.given()) {
        anyhow::bail!(
            "--zenoh-control, --zenoh-connect, --zenoh-listen and --zenoh-mode need --publish zenoh"
        );
    }
    if a.publish.is_some() && !diversign_zenoh::front::BUILT {
        built::<()>(Err(diversign_zenoh::ZenohError::NotBuilt), "--publish zenoh")?;
    }
    if a.publish.is_some() && a.zenoh_control && token.is_none() {
        anyhow::bail!(
            "--zenoh-control needs --token TOKEN: any Zenoh peer that joins could otherwise pause the \
             run or give the diver control; each control then carries it (\"token\": \"TOKEN\", or \
             watch NAME --token TOKEN --control JSON)"
        );
    }
    Ok(())
}

/// Starts publishing when `--publish zenoh` was given; `info` is what the vehicle's `info`
/// queryable answers (the run's configuration); with `--zenoh-control`, controls must carry
/// `token` (the caller ran [`check`] first, before anything was built).
pub fn start(
    a: &PublishArgs,
    name: &str,
    info: &RunInfo,
    token: Option<&str>,
) -> Result<Option<Box<dyn Outlet>>> {
    if a.publish.is_none() {
        // (The flags that need --publish were refused by `check`, before anything was built.)
        return Ok(None);
    }
    let join = a.join.join();
    let described = join.describe();
    let control_token = token.filter(|_| a.zenoh_control).map(str::to_string);
    let opts =
        diversign_zenoh::PublishOptions { name: name.to_string(), join, control_token, info: info.clone() };
    let p = built(diversign_zenoh::front::start_publisher(opts), "--publish zenoh")?;
    eprintln!(
        "zenoh: publishing as diversign/{name}/ ({described}; controls {})",
        if a.zenoh_control { "accepted with the token" } else { "refused" }
    );
    Ok(Some(p))
}

/// Arguments of `diversign watch`.
#[derive(Args, Debug)]
pub struct WatchArgs {
    /// The vehicle to watch (its --name), or `*` for every vehicle.
    #[arg(default_value = "*")]
    pub name: String,
    #[command(flatten)]
    pub join: JoinArgs,
    /// Record what is heard, one recording per vehicle run in DIR/NAME (DIR/NAME-2, … for the
    /// next run of the same name), in the format `replay` and `report` read.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Seconds between two status lines per vehicle.
    #[arg(long, default_value_t = 2.0, value_name = "SECONDS", value_parser = crate::args::positive_seconds(3600.0))]
    pub status_every: f64,
    /// End when every vehicle heard has ended or gone (for scripts); with no vehicle heard in
    /// 30 s, end with an error.
    #[arg(long)]
    pub exit_when_gone: bool,
    /// End after this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = crate::args::positive_seconds(1e7))]
    pub duration: Option<f64>,
    /// Send this control to the watched vehicle once it is up — the console's control object,
    /// e.g. '{"paused": true}', '{"record": true}', '{"mark": "diver OK"}' — print its answer, and
    /// end (unless --record, --exit-when-gone or --duration keep watching). The run must have been
    /// started with --zenoh-control.
    #[arg(long, value_name = "JSON")]
    pub control: Option<String>,
    /// The run's --token, added to --control's body (`"token"`).
    #[arg(long, value_name = "TOKEN", requires = "control")]
    pub token: Option<String>,
    /// The most vehicles followed and recorded at once (names come from the network): a new name
    /// beyond them takes the place of the one heard of least recently among those gone, or is
    /// not followed (said once). A gone vehicle's recording files are closed until it is back.
    #[arg(long, default_value_t = MAX_VEHICLES, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u16).range(1..=4096), usize::from))]
    pub max_vehicles: usize,
}

/// `watch --max-vehicles` by default.
const MAX_VEHICLES: usize = 64;

/// Runs `diversign watch` until interrupted (or --duration, or --exit-when-gone).
pub fn watch(a: WatchArgs) -> Result<()> {
    if let Some(c) = &a.control {
        if a.name == "*" {
            anyhow::bail!("--control: name the vehicle to send it to (watch NAME --control JSON)");
        }
        diversign_pipeline::control::parse_controls(c.as_bytes())
            .map_err(|e| anyhow::anyhow!("--control {}: {e}", diversign_core::text::quoted(c)))?;
    }
    let mut control: Option<Value> = a.control.as_deref().map(serde_json::from_str).transpose()?;
    if let (Some(Value::Object(m)), Some(t)) = (control.as_mut(), &a.token) {
        m.insert("token".into(), Value::String(t.clone()));
    }
    let options = diversign_zenoh::WatchOptions {
        join: a.join.join(),
        name: a.name.clone(),
        record: a.record.clone(),
        status_every: a.status_every,
        exit_when_gone: a.exit_when_gone,
        duration: a.duration,
        control,
        max_vehicles: a.max_vehicles,
    };
    let signals = diversign_pipeline::stop::Signals::install_for(&diversign_pipeline::stop::INTERRUPTING)?;
    let mut out = std::io::stdout().lock();
    let mut printer = diversign_zenoh::front::Printer { out: &mut out, log: &mut |l| eprintln!("{l}") };
    built(diversign_zenoh::front::watch(&options, &|| signals.stopped(), &mut printer), "watch")
}

/// `bench latency --zenoh`: a publisher named `bench` linked on loopback to a subscriber that,
/// once it has seen the vehicle's token, reads nothing (returned to be kept alive).
pub fn bench_pair() -> Result<diversign_zenoh::front::BenchPair> {
    built(diversign_zenoh::front::bench_pair(), "bench latency --zenoh")
}

/// `bench zenoh`: `vehicles` publishers on loopback, each putting a recognition sample (the size
/// of a real one) `fps` times a second for `seconds`, to one watcher that reads everything.
pub fn bench_fleet(vehicles: usize, fps: f64, seconds: f64) -> Result<()> {
    print!("{}", built(diversign_zenoh::front::bench_fleet(vehicles, fps, seconds), "bench zenoh")?);
    Ok(())
}
