//! `diversign bench hands`: per-stage latency of the hands graph on real frames, side by side with
//! MediaPipe itself (timed in the same run by `scripts/dev/time_mediapipe.py`) and the ratio.
//! `diversign bench latency`: the whole pipeline's arrival → command time on a clip paced like a
//! live camera, beside a fixed single-threaded workload of the same median run the same way (the
//! machine's own jitter, measured in the same run).

use crate::hands::PerceptionArgs;
use crate::stats::{median_ms, median_p99, quantile};
use anyhow::{bail, Context, Result};
use clap::Args;
use diversign_hands::image::RgbImage;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Arguments of `diversign bench hands`.
#[derive(Args, Debug)]
pub struct BenchHandsArgs {
    /// Frames for the video-mode run (default: the bundled landmarker_test_video frames).
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// Photos for the image-mode run (default: the bundled sparrow photos).
    #[arg(long)]
    pub photos: Option<PathBuf>,
    /// A frame with no hand in it, for the no-hand scenario (default: the bundled drone frame).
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
    #[command(flatten)]
    pub perception: PerceptionArgs,
    /// The conditioning for water is in every frame's time (`auto`: judging each frame; these
    /// land frames are not conditioned).
    #[command(flatten)]
    pub enhance: crate::hands::EnhanceArgs,
}

/// The MediaPipe timer (scripts/dev/time_mediapipe.py), carried in the binary so that an
/// installed `diversign` times MediaPipe too (run as `python -c SCRIPT serve`).
const MEDIAPIPE_TIMER: &str = include_str!("../../../scripts/dev/time_mediapipe.py");

/// Where the benchmarks' default inputs are: `$DIVERSIGN_BENCH_DATA` (laid out as `frames/`,
/// `photos/`, `empty.jpg`, `clip.mp4`; the BlueOS image sets it), else the checkout this binary
/// was built from when it is still there. An installed binary with neither says which flags to
/// pass instead.
#[derive(Clone, Debug)]
enum BenchData {
    /// `$DIVERSIGN_BENCH_DATA`.
    Dir(PathBuf),
    /// The checkout's test fixtures.
    Checkout(PathBuf),
}

impl BenchData {
    fn find() -> Result<BenchData> {
        if let Some(d) = std::env::var_os("DIVERSIGN_BENCH_DATA").filter(|d| !d.is_empty()) {
            let d = PathBuf::from(d);
            if !d.is_dir() {
                bail!("DIVERSIGN_BENCH_DATA={}: no such folder", d.display());
            }
            return Ok(BenchData::Dir(d));
        }
        let checkout = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
        if checkout.join("crates/hands/tests/fixtures").is_dir() {
            return Ok(BenchData::Checkout(checkout));
        }
        bail!(
            "no input to benchmark: this binary was built from a checkout that is not on this machine \
             ({}); pass the inputs (`bench hands --frames DIR --photos DIR --empty FILE`, \
             `bench latency --source FILE`) or set DIVERSIGN_BENCH_DATA to a folder with frames/, \
             photos/, empty.jpg and clip.mp4 (the BlueOS image has one at /opt/diversign/bench)",
            checkout.display()
        )
    }

    /// A default input: `name` is its name in a DIVERSIGN_BENCH_DATA folder, `in_checkout` its path
    /// in the checkout.
    fn path(&self, name: &str, in_checkout: &str) -> PathBuf {
        match self {
            BenchData::Dir(d) => d.join(name),
            BenchData::Checkout(c) => c.join(in_checkout),
        }
    }
}

/// `given`, else the default input `name` / `in_checkout` (see [`BenchData`]).
fn input(given: &Option<PathBuf>, name: &str, in_checkout: &str) -> Result<PathBuf> {
    match given {
        Some(p) => Ok(p.clone()),
        None => Ok(BenchData::find()?.path(name, in_checkout)),
    }
}

fn images_under(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("reading {}", d.display()))? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e, "jpg" | "jpeg" | "png"))
            {
                out.push(p);
            }
        }
    }
    out.sort();
    if out.is_empty() {
        bail!("{}: no images", dir.display());
    }
    Ok(out)
}

