//! `diversign underwater render|evaluate`: simulated underwater views of land photos, and how
//! perception fares on them with and without the conditioning (docs/underwater.md).

use crate::hands::PerceptionArgs;
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use diversign_core::image::RgbImage;
use diversign_eval::underwater::evaluate::{self, Plan, Variant};
use diversign_eval::underwater::outputs;
use diversign_eval::underwater::{self, View, Water};
use std::path::PathBuf;

/// `diversign underwater` subcommands.
#[derive(Subcommand, Debug)]
pub enum UnderwaterCmd {
    /// Turn land photos into SIMULATED underwater views (revised image formation model).
    Render(RenderArgs),
    /// Perception on SIMULATED underwater views of land photos: hands found, landmark error,
    /// gestures, false hands, per water type and range, conditioning off beside auto.
    Evaluate(Box<EvaluateArgs>),
}

/// The view's parameters besides water and range.
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Depth of the water the ambient light has come through, metres (0–60).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub depth: f32,
    /// Veiling light relative to the ambient light (0–4).
    #[arg(long, default_value_t = 0.8, allow_negative_numbers = true)]
    pub veil: f32,
    /// Shift of the veiling light's colour (−1–1): positive greener, negative bluer.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub veil_tint: f32,
    /// Scale on the water type's attenuation (0.25–4).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub attenuation: f32,
    /// Multiple of the default camera's sensor noise (shot 1e-3, read 2e-5).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub noise: f32,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl ViewArgs {
    /// The view at `water` and `range` with these parameters, checked.
    fn checked(&self, water: Water, range: f32) -> Result<View, diversign_eval::underwater::UnderwaterError> {
        let d = View::new(water, range);
        let v = View {
            depth_m: self.depth,
            veil: self.veil,
            veil_tint: self.veil_tint,
            attenuation: self.attenuation,
            shot_noise: d.shot_noise * self.noise,
            read_noise: d.read_noise * self.noise,
            seed: self.seed,
            ..d
        };
        v.check()?;
        Ok(v)
    }

    /// [`ViewArgs::checked`], a parameter out of range named by its flag.
    fn view(&self, water: Water, range: f32) -> Result<View> {
        if !(self.noise.is_finite() && (0.0..=50.0).contains(&self.noise)) {
            bail!(
                "--noise {}: must be in [0, 50] (a multiple of the default camera's sensor noise)",
                self.noise
            );
        }
        self.checked(water, range).map_err(|e| anyhow::anyhow!("--{e}"))
    }
}

/// Arguments of `diversign underwater render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Land photos (JPEG or PNG).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Jerlov water type: I, IA, IB, II, III (oceanic), 1C, 3C, 5C, 7C, 9C (coastal).
    #[arg(long, value_parser = parse_water)]
    pub water: Water,
    /// Camera-to-subject range, metres (0 < range ≤ 20).
    #[arg(long, allow_negative_numbers = true)]
    pub range: f32,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Output folder: one PNG per photo, named after it.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace files of an earlier render in --out.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `diversign underwater evaluate`.
#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// Land photos: files, or folders searched for .jpg/.jpeg/.png.
    #[arg(required = true)]
    pub photos: Vec<PathBuf>,
    /// Landmark CSVs whose `label` and `group` (source/file) name the gesture of each photo (for
    /// the gesture accuracy; photos without one count for hands only).
    #[arg(long, num_args = 1..)]
    pub labels: Vec<PathBuf>,
    /// Water types, comma-separated.
    #[arg(long, value_delimiter = ',', value_parser = parse_water, default_values = ["I", "IB", "1C", "3C"])]
    pub water: Vec<Water>,
    /// Ranges in metres, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1.0, 2.0, 3.0, 5.0])]
    pub ranges: Vec<f32>,
    /// Where the ablations run, TYPE:RANGE, comma-separated (empty: none).
    #[arg(long, value_delimiter = ',', default_values = ["IB:3", "I:2", "1C:2", "3C:2"])]
    pub ablate: Vec<String>,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Waters that differ from the defaults, one parameter at a time: `standard` (veil 0.4–1.6,
    /// veil tint ±0.5, attenuation ×0.8–1.2, blur 0–4 px/m, noise ×0.5–2, ambient after 0–15 m,
    /// gain up to 4–16×) or NAME=V1,V2,… (NAME: veil, veil-tint, attenuation, blur, noise, depth,
    /// gain); repeatable. Each runs at the --vary-at cells, beside the defaults.
    #[arg(long)]
    pub vary: Vec<String>,
    /// Where the --vary departures run, TYPE:RANGE, comma-separated.
    #[arg(long, value_delimiter = ',', default_values = ["IB:3", "I:2", "1C:2"])]
    pub vary_at: Vec<String>,
    /// Reference set of the gesture accuracy (default: the bundled one).
    #[arg(long)]
    pub refset: Option<PathBuf>,
    #[command(flatten)]
    pub gate: diversign_recognize::QualityGate,
    #[command(flatten)]
    pub perception: PerceptionArgs,
    /// Output folder (underwater.json, underwater.csv, report.md, views.jpg, views-auto.jpg).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the files of an earlier evaluation in --out.
    #[arg(long)]
    pub force: bool,
}

