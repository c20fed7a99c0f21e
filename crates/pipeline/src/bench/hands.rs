//! `bench hands`: the hands graph's per-stage latency on real frames in four scenarios, side by
//! side with MediaPipe itself (timed in the same run by a long-lived Python process running
//! `scripts/dev/time_mediapipe.py`, carried in the binary) and the ratio; then the whole process
//! (each file read and decoded inside its frame's time) on both sides.

use super::{median_ms, quantile, BenchError};
use diversign_core::image::RgbImage;
use diversign_hands::tracker::HandTracker;
use diversign_hands::PerceptionSettings;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// The MediaPipe timer, carried in the binary so that an installed `diversign` times MediaPipe
/// too (run as `python -c SCRIPT serve`).
const MEDIAPIPE_TIMER: &str = include_str!("../../../../scripts/dev/time_mediapipe.py");

/// What `bench hands` measures.
#[derive(Clone, Debug)]
pub struct HandsBench {
    /// The graph's settings (the scenarios set max_hands and re-detection themselves).
    pub perception: PerceptionSettings,
    /// The conditioning for water in every frame's time.
    pub enhance: diversign_enhance::Mode,
    /// Rounds per scenario: one pass of ours then one of MediaPipe on the same frames.
    pub rounds: usize,
    /// Video frames with one hand.
    pub frames: Vec<PathBuf>,
    /// Photos for image mode.
    pub photos: Vec<PathBuf>,
    /// A frame with no hand in it.
    pub empty: PathBuf,
    /// A Python with mediapipe==0.10.14 (MediaPipe is not timed without it).
    pub mediapipe_python: Option<String>,
    /// Where to write the whole report as well (`--report`).
    pub report: Option<Report>,
}

/// The report file of `bench hands --report`: what stdout shows, under a heading with the command
/// and the machine, for a user to send back from their vehicle.
#[derive(Clone, Debug)]
pub struct Report {
    /// The file (Markdown).
    pub path: PathBuf,
    /// Replace it when it exists (`--force`).
    pub force: bool,
    /// The command line, as the report's first fact.
    pub command: String,
}

/// Our timings of one scenario, pooled over rounds.
#[derive(Default)]
struct Run {
    /// Per-frame totals, ms, pooled over all rounds.
    totals: Vec<f64>,
    /// Per stage (palm letterbox, palm model, palm decode, crop, landmark model, post, search,
    /// person detector and hands from the body).
    stages: [Vec<Duration>; 8],
    palm_frames: usize,
    /// Small-hand search windows run.
    search_windows: usize,
    /// Per frame, the total minus the stages' sum: time no stage accounts for.
    gap: Vec<Duration>,
}

impl Run {
    /// The two models alone, median per frame, ms.
    fn models_ms(&self) -> f64 {
        median_ms(&self.stages[1]) + median_ms(&self.stages[4])
    }
}

/// The stages' names, in [`Run::stages`]' order.
const STAGES: [&str; 8] = [
    "palm letterbox",
    "palm model",
    "palm decode+NMS",
    "landmark crop",
    "landmark model",
    "post + tracking",
    "small-hand search",
    "person / body",
];

/// Decoded frames and a tracker, kept across rounds so that rounds time only `process()`.
struct Ours {
    tracker: HandTracker,
    cond: diversign_enhance::Conditioner,
    imgs: Vec<RgbImage>,
    files: Vec<PathBuf>,
    /// Median decode time per image, ms.
    decode: f64,
}

