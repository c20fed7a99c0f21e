//! `diversign bench hands|latency|zenoh`: the flags, the inputs found, the report printed; the
//! benchmarks themselves are `diversign_pipeline::bench` and `diversign_zenoh::bench`.

use crate::hands::PerceptionArgs;
use anyhow::{bail, Context, Result};
use clap::Args;
use diversign_pipeline::bench::{self, inputs, latency, BenchData};
use diversign_pipeline::run::RunSpec;
use std::path::PathBuf;
use std::time::Duration;

/// Arguments of `diversign bench hands`.
#[derive(Args, Debug)]
pub struct BenchHandsArgs {
    /// Frames for the video-mode run (default: the bundled landmarker_test_video frames).
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// Photos for the image-mode run (default: the bundled sparrow photos).
    #[arg(long)]
    pub photos: Option<PathBuf>,
    /// A frame with no hand in it, for the no-hand scenario (default: the demo's hand-free frame).
    /// Without --frames, --photos and --empty the inputs come from $DIVERSIGN_BENCH_DATA or the
    /// checkout the binary was built from.
    #[arg(long)]
    pub empty: Option<PathBuf>,
    /// A Python with mediapipe==0.10.14 to time MediaPipe on the same frames (skipped if absent).
    #[arg(long)]
    pub mediapipe_python: Option<String>,
    /// Rounds per scenario. Each round times one pass of diversign and then one pass of MediaPipe
    /// on the same frames, so that both see the same machine load; the ratio is the median of the
    /// rounds' ratios.
    #[arg(long, default_value_t = 9)]
    pub rounds: usize,
    /// Also write the whole report, with the machine it ran on, to this Markdown file: run it on
    /// your vehicle and send the file back (deploy/blueos/README.md, "How fast on your vehicle").
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Replace the --report file when it exists.
    #[arg(long, requires = "report")]
    pub force: bool,
    #[command(flatten)]
    pub perception: PerceptionArgs,
    /// The conditioning for water is in every frame's time (`auto`: judging each frame; these
    /// land frames are not conditioned).
    #[command(flatten)]
    pub enhance: crate::hands::EnhanceArgs,
}