fn parse_water(s: &str) -> Result<Water, String> {
    s.parse::<Water>().map_err(|e| e.to_string())
}

/// Runs a `diversign underwater` subcommand.
pub fn run(c: UnderwaterCmd) -> Result<()> {
    match c {
        UnderwaterCmd::Render(a) => render_cmd(a),
        UnderwaterCmd::Evaluate(a) => evaluate_cmd(*a),
    }
}

fn render_cmd(a: RenderArgs) -> Result<()> {
    let view = a.view.view(a.water, a.range)?;
    diversign_core::files::out_dir(&a.out, a.force)?;
    outputs::render_files(&a.images, &view, &a.out, a.force, &mut |p| println!("{}", p.display()))?;
    eprintln!(
        "SIMULATED underwater views ({} at {} m; ambient light after {} m; veil {}): {} written to {}",
        a.water,
        a.range,
        a.view.depth,
        a.view.veil,
        a.images.len(),
        a.out.display()
    );
    Ok(())
}

fn evaluate_cmd(a: EvaluateArgs) -> Result<()> {
    if a.water.is_empty() || a.ranges.is_empty() {
        bail!("--water and --ranges need at least one value each");
    }
    let base = a.view.view(a.water[0], 1.0)?;
    for &r in &a.ranges {
        a.view.view(a.water[0], r).with_context(|| format!("--ranges {r}"))?;
    }
    let cells = |flag: &str, specs: &[String]| {
        specs
            .iter()
            .filter(|s| !s.is_empty())
            .map(|s| View::parse(s).map(|v| (v.water, v.range_m)).with_context(|| format!("{flag} {s:?}")))
            .collect::<Result<Vec<_>>>()
    };
    let ablate_at = cells("--ablate", &a.ablate)?;
    let depart_at = cells("--vary-at", &a.vary_at)?;
    let mut departures = Vec::new();
    for spec in &a.vary {
        departures.extend(underwater::departures(&base, spec).with_context(|| format!("--vary {spec:?}"))?);
    }
    if !departures.is_empty() {
        if depart_at.is_empty() {
            bail!("--vary needs at least one --vary-at cell");
        }
        departures.insert(0, underwater::Departure { name: "default".into(), view: base });
    }
    a.gate.check()?;
    diversign_core::files::out_dir(&a.out, a.force)?;
    let photos = outputs::photos(&a.photos, &a.labels)?;
    let vocab = diversign_core::Vocabulary::default_set();
    let refset = crate::refset::load_refset(a.refset.as_deref(), &vocab)?;
    let mut tracker = crate::hands::open(&a.perception, true, false)?;
    eprintln!(
        "SIMULATED underwater views of {} land photos ({} labelled), backend {}",
        photos.len(),
        photos.iter().filter(|p| p.label.is_some()).count(),
        tracker.backend_name()
    );
    let plan = Plan {
        waters: a.water.clone(),
        ranges: a.ranges.clone(),
        base,
        variants: Variant::compared(),
        ablations: Variant::ablations(),
        ablate_at,
        departures,
        depart_at,
        gate: a.gate,
    };
    let mut hands = Vec::new();
    let mut perceive = |img: &RgbImage,
                        fine: Option<&mut dyn diversign_core::image::LazyImage>|
     -> Result<Vec<evaluate::Seen>, String> {
        tracker.process_views(img, fine, &mut hands).map_err(|e| e.to_string())?;
        Ok(hands.iter().map(crate::hands::seen).collect())
    };
    let t0 = std::time::Instant::now();
    let e = evaluate::evaluate(&photos, &plan, refset.classifier(), &mut perceive, &mut |m| {
        eprintln!("  {m} ({:.0} s)", t0.elapsed().as_secs_f64())
    })
    .map_err(|e| anyhow::anyhow!(e))?;
    let view = |w, r| a.view.checked(w, r);
    let sheets = outputs::Sheets {
        photo: photos.first().map(|p| &p.image),
        waters: &a.water,
        ranges: &a.ranges,
        view: &view,
    };
    outputs::write(&a.out, &e, &sheets, a.force)?;
    println!("{}", evaluate::markdown(&e));
    eprintln!("results in {}", a.out.display());
    Ok(())
}