impl Ours {
    fn open(b: &HandsBench, sc: &Scenario, note: &mut dyn FnMut(String)) -> Result<Ours, BenchError> {
        let mut p = b.perception.clone();
        p.max_hands = sc.max_hands;
        p.redetect_every = Some(sc.redetect_every);
        // Back to back, as MediaPipe is timed: `--pin auto` leaves the threads alone here.
        let mut tracker = p.open(sc.static_mode, false, note)?;
        let mut decode = Vec::new();
        let imgs: Vec<RgbImage> = sc
            .files
            .iter()
            .map(|f| {
                let s = Instant::now();
                let i = diversign_media::image::open(f);
                decode.push(s.elapsed());
                i
            })
            .collect::<Result<_, _>>()?;
        tracker.process(&imgs[0])?; // warm-up
        let mut cond = diversign_enhance::Conditioner::new(b.enhance);
        cond.set_stream(!sc.static_mode);
        Ok(Ours { tracker, cond, imgs, files: sc.files.clone(), decode: median_ms(&decode) })
    }

    /// One pass over the frames from a reset tracker (`whole`: each frame's time includes
    /// reading its file and decoding it); appends to `run`, returns the pass median, ms.
    fn pass(&mut self, run: &mut Run, whole: bool) -> Result<f64, BenchError> {
        let mut this = Vec::with_capacity(self.files.len());
        let mut hands = Vec::new();
        // Warm-up on the first frame, not counted, then a fresh start: what the MediaPipe timer
        // does with its throw-away graph, so both sides start a pass from the same state.
        self.tracker.reset();
        self.tracker.process_into(&self.imgs[0], &mut hands)?;
        self.tracker.reset();
        for k in 0..self.files.len() {
            let s = Instant::now();
            let read;
            let img = if whole {
                read = diversign_media::image::open(&self.files[k])?;
                &read
            } else {
                &self.imgs[k]
            };
            crate::see(&mut self.cond, &mut self.tracker, img, &mut hands)?;
            let total = s.elapsed();
            this.push(total);
            let t = self.tracker.times;
            if !whole {
                run.palm_frames += t.palm_ran as usize;
                run.search_windows += t.search_windows as usize;
            }
            let stages = [
                t.palm_prep,
                t.palm_model,
                t.palm_post,
                t.crop,
                t.landmark_model,
                t.post,
                t.search,
                t.person + t.body,
            ];
            run.gap.push(total.saturating_sub(stages.iter().sum()));
            for (k, d) in stages.into_iter().enumerate() {
                run.stages[k].push(d);
            }
        }
        run.totals.extend(this.iter().map(|d| d.as_secs_f64() * 1e3));
        Ok(median_ms(&this))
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
    fn start(python: &str, complexity: u8) -> Result<MediaPipe, BenchError> {
        let failed = |what: &str, e: std::io::Error| BenchError::MediaPipe(format!("{what}: {e}"));
        let mut child = Command::new(python)
            .arg("-c")
            .arg(MEDIAPIPE_TIMER)
            .arg("serve")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| failed(&format!("running {python} (the MediaPipe timer)"), e))?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(BenchError::MediaPipe("the MediaPipe timer has no stdin or stdout".into()));
        };
        let mut stdout = std::io::BufReader::new(stdout);
        // Wait for its imports (seconds of CPU) to finish before timing anything.
        let mut line = String::new();
        stdout.read_line(&mut line).map_err(|e| failed("reading the MediaPipe timer", e))?;
        if !line.contains("\"ready\"") {
            return Err(BenchError::MediaPipe(format!(
                "MediaPipe timer did not start (see its error above): {:?}",
                line.trim()
            )));
        }
        Ok(MediaPipe { complexity, child, stdin, stdout })
    }

    /// Times one pass (`whole`: reading and decoding each file included); returns every frame's ms.
    fn pass(&mut self, sc: &Scenario, whole: bool) -> Result<Vec<f64>, BenchError> {
        let failed = |what: &str, e: std::io::Error| BenchError::MediaPipe(format!("{what}: {e}"));
        let req = serde_json::json!({
            "mode": sc.mode(), "max_hands": sc.max_hands, "files": sc.files, "whole": whole,
            "model_complexity": self.complexity,
        });
        writeln!(self.stdin, "{req}").map_err(|e| failed("writing to the MediaPipe timer", e))?;
        self.stdin.flush().map_err(|e| failed("writing to the MediaPipe timer", e))?;
        let mut line = String::new();
        self.stdout.read_line(&mut line).map_err(|e| failed("reading the MediaPipe timer", e))?;
        if line.trim().is_empty() {
            return Err(BenchError::MediaPipe("MediaPipe timer stopped (see its error above)".into()));
        }
        #[derive(serde::Deserialize)]
        struct Times {
            times_ms: Vec<f64>,
        }
        serde_json::from_str::<Times>(&line)
            .map(|t| t.times_ms)
            .map_err(|e| BenchError::MediaPipe(format!("MediaPipe timing output {line:?}: {e}")))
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

impl Scenario {
    fn mode(&self) -> &'static str {
        if self.static_mode {
            "image"
        } else {
            "video"
        }
    }
}

