//! The crate's face to the binary, the same in every build: what a run publishes and a watch
//! listens to, and the calls that start them. Built without the `zenoh` feature (no Zenoh library
//! linked), every call refuses with [`ZenohError::NotBuilt`], so the binary has no `cfg` of its own.

use crate::{Join, ZenohError};
use diversign_pipeline::session::Outlet;
use diversign_pipeline::wire::RunInfo;
use serde_json::Value;
use std::io::Write;
use std::path::PathBuf;

/// How a run publishes.
#[derive(Clone, Debug)]
pub struct PublishOptions {
    /// The vehicle's name (the key chunk after `diversign/`).
    pub name: String,
    /// Where to join.
    pub join: Join,
    /// Apply controls received on `diversign/NAME/control` that carry this token in their body
    /// (`"token"`, the run's `--token`: Zenoh is open to every peer that joins, so controls over it
    /// need the same authorisation as the console's); none: every control is refused.
    pub control_token: Option<String>,
    /// What `diversign/NAME/info` answers: the run's description (with `run`, the session's id,
    /// set when it is published).
    pub info: RunInfo,
}

/// What a watch listens to, records and sends.
#[derive(Clone, Debug, Default)]
pub struct WatchOptions {
    /// How to join Zenoh.
    pub join: Join,
    /// The vehicle to watch, or `*`.
    pub name: String,
    /// Record each vehicle run heard into a folder of its own inside this one.
    pub record: Option<PathBuf>,
    /// Seconds between two status lines per vehicle.
    pub status_every: f64,
    /// End when every vehicle heard has ended or gone.
    pub exit_when_gone: bool,
    /// End after this many seconds.
    pub duration: Option<f64>,
    /// A control to send to the vehicle once it is up (then end, unless recording or following).
    pub control: Option<Value>,
    /// The most vehicles followed (and recorded) at once.
    pub max_vehicles: usize,
}

/// Where a watch's output goes: commands and control answers, and the operator's log lines.
pub struct Printer<'a> {
    /// Commands and control answers (stdout), flushed per line.
    pub out: &'a mut dyn Write,
    /// Notes, warnings and status lines (stderr).
    pub log: &'a mut dyn FnMut(String),
}

/// Whether this build speaks Zenoh (the `zenoh` feature).
pub const BUILT: bool = cfg!(feature = "zenoh");

/// Starts publishing a run (an observer of the pipeline).
pub fn start_publisher(opts: PublishOptions) -> Result<Box<dyn Outlet>, ZenohError> {
    #[cfg(feature = "zenoh")]
    return Ok(Box::new(crate::publish::Publisher::start(opts)?));
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = opts;
        Err(ZenohError::NotBuilt)
    }
}

/// Runs a watch until `stop()` says so or one of its ends (see `monitor::watch`).
pub fn watch(o: &WatchOptions, stop: &dyn Fn() -> bool, p: &mut Printer) -> Result<(), ZenohError> {
    #[cfg(feature = "zenoh")]
    return crate::monitor::watch(o, stop, p);
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (o, stop, p);
        Err(ZenohError::NotBuilt)
    }
}

/// A publisher and what must be kept alive beside it (its subscriber).
pub type BenchPair = (Box<dyn Outlet>, Box<dyn std::any::Any + Send>);

/// `bench latency --zenoh`: a publisher named `bench` linked on loopback to a subscriber that
/// reads nothing once it has seen the vehicle's token (returned to be kept alive).
pub fn bench_pair() -> Result<BenchPair, ZenohError> {
    #[cfg(feature = "zenoh")]
    {
        let (w, mut pubs) = crate::bench::loopback_fleet(&["bench".to_string()])?;
        let p = pubs.pop().ok_or_else(|| ZenohError::Setup("bench: no publisher".into()))?;
        Ok((Box::new(p), Box::new(w)))
    }
    #[cfg(not(feature = "zenoh"))]
    Err(ZenohError::NotBuilt)
}

/// `bench zenoh`: `vehicles` publishers on loopback putting a recognition sample `fps` times a
/// second for `seconds` to one watcher; the figures as a markdown table.
pub fn bench_fleet(vehicles: usize, fps: f64, seconds: f64) -> Result<String, ZenohError> {
    #[cfg(feature = "zenoh")]
    return Ok(crate::bench::fleet(vehicles, fps, seconds)?.to_markdown());
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (vehicles, fps, seconds);
        Err(ZenohError::NotBuilt)
    }
}

#[cfg(all(test, not(feature = "zenoh")))]
mod tests {
    use super::*;

    #[test]
    fn without_the_feature_every_call_says_how_to_get_it() {
        let e = bench_fleet(1, 1.0, 1.0).err().map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("this diversign was built without Zenoh: build it with `--features zenoh` (the README's test command does)")
        );
        assert!(matches!(bench_pair(), Err(ZenohError::NotBuilt)));
    }
}