/// Our timings of one scenario, pooled over rounds.
struct Run {
    /// Per-frame totals, ms, pooled over all rounds.
    totals: Vec<f64>,
    stages: Vec<Vec<Duration>>,
    decode: f64,
    palm_frames: usize,
    /// Per frame, the total minus the stages' sum: time no stage accounts for.
    gap: Vec<Duration>,
}

/// Decoded frames and a tracker, kept across rounds so that rounds time only `process()`.
struct Ours {
    tracker: diversign_hands::tracker::HandTracker,
    cond: diversign_enhance::Conditioner,
    imgs: Vec<RgbImage>,
    files: Vec<PathBuf>,
    decode: f64,
}

impl Ours {
    fn open(
        p: &PerceptionArgs,
        e: diversign_enhance::Mode,
        files: &[PathBuf],
        static_mode: bool,
    ) -> Result<Ours> {
        // Back to back, as MediaPipe is timed: `--pin auto` leaves the threads alone here.
        let mut tracker = p.open(static_mode, false)?;
        let mut decode = Vec::new();
        let imgs: Vec<RgbImage> = files
            .iter()
            .map(|f| {
                let s = Instant::now();
                let i = diversign_media::image::open(f);
                decode.push(s.elapsed());
                i
            })
            .collect::<Result<_, _>>()?;
        tracker.process(&imgs[0])?; // warm-up
        let mut cond = diversign_enhance::Conditioner::new(e);
        cond.set_stream(!static_mode);
        Ok(Ours { tracker, cond, imgs, files: files.to_vec(), decode: median_ms(&decode) })
    }

    /// One pass as a program processing files sees it: each frame's time includes reading its
    /// file and decoding it. Appends to `run` (its stage times too), returns the pass median.
    fn pass_whole(&mut self, run: &mut Run) -> Result<f64> {
        let mut this = Vec::with_capacity(self.files.len());
        let mut hands = Vec::new();
        self.tracker.reset();
        self.tracker.process_into(&self.imgs[0], &mut hands)?;
        self.tracker.reset();
        for f in &self.files {
            let s = Instant::now();
            let img = diversign_media::image::open(f)?;
            self.tracker.process_into(self.cond.condition(&img).unwrap_or(&img), &mut hands)?;
            let total = s.elapsed();
            this.push(total);
            let t = self.tracker.times;
            let stages = [t.palm_prep, t.palm_model, t.palm_post, t.crop, t.landmark_model, t.post];
            run.gap.push(total.saturating_sub(stages.iter().sum()));
            for (k, d) in stages.into_iter().enumerate() {
                run.stages[k].push(d);
            }
        }
        run.totals.extend(this.iter().map(|d| d.as_secs_f64() * 1e3));
        Ok(median_ms(&this))
    }

    /// One pass over the frames from a reset tracker; appends to `run`, returns the pass median.
    fn pass(&mut self, run: &mut Run) -> Result<f64> {
        let mut this = Vec::with_capacity(self.imgs.len());
        let mut hands = Vec::new();
        // Warm-up on the first frame, not counted, then a fresh start: what the MediaPipe timer
        // does with its throw-away graph, so both sides start a pass from the same state.
        self.tracker.reset();
        self.tracker.process_into(&self.imgs[0], &mut hands)?;
        self.tracker.reset();
        for img in &self.imgs {
            let s = Instant::now();
            self.tracker.process_into(self.cond.condition(img).unwrap_or(img), &mut hands)?;
            let total = s.elapsed();
            this.push(total);
            let t = self.tracker.times;
            run.palm_frames += t.palm_ran as usize;
            let stages = [t.palm_prep, t.palm_model, t.palm_post, t.crop, t.landmark_model, t.post];
            run.gap.push(total.saturating_sub(stages.iter().sum()));
            for (k, d) in stages.into_iter().enumerate() {
                run.stages[k].push(d);
            }
        }
        run.totals.extend(this.iter().map(|d| d.as_secs_f64() * 1e3));
        let m = median_ms(&this);
        Ok(m)
    }
}

/// MediaPipe in a long-lived Python process (`time_mediapipe.py serve`): one timing pass per call.
struct MediaPipe {
    /// MediaPipe's model_complexity: 1 for the full models, 0 for the lite ones (as ours).
    complexity: u8,
    child: std::process::Child,
    stdin: std::process::ChildStdin,
    stdout: std::io::BufReader<std::process::ChildStdout>,
}