/// The four scenarios on the given frames and photos.
fn scenarios(b: &HandsBench) -> Vec<Scenario> {
    let sc = |name, files, static_mode, max_hands, redetect_every, target| Scenario {
        name,
        files,
        static_mode,
        max_hands,
        redetect_every,
        target,
    };
    let max = b.perception.max_hands;
    let redetect = b.perception.redetect_every.unwrap_or(crate::DEFAULT_REDETECT_EVERY).max(1);
    vec![
        sc("tracking one hand (max_hands 1)", b.frames.clone(), false, 1, 1, 0.5),
        sc("image mode, hand present", b.photos.clone(), true, max, 1, 0.5),
        // A real frame with no hand in it (MediaPipe finds none), repeated.
        sc("no hand in view", vec![b.empty.clone(); 40], false, max, 1, 0.5),
        sc("max_hands 2, one hand in view", b.frames.clone(), false, 2, redetect, 0.3),
    ]
}

/// The rounds' ratios as (median, lowest, highest).
fn spread(ratios: &[f64]) -> (f64, f64, f64) {
    let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ratios.iter().copied().fold(0.0, f64::max);
    (quantile(ratios, 0.5), lo, hi)
}

/// Runs `bench hands`: the report's lines go to `emit` as they are measured, notes (LiteRT not
/// used, pinning refused) to `note`.
pub fn run(
    b: &HandsBench,
    emit: &mut dyn FnMut(&str),
    note: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
    // A report that could not be written is refused before minutes of measuring, not after.
    if let Some(r) = &b.report {
        diversign_core::files::check_new(&r.path, r.force)?;
    }
    let mut text = String::new();
    let mut both = |l: &str| {
        emit(l);
        text.push_str(l);
        text.push('\n');
    };
    measure(b, &mut both, note)?;
    if let Some(r) = &b.report {
        let head = format!(
            "# diversign bench hands\n\n- command: `{}`\n- finished: {}\n\n",
            r.command,
            super::machine::utc_now()
        );
        diversign_core::files::write_new(&r.path, format!("{head}{text}").as_bytes(), r.force)?;
        note(format!("report written to {}", r.path.display()));
    }
    Ok(())
}