/// The default inputs: `$DIVERSIGN_BENCH_DATA`, else the checkout this binary was built from.
fn bench_data() -> Result<BenchData> {
    let dir = std::env::var_os("DIVERSIGN_BENCH_DATA").filter(|d| !d.is_empty()).map(PathBuf::from);
    Ok(BenchData::find(dir, std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")))?)
}

/// `given`, else the default input `which`.
fn input(given: &Option<PathBuf>, which: (&str, &str)) -> Result<PathBuf> {
    match given {
        Some(p) => Ok(p.clone()),
        None => Ok(bench_data()?.path(which)),
    }
}

/// Runs `diversign bench hands`.
pub fn bench_hands(a: BenchHandsArgs) -> Result<()> {
    let b = bench::hands::HandsBench {
        perception: a.perception.clone(),
        enhance: a.enhance.enhance,
        rounds: a.rounds,
        frames: bench::images_under(&input(&a.frames, inputs::FRAMES)?)?,
        photos: bench::images_under(&input(&a.photos, inputs::PHOTOS)?)?,
        empty: input(&a.empty, inputs::EMPTY)?,
        mediapipe_python: a.mediapipe_python,
        report: a.report.map(|path| bench::hands::Report {
            path,
            force: a.force,
            command: std::env::args().collect::<Vec<_>>().join(" "),
        }),
    };
    bench::hands::run(&b, &mut |l| println!("{l}"), &mut |n| eprintln!("{n}"))?;
    Ok(())
}

/// Arguments of `diversign bench latency`.
#[derive(Args, Debug)]
pub struct BenchLatencyArgs {
    /// The clip (default: the bundled landmarker test video, 25 fps; needs the `video` feature),
    /// or a folder of frames (with --fps).
    #[arg(long)]
    pub source: Option<String>,
    /// Frame rate for folders of frames.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Also run the clip with the live console serving this many clients on loopback (one reading
    /// the event stream, one reading the MJPEG video, one that asks for the video and never reads,
    /// more event readers beyond three), and compare with the run without console.
    #[arg(long, default_value_t = 0)]
    pub console_clients: usize,
    /// Also run the clip publishing on Zenoh (feature `zenoh`) to a subscriber on loopback that
    /// reads nothing, and compare with the run without publishing.
    #[arg(long)]
    pub zenoh: bool,
    #[command(flatten)]
    pub perception: PerceptionArgs,
}

/// What a pass of `bench latency` serves besides the pipeline.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Extra {
    /// Nothing.
    Nothing,
    /// The console, with this many clients.
    Console(usize),
    /// Publishing on Zenoh to a subscriber that reads nothing.
    Zenoh,
}

/// One paced pass over the clip, with what `extra` serves besides the pipeline.
fn latency_pass(a: &BenchLatencyArgs, source: &str, extra: Extra) -> Result<latency::Pass> {
    let mut spec = RunSpec::new(diversign_media::SourceSpec::parse(source)?, a.perception.clone());
    spec.config.fps = a.fps;
    spec.config.pace = true;
    spec.vehicle = diversign_vehicle::VehicleSpec::Log(Some("/dev/null".into()));
    spec.force = true;
    let built = spec.build(&mut |n| eprintln!("{n}"))?;
    let (pipeline, info) = (built.pipeline, built.info);
    let mut out = crate::run::Outputs { session: built.session, console: None, publisher: None };
    let mut _kept = Vec::new();
    let mut _subscriber = None;
    match extra {
        Extra::Nothing => {}
        Extra::Console(clients) => {
            let serve = crate::console::ServeArgs { serve: Some("127.0.0.1:0".into()), ..Default::default() };
            out.console = crate::console::start(&serve, &pipeline, &info, None)?;
            let addr = out.console.as_ref().and_then(|c| c.addr()).context("the console did not start")?;
            _kept = diversign_console::load::clients(addr, clients);
            std::thread::sleep(Duration::from_millis(300));
        }
        Extra::Zenoh => {
            let (publisher, subscriber) = crate::zenoh::bench_pair()?;
            out.publisher = Some(publisher);
            _subscriber = Some(subscriber);
        }
    }
    let latencies = crate::run::drive_with(pipeline, &mut out)?.latencies;
    Ok(latency::Pass {
        latencies,
        console: out.console.as_ref().map(|c| c.counters()),
        zenoh: out.publisher.as_ref().and_then(|z| z.published()),
    })
}

/// Runs `diversign bench latency`.
pub fn bench_latency(a: BenchLatencyArgs) -> Result<()> {
    let source = match a.source.clone() {
        Some(s) => s,
        None if cfg!(feature = "video") => bench_data()?.path(inputs::CLIP).display().to_string(),
        None => bench_data()?.path(inputs::FRAMES).display().to_string(),
    };
    // The pipeline as a library, paced like a live camera, commands to /dev/null.
    let ours = latency_pass(&a, &source, Extra::Nothing)?;
    if ours.latencies.is_empty() {
        bail!("{source}: no frames");
    }
    let with_console = match a.console_clients {
        0 => None,
        n => Some(latency_pass(&a, &source, Extra::Console(n))?),
    };
    let with_zenoh = if a.zenoh { Some(latency_pass(&a, &source, Extra::Zenoh)?) } else { None };
    print!(
        "{}",
        latency::report(
            &source,
            &ours,
            with_console.as_ref().map(|p| (a.console_clients, p)),
            with_zenoh.as_ref()
        )
    );
    Ok(())
}

/// Arguments of `diversign bench zenoh`.
#[derive(Args, Debug)]
pub struct BenchZenohArgs {
    /// Vehicles publishing at once, 1–16.
    #[arg(long, default_value_t = 2, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u8).range(1..=16), usize::from))]
    pub vehicles: usize,
    /// Frames a second each vehicle publishes.
    #[arg(long, default_value_t = 30.0, value_parser = crate::args::range("frames a second", crate::args::Bound::Open(0.0), crate::args::Bound::Closed(240.0)))]
    pub fps: f64,
    /// Seconds each vehicle publishes.
    #[arg(long, default_value_t = 10.0, value_parser = crate::args::positive_seconds(600.0))]
    pub seconds: f64,
}

/// Runs `diversign bench zenoh`.
pub fn bench_zenoh(a: BenchZenohArgs) -> Result<()> {
    crate::zenoh::bench_fleet(a.vehicles, a.fps, a.seconds)
}