impl MediaPipe {
    fn start(python: &str, complexity: u8) -> Result<MediaPipe> {
        let mut child = Command::new(python)
            .arg("-c")
            .arg(MEDIAPIPE_TIMER)
            .arg("serve")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .with_context(|| format!("running {python} (the MediaPipe timer)"))?;
        let stdin = child.stdin.take().context("MediaPipe stdin")?;
        let mut stdout = std::io::BufReader::new(child.stdout.take().context("MediaPipe stdout")?);
        // Wait for its imports (seconds of CPU) to finish before timing anything.
        let mut line = String::new();
        std::io::BufRead::read_line(&mut stdout, &mut line).context("reading the MediaPipe timer")?;
        if !line.contains("\"ready\"") {
            bail!("MediaPipe timer did not start (see its error above): {:?}", line.trim());
        }
        Ok(MediaPipe { complexity, child, stdin, stdout })
    }

    /// Times one pass (`whole`: reading and decoding each file included); returns every frame's ms.
    fn pass(&mut self, mode: &str, max_hands: usize, files: &[PathBuf], whole: bool) -> Result<Vec<f64>> {
        use std::io::{BufRead, Write};
        let req = serde_json::json!({
            "mode": mode, "max_hands": max_hands, "files": files, "whole": whole,
            "model_complexity": self.complexity,
        });
        writeln!(self.stdin, "{req}").context("writing to the MediaPipe timer")?;
        self.stdin.flush()?;
        let mut line = String::new();
        self.stdout.read_line(&mut line).context("reading the MediaPipe timer")?;
        if line.trim().is_empty() {
            bail!("MediaPipe timer stopped (see its error above)");
        }
        let v: serde_json::Value =
            serde_json::from_str(&line).with_context(|| format!("MediaPipe timing output {line:?}"))?;
        let times = v["times_ms"].as_array().context("times_ms missing")?;
        times.iter().map(|t| t.as_f64().context("times_ms: not a number")).collect()
    }
}