/// The measurements of [`run`], each line to `emit` as it is made.
fn measure(
    b: &HandsBench,
    emit: &mut dyn FnMut(&str),
    note: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
    if b.photos.is_empty() || b.frames.is_empty() {
        return Err(BenchError::Input("no frames or no photos to benchmark".into()));
    }
    if !b.empty.is_file() {
        return Err(BenchError::Input(format!(
            "{}: no such file (the frame with no hand, --empty)",
            b.empty.display()
        )));
    }
    let scenarios = scenarios(b);
    let p = &b.perception;
    let backend =
        format!("{:?}", diversign_hands::resolve_backend(&p.models_dir(), p.backend)).to_lowercase();
    emit(&format!(
        "diversign bench hands — model {}, backend {backend}, {} thread(s) per model, re-detection every {} frame(s) in the two-hand scenario",
        p.model.name(),
        if backend == "tract" { 1 } else { p.threads() },
        p.redetect_every.unwrap_or(crate::DEFAULT_REDETECT_EVERY)
    ));
    emit("\nThe machine:\n");
    for (k, v) in super::machine::describe() {
        emit(&format!("- {k}: {v}"));
    }
    if let Some(t) = super::machine::temperature() {
        emit(&format!("- temperature at the start: {t:.1} °C"));
    }
    emit("");
    let rounds = b.rounds.max(1);
    emit(&format!(
        "{rounds} round(s) per scenario, each one pass of diversign then one of MediaPipe on the same decoded frames"
    ));
    emit("\n| scenario | frames × rounds | palm ran | diversign median ms | p90 | MediaPipe median ms | p90 | ratio (median of rounds) | rounds' range | models alone / MediaPipe | target |\n|---|---|---|---|---|---|---|---|---|---|---|");
    // MediaPipe runs the same models as ours: model_complexity 1 (full) or 0 (lite; with
    // lite-landmarks, MediaPipe's lite pair, whose palm detector is not ours).
    if b.mediapipe_python.is_some() && p.model == diversign_hands::ModelKind::LiteLandmarks {
        emit("(MediaPipe has no lite-landmarks pair: it runs its lite models, palm detector included)");
    }
    let mut mp = match &b.mediapipe_python {
        Some(py) => Some(MediaPipe::start(py, p.model.mediapipe_complexity())?),
        None => None,
    };
    let mut details = String::new();
    let mut failed = Vec::new();
    let (mut palm, mut landmark) = (0.0, 0.0);
    let mut outside = super::estimate::Outside::default();
    for sc in &scenarios {
        let StagesRow { text, missed, stages } = stages_row(b, sc, mp.as_mut(), &mut details, note)?;
        emit(&text);
        failed.extend(missed);
        // Palm detection runs on every frame in image mode; one hand's landmarks on every frame
        // while tracking one hand.
        if sc.static_mode {
            palm = stages[1];
            (outside.letterbox, outside.palm_decode) = (stages[0], stages[2]);
        } else if sc.max_hands == 1 {
            landmark = stages[4];
            (outside.crop, outside.post) = (stages[3], stages[5]);
        }
    }
    let measured = Some((palm, landmark));
    emit(details.trim_end_matches('\n'));
    // The whole process: files read from disk and decoded inside each frame's time, both sides.
    emit("\nWhole process: each frame's time includes reading its file and decoding it (diversign: its JPEG/PNG decoder; MediaPipe: cv2.imread + BGR→RGB)\n\n| scenario | diversign median ms | MediaPipe median ms | ratio (median of rounds) | rounds' range | models here / models in process()-only | decode share of ours |\n|---|---|---|---|---|---|---|");
    for sc in &scenarios {
        emit(&whole_process_row(b, sc, mp.as_mut(), note)?);
    }
    emit(&if b.mediapipe_python.is_none() {
        "\n(MediaPipe not timed: pass --mediapipe-python PATH, a Python with mediapipe==0.10.14)".to_string()
    } else if failed.is_empty() {
        "\nall ratio targets met".to_string()
    } else {
        format!("\nratio targets missed: {}", failed.join(", "))
    });
    // The benchmark is complete by now: an estimate that cannot be made is said, not an error.
    let outside = (std::env::consts::ARCH == "x86_64").then_some(outside);
    match super::estimate::pi_estimate(&b.perception, outside, measured) {
        Ok(e) => emit(e.trim_end()),
        Err(e) => emit(&format!("\n(no Raspberry Pi estimate: {e})")),
    }
    if let Some(t) = super::machine::temperature() {
        emit(&format!("\nTemperature at the end: {t:.1} °C"));
    }
    Ok(())
}

/// One row of the `process()`-only table.
struct StagesRow {
    /// The Markdown row.
    text: String,
    /// The scenario's name when it missed its ratio target.
    missed: Option<&'static str>,
    /// The stages' medians, ms, in [`STAGES`]' order.
    stages: [f64; 8],
}