impl Drop for MediaPipe {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One benchmark scenario: what runs, on which frames, and the ratio target against MediaPipe.
struct Scenario {
    name: &'static str,
    files: Vec<PathBuf>,
    static_mode: bool,
    max_hands: usize,
    redetect_every: u32,
    target: f64,
}

/// Runs `diversign bench hands`.
pub fn bench_hands(a: BenchHandsArgs) -> Result<()> {
    let scenarios = hands_scenarios(&a)?;
    let backend = {
        let dir = a.perception.models.clone().unwrap_or_else(diversign_hands::models::default_dir);
        let kind = a.perception.backend.kind();
        format!("{:?}", diversign_hands::resolve_backend(&dir, kind)).to_lowercase()
    };
    println!(
        "diversign bench hands — model {}, backend {backend}, {} thread(s) per model, re-detection every {} frame(s) in the two-hand scenario",
        a.perception.model.as_str(),
        if backend == "tract" { 1 } else { a.perception.threads },
        a.perception.redetect_every.unwrap_or(crate::run::RUN_REDETECT_EVERY)
    );
    println!(
        "{} round(s) per scenario, each one pass of diversign then one of MediaPipe on the same decoded frames",
        a.rounds.max(1)
    );
    println!("\n| scenario | frames × rounds | palm ran | diversign median ms | p90 | MediaPipe median ms | p90 | ratio (median of rounds) | rounds' range | models alone / MediaPipe | target |\n|---|---|---|---|---|---|---|---|---|---|---|");
    // MediaPipe runs the same models as ours: model_complexity 1 (full) or 0 (lite).
    let complexity = u8::from(a.perception.model.as_str() == "full");
    let mut mp = match &a.mediapipe_python {
        Some(py) => Some(MediaPipe::start(py, complexity)?),
        None => None,
    };
    let mut details = String::new();
    let mut failed = Vec::new();
    for sc in &scenarios {
        if let Some(missed) = stages_row(&a, sc, mp.as_mut(), &mut details)? {
            failed.push(missed);
        }
    }
    print!("{details}");
    // The whole process: files read from disk and decoded inside each frame's time, both sides.
    println!(
        "\nWhole process: each frame's time includes reading its file and decoding it (diversign: its JPEG/PNG decoder; MediaPipe: cv2.imread + BGR→RGB)\n\n| scenario | diversign median ms | MediaPipe median ms | ratio (median of rounds) | rounds' range | models here / models in process()-only | decode share of ours |\n|---|---|---|---|---|---|---|"
    );
    for sc in &scenarios {
        whole_process_row(&a, sc, mp.as_mut())?;
    }
    if a.mediapipe_python.is_none() {
        println!("\n(MediaPipe not timed: pass --mediapipe-python PATH, a Python with mediapipe==0.10.14)");
    } else if failed.is_empty() {
        println!("\nall ratio targets met");
    } else {
        println!("\nratio targets missed: {}", failed.join(", "));
    }
    Ok(())
}

/// The four scenarios of `bench hands` on the bundled (or given) frames and photos.
fn hands_scenarios(a: &BenchHandsArgs) -> Result<Vec<Scenario>> {
    let frames =
        images_under(&input(&a.frames, "frames", "crates/hands/tests/fixtures/landmarker_test_video")?)?;
    let photos = images_under(&input(&a.photos, "photos", "crates/hands/tests/fixtures/sparrow")?)?;
    // A real frame with no hand in it (MediaPipe finds none), repeated.
    let empty = input(
        &a.empty,
        "empty.jpg",
        "crates/hands/tests/fixtures/drone/right/f43ab3a4-c3ff-4178-a349-9b7d7a4d36d6_org.jpg",
    )?;
    if !empty.is_file() {
        bail!("{}: no such file (the frame with no hand, --empty)", empty.display());
    }
    Ok(vec![
        Scenario {
            name: "tracking one hand (max_hands 1)",
            files: frames.clone(),
            static_mode: false,
            max_hands: 1,
            redetect_every: 1,
            target: 0.5,
        },
        Scenario {
            name: "image mode, hand present",
            files: photos,
            static_mode: true,
            max_hands: a.perception.max_hands,
            redetect_every: 1,
            target: 0.5,
        },
        Scenario {
            name: "no hand in view",
            files: vec![empty; 40],
            static_mode: false,
            max_hands: a.perception.max_hands,
            redetect_every: 1,
            target: 0.5,
        },
        Scenario {
            name: "max_hands 2, one hand in view",
            files: frames,
            static_mode: false,
            max_hands: 2,
            redetect_every: a.perception.redetect_every.unwrap_or(crate::run::RUN_REDETECT_EVERY).max(1),
            target: 0.3,
        },
    ])
}

/// The scenario's graph, opened with its settings.
fn open_ours(a: &BenchHandsArgs, sc: &Scenario) -> Result<Ours> {
    let mut p = a.perception.clone();
    p.max_hands = sc.max_hands;
    p.redetect_every = Some(sc.redetect_every);
    Ours::open(&p, a.enhance.enhance.mode(), &sc.files, sc.static_mode)
}

/// One row of the `process()`-only table (and the scenario's stage medians into `details`);
/// returns the scenario's name when it missed its ratio target.
fn stages_row(
    a: &BenchHandsArgs,
    sc: &Scenario,
    mut mp: Option<&mut MediaPipe>,
    details: &mut String,
) -> Result<Option<&'static str>> {
    let mode = if sc.static_mode { "image" } else { "video" };
    let mut ours = open_ours(a, sc)?;
    let mut missed = None;
    let mut r = Run {
        totals: Vec::new(),
        stages: vec![Vec::new(); 6],
        decode: ours.decode,
        palm_frames: 0,
        gap: Vec::new(),
    };
    let (mut mp_all, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..a.rounds.max(1) {
        let m_ours = ours.pass(&mut r)?;
        if let Some(m) = mp.as_deref_mut() {
            let t = m.pass(mode, sc.max_hands, &sc.files, false)?;
            ratios.push(m_ours / quantile(&t, 0.5));
            mp_all.extend(t);
        }
    }
    let total = quantile(&r.totals, 0.5);
    // The floor: the two models alone (median per frame), as a share of MediaPipe's time.
    let models_ms = median_ms(&r.stages[1]) + median_ms(&r.stages[4]);
    let (mps, mp90, ratio, range, floor) = if ratios.is_empty() {
        ("–".into(), "–".into(), "–".into(), "–".into(), "–".into())
    } else {
        let q = quantile(&ratios, 0.5);
        let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = ratios.iter().copied().fold(0.0, f64::max);
        if q > sc.target {
            missed = Some(sc.name);
        }
        (
            format!("{:.2}", quantile(&mp_all, 0.5)),
            format!("{:.2}", quantile(&mp_all, 0.9)),
            format!("{q:.2} {}", if q <= sc.target { "✓" } else { "✗" }),
            format!("{lo:.2}–{hi:.2}"),
            format!("{:.2}", models_ms / quantile(&mp_all, 0.5)),
        )
    };
    println!(
        "| {} ({mode}) | {} × {} | {} | {total:.2} | {:.2} | {mps} | {mp90} | {ratio} | {range} | {floor} | ≤ {} |",
        sc.name,
        sc.files.len(),
        a.rounds.max(1),
        r.palm_frames,
        quantile(&r.totals, 0.9),
        sc.target
    );
    details.push_str(&format!(
        "\n{}: per-stage medians, ms (decode {:.2} ms per image, not in the total):\n",
        sc.name, r.decode
    ));
    let names = [
        "palm letterbox",
        "palm model",
        "palm decode+NMS",
        "landmark crop",
        "landmark model",
        "post + tracking",
    ];
    for (n, v) in names.iter().zip(r.stages.iter()) {
        details.push_str(&format!("  {n:<18} {:.3}\n", median_ms(v)));
    }
    details.push_str(&format!("  {:<18} {:.3}\n", "outside the stages", median_ms(&r.gap)));
    Ok(missed)
}

/// One row of the whole-process table: files read and decoded inside each frame's time.
fn whole_process_row(a: &BenchHandsArgs, sc: &Scenario, mut mp: Option<&mut MediaPipe>) -> Result<()> {
    let mode = if sc.static_mode { "image" } else { "video" };
    let mut ours = open_ours(a, sc)?;
    let mk = || Run {
        totals: Vec::new(),
        stages: vec![Vec::new(); 6],
        decode: 0.0,
        palm_frames: 0,
        gap: Vec::new(),
    };
    let (mut whole, mut only) = (mk(), mk());
    let (mut mp_all, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..a.rounds.max(1) {
        ours.pass(&mut only)?;
        let m_ours = ours.pass_whole(&mut whole)?;
        if let Some(m) = mp.as_deref_mut() {
            let t = m.pass(mode, sc.max_hands, &sc.files, true)?;
            ratios.push(m_ours / quantile(&t, 0.5));
            mp_all.extend(t);
        }
    }
    let models = |r: &Run| median_ms(&r.stages[1]) + median_ms(&r.stages[4]);
    let total = quantile(&whole.totals, 0.5);
    let (mps, ratio, range) = if ratios.is_empty() {
        ("–".into(), "–".into(), "–".into())
    } else {
        let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = ratios.iter().copied().fold(0.0, f64::max);
        (
            format!("{:.2}", quantile(&mp_all, 0.5)),
            format!("{:.2}", quantile(&ratios, 0.5)),
            format!("{lo:.2}–{hi:.2}"),
        )
    };
    println!(
        "| {} ({mode}) | {total:.2} | {mps} | {ratio} | {range} | {:.2} ({:.2} / {:.2} ms) | {:.0} % |",
        sc.name,
        models(&whole) / models(&only).max(1e-9),
        models(&whole),
        models(&only),
        100.0 * ours.decode / total.max(1e-9)
    );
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

/// A pass's figures besides latency: the console's (events lost, frames encoded), the
/// publisher's (per-frame observer nanoseconds, samples sent, samples dropped).
#[derive(Default)]
struct PassFigures {
    console: Option<ConsoleCounters>,
    zenoh: Option<(Vec<u64>, u64, u64)>,
}

/// Clients of the console during `bench latency --console-clients`: readers that drop what they
/// read, and one that never reads.
fn console_clients(addr: std::net::SocketAddr, n: usize) -> Vec<std::net::TcpStream> {
    use std::io::{Read, Write};
    let mut kept = Vec::new();
    for k in 0..n {
        let path = match k {
            1 | 2 => "/video.mjpeg",
            _ => "/api/events",
        };
        let Ok(mut s) = std::net::TcpStream::connect(addr) else { continue };
        let _ = s.write_all(format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes());
        if k == 2 {
            kept.push(s); // stalled: never reads
        } else {
            std::thread::spawn(move || {
                let mut buf = vec![0u8; 64 * 1024];
                while matches!(s.read(&mut buf), Ok(n) if n > 0) {}
            });
        }
    }
    kept
}

/// Events lost by slow console clients, and video frames the console encoded.
type ConsoleCounters = (u64, u64);

/// One paced pass over the clip; arrival → command times after the first frame, ms, and the
/// console's counters (events lost by slow clients, frames encoded) when it served.
fn latency_pass(a: &BenchLatencyArgs, source: &str, extra: Extra) -> Result<(Vec<f64>, PassFigures)> {
    let vocab = diversign_core::Vocabulary::default_set();
    let refset = crate::refset::load_refset(None, &vocab)?;
    let mut perception = a.perception.clone();
    perception.redetect_every.get_or_insert(crate::run::RUN_REDETECT_EVERY);
    let mut tracker = perception.open(false, true)?;
    tracker.set_selection(diversign_hands::tracker::Selection::LargestPair);
    let sink = diversign_vehicle::open_sink(
        &diversign_vehicle::VehicleSpec::Log(Some("/dev/null".into())),
        diversign_vehicle::Profile::default(),
        diversign_vehicle::SinkOptions { force: true, ..Default::default() },
    )?;
    let mut config = diversign_pipeline::Config::new(diversign_media::SourceSpec::parse(source)?);
    config.fps = a.fps;
    config.pace = true;
    let pipeline = diversign_pipeline::Pipeline::new(config, vocab, refset, tracker, sink)?;
    let mut out = crate::run::Outputs::annotated(diversign_pipeline::annotate::Annotator::new(None, 960));
    let mut _kept = Vec::new();
    let mut _subscriber = None;
    match extra {
        Extra::Nothing => {}
        Extra::Console(clients) => {
            let serve = crate::console::ServeArgs { serve: Some("127.0.0.1:0".into()), ..Default::default() };
            out.console = crate::console::start(&serve, &pipeline, "log:/dev/null", None)?;
            let addr = out.console.as_ref().and_then(|c| c.addr()).context("the console did not start")?;
            _kept = console_clients(addr, clients);
            std::thread::sleep(Duration::from_millis(300));
        }
        Extra::Zenoh => {
            let (publisher, subscriber) = crate::zenoh::bench_pair()?;
            out.publisher = Some(publisher);
            _subscriber = Some(subscriber);
        }
    }
    let (_, ours) = crate::run::drive_with(pipeline, &mut out)?;
    let figures = PassFigures {
        console: out.console.as_ref().map(|c| c.counters()),
        zenoh: out.publisher.as_ref().map(|z| {
            let (sent, dropped) = z.counts();
            (z.frame_ns(), sent, dropped)
        }),
    };
    Ok((ours, figures))
}

/// One fixed unit of single-threaded arithmetic; returns a value so that it is not optimised away.
fn work_unit(seed: f64) -> f64 {
    let mut s = seed;
    for i in 0..20_000 {
        s = s * 0.999_999 + (i as f64).sqrt();
    }
    s
}

/// Runs `diversign bench latency`.
pub fn bench_latency(a: BenchLatencyArgs) -> Result<()> {
    let source = match a.source.clone() {
        Some(s) => s,
        None if cfg!(feature = "video") => BenchData::find()?
            .path("clip.mp4", "crates/media/tests/fixtures/video/landmarker_test_video.mp4")
            .display()
            .to_string(),
        None => BenchData::find()?
            .path("frames", "crates/hands/tests/fixtures/landmarker_test_video")
            .display()
            .to_string(),
    };
    // The pipeline as a library, paced like a live camera, commands to /dev/null.
    let (ours, _) = latency_pass(&a, &source, Extra::Nothing)?;
    if ours.is_empty() {
        bail!("{source}: no frames");
    }
    let with_console = match a.console_clients {
        0 => None,
        n => Some(latency_pass(&a, &source, Extra::Console(n))?),
    };
    let with_zenoh = if a.zenoh { Some(latency_pass(&a, &source, Extra::Zenoh)?) } else { None };
    let (m, p) = median_p99(&ours);
    // The reference: a fixed amount of work with the same median, on the same cadence.
    let s = Instant::now();
    let mut acc = 0.0;
    for k in 0..50 {
        acc += work_unit(k as f64);
    }
    let unit_ms = s.elapsed().as_secs_f64() * 1e3 / 50.0;
    let units = ((m / unit_ms).round() as usize).max(1);
    let period = std::time::Duration::from_secs_f64(1.0 / 30.0);
    let mut reference = Vec::with_capacity(ours.len());
    for _ in 0..ours.len() {
        let start = Instant::now();
        for k in 0..units {
            acc += work_unit(k as f64);
        }
        reference.push(start.elapsed().as_secs_f64() * 1e3);
        std::thread::sleep(period.saturating_sub(start.elapsed()));
    }
    let (rm, rp) = median_p99(&reference);
    let fp = 1000.0 / 30.0;
    println!("diversign bench latency — {source}, paced like a live camera ({} frames)", ours.len());
    println!("\n| | median ms | p99 ms | median / 30 fps period | p99 / period |\n|---|---|---|---|---|");
    println!("| diversign arrival → command | {m:.2} | {p:.2} | {:.2} | {:.2} |", m / fp, p / fp);
    println!(
        "| fixed workload, same median, same machine ({units} units, checksum {:.0}) | {rm:.2} | {rp:.2} | {:.2} | {:.2} |",
        acc % 1000.0,
        rm / fp,
        rp / fp
    );
    println!(
        "\np99 / median: diversign {:.2}, fixed workload {:.2} (the machine's own tail for this much work)",
        p / m,
        rp / rm
    );
    if let Some((v, figures)) = with_console {
        let (cm, cp) = median_p99(&v);
        let (lost, encoded) = figures.console.unwrap_or_default();
        println!(
            "\nwith the live console and {} clients on loopback (event reader, MJPEG reader, a stalled MJPEG client{}):",
            a.console_clients,
            if a.console_clients > 3 { ", more event readers" } else { "" }
        );
        println!("\n| | median ms | p99 ms | frames |\n|---|---|---|---|");
        println!("| without console (first pass) | {m:.2} | {p:.2} | {} |", ours.len());
        println!("| with console | {cm:.2} | {cp:.2} | {} |", v.len());
        println!("| ratio with / without | {:.2} | {:.2} | |", cm / m.max(1e-9), cp / p.max(1e-9));
        println!(
            "\nthe console encoded {encoded} video frames on its own thread; slow clients lost {lost} events; the figures are arrival → commands issued, the console's copy of each frame included"
        );
    }
    if let Some((v, figures)) = with_zenoh {
        let (zm, zp) = median_p99(&v);
        let (ns, sent, dropped) = figures.zenoh.unwrap_or_default();
        let us: Vec<f64> = ns.iter().map(|n| *n as f64 / 1e3).collect();
        let (om, op) = median_p99(&us);
        println!("\npublishing on Zenoh (peer on loopback) to a subscriber that reads nothing:");
        println!("\n| | median ms | p99 ms | frames |\n|---|---|---|---|");
        println!("| without publishing (first pass) | {m:.2} | {p:.2} | {} |", ours.len());
        println!("| publishing | {zm:.2} | {zp:.2} | {} |", v.len());
        println!("| ratio with / without | {:.2} | {:.2} | |", zm / m.max(1e-9), zp / p.max(1e-9));
        println!(
            "\nthe publisher's share of each frame (serialising the samples, queueing them for its thread): median {om:.1} µs, p99 {op:.1} µs over {} frames (target: median ≤ 100 µs: {}); {sent} samples handed to zenoh, {dropped} dropped",
            us.len(),
            if om <= 100.0 { "met" } else { "missed" }
        );
    }
    Ok(())
}

/// Arguments of `diversign bench zenoh`.
#[derive(Args, Debug)]
pub struct BenchZenohArgs {
    /// Vehicles publishing at once.
    #[arg(long, default_value_t = 2)]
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
    if !(1..=16).contains(&a.vehicles) {
        bail!("--vehicles {}: expected 1 to 16", a.vehicles);
    }
    crate::zenoh::bench_fleet(a.vehicles, a.fps, a.seconds)
}