/// One row of the `process()`-only table (and the scenario's stage medians into `details`).
fn stages_row(
    b: &HandsBench,
    sc: &Scenario,
    mut mp: Option<&mut MediaPipe>,
    details: &mut String,
    note: &mut dyn FnMut(String),
) -> Result<StagesRow, BenchError> {
    let mut ours = Ours::open(b, sc, note)?;
    let mut r = Run::default();
    let (mut mp_all, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..b.rounds.max(1) {
        let m_ours = ours.pass(&mut r, false)?;
        if let Some(m) = mp.as_deref_mut() {
            let t = m.pass(sc, false)?;
            ratios.push(m_ours / quantile(&t, 0.5));
            mp_all.extend(t);
        }
    }
    let mut missed = None;
    let (mps, mp90, ratio, range, floor) = if ratios.is_empty() {
        ("–".into(), "–".into(), "–".into(), "–".into(), "–".into())
    } else {
        let (q, lo, hi) = spread(&ratios);
        if q > sc.target {
            missed = Some(sc.name);
        }
        (
            format!("{:.2}", quantile(&mp_all, 0.5)),
            format!("{:.2}", quantile(&mp_all, 0.9)),
            format!("{q:.2} {}", if q <= sc.target { "✓" } else { "✗" }),
            format!("{lo:.2}–{hi:.2}"),
            // The floor: the two models alone, as a share of MediaPipe's time.
            format!("{:.2}", r.models_ms() / quantile(&mp_all, 0.5)),
        )
    };
    let row = format!(
        "| {} ({}) | {} × {} | {} | {:.2} | {:.2} | {mps} | {mp90} | {ratio} | {range} | {floor} | ≤ {} |",
        sc.name,
        sc.mode(),
        sc.files.len(),
        b.rounds.max(1),
        r.palm_frames,
        quantile(&r.totals, 0.5),
        quantile(&r.totals, 0.9),
        sc.target
    );
    details.push_str(&format!(
        "\n{}: per-stage medians, ms (decode {:.2} ms per image, not in the total; {} small-hand search windows in {} frames):\n",
        sc.name,
        ours.decode,
        r.search_windows,
        r.totals.len()
    ));
    for (n, v) in STAGES.iter().zip(r.stages.iter()) {
        details.push_str(&format!("  {n:<18} {:.3}\n", median_ms(v)));
    }
    details.push_str(&format!("  {:<18} {:.3}\n", "outside the stages", median_ms(&r.gap)));
    Ok(StagesRow { text: row, missed, stages: r.stages.each_ref().map(|v| median_ms(v)) })
}

/// One row of the whole-process table: files read and decoded inside each frame's time.
fn whole_process_row(
    b: &HandsBench,
    sc: &Scenario,
    mut mp: Option<&mut MediaPipe>,
    note: &mut dyn FnMut(String),
) -> Result<String, BenchError> {
    let mut ours = Ours::open(b, sc, note)?;
    let (mut whole, mut only) = (Run::default(), Run::default());
    let (mut mp_all, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..b.rounds.max(1) {
        ours.pass(&mut only, false)?;
        let m_ours = ours.pass(&mut whole, true)?;
        if let Some(m) = mp.as_deref_mut() {
            let t = m.pass(sc, true)?;
            ratios.push(m_ours / quantile(&t, 0.5));
            mp_all.extend(t);
        }
    }
    let total = quantile(&whole.totals, 0.5);
    let (mps, ratio, range) = if ratios.is_empty() {
        ("–".into(), "–".into(), "–".into())
    } else {
        let (q, lo, hi) = spread(&ratios);
        (format!("{:.2}", quantile(&mp_all, 0.5)), format!("{q:.2}"), format!("{lo:.2}–{hi:.2}"))
    };
    Ok(format!(
        "| {} ({}) | {total:.2} | {mps} | {ratio} | {range} | {:.2} ({:.2} / {:.2} ms) | {:.0} % |",
        sc.name,
        sc.mode(),
        whole.models_ms() / only.models_ms().max(1e-9),
        whole.models_ms(),
        only.models_ms(),
        100.0 * ours.decode / total.max(1e-9)
    ))
}
