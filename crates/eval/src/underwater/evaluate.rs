//! Perception on simulated underwater views of land photos, with and without the conditioning:
//! per water type and range, the hands found relative to land, the landmark error of the found
//! hands against their land landmarks, the recognizer's gesture accuracy relative to land, and the
//! hands reported in hand-free scenes (crops of the photos away from every hand), beside the same
//! on land. Everything here is a simulation (`super::render`); the numbers say how the
//! conditioning copes with the model's water, not with a real sea.

use super::{render, Departure, View, Water};
use diversign_core::image::{LazyImage, RgbImage};
use diversign_enhance::{Conditioner, Mode, Parts, Settings};
use diversign_recognize::{Classifier, Hand, HandQuality, Observation, Outcome, Prediction, QualityGate};
use serde::Serialize;

/// One hand's 21 landmarks, image-normalised as perception returns them.
pub type Landmarks = [[f32; 3]; 21];

/// One hand as perception reports it: its landmarks and what the landmark model says of them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seen {
    /// The landmarks.
    pub landmarks: Landmarks,
    /// The landmark model's scores.
    pub quality: HandQuality,
}

/// The landmarks of `seen`.
pub fn landmarks(seen: &[Seen]) -> Vec<Landmarks> {
    seen.iter().map(|s| s.landmarks).collect()
}

/// The recognizer's prediction on these hands of a `w × h` image, through the quality `gate`.
pub fn predict(cls: &Classifier, gate: &QualityGate, hands: &[Seen], w: u32, h: u32) -> Prediction {
    let obs = Observation {
        width: w,
        height: h,
        hands: hands.iter().map(|s| Hand { points: s.landmarks }).collect(),
    };
    let quality: Vec<HandQuality> = hands.iter().map(|s| s.quality).collect();
    cls.classify_with(&obs, &gate.judge_all(&obs, &quality))
}

/// A land photo to evaluate on.
pub struct Photo {
    /// Its name (a path).
    pub name: String,
    /// The picture.
    pub image: RgbImage,
    /// The gesture it shows, when known (a class of the recognizer, or another shape: then the
    /// right answer is `REJECT`).
    pub label: Option<String>,
}

/// A way of conditioning the views before perception.
#[derive(Clone, Debug)]
pub struct Variant {
    /// Its name in the tables.
    pub name: String,
    /// The conditioning mode.
    pub mode: Mode,
    /// Its settings.
    pub settings: Settings,
}

impl Variant {
    fn new(name: &str, mode: Mode, parts: Parts) -> Variant {
        Variant { name: name.into(), mode, settings: Settings { parts, ..Settings::default() } }
    }

    /// What the table compares: no conditioning (what MediaPipe does) and the default `auto`.
    pub fn compared() -> Vec<Variant> {
        vec![
            Variant::new("off", Mode::Off, Parts::default()),
            Variant::new("auto", Mode::Auto, Parts::default()),
        ]
    }

    /// The ablations: the conditioning with one part left out at a time.
    pub fn ablations() -> Vec<Variant> {
        let p = Parts::default();
        vec![
            Variant::new("no backscatter removal", Mode::On, Parts { backscatter: false, ..p }),
            Variant::new("no colour correction", Mode::On, Parts { colour: false, ..p }),
            Variant::new("no denoising (stretch only)", Mode::On, Parts { denoise: false, ..p }),
            Variant::new("no luma blur", Mode::On, Parts { luma_blur: false, ..p }),
            Variant::new(
                "no fine view (small hands in the composition)",
                Mode::On,
                Parts { fine_view: false, ..p },
            ),
            Variant::new("all parts (on)", Mode::On, p),
        ]
    }
}

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Water types.
    pub waters: Vec<Water>,
    /// Ranges, metres.
    pub ranges: Vec<f32>,
    /// The view's other parameters (depth, veil, noise, seed); its water and range are replaced.
    pub base: View,
    /// Variants of the main table.
    pub variants: Vec<Variant>,
    /// Variants of the ablation table.
    pub ablations: Vec<Variant>,
    /// Where the ablations run.
    pub ablate_at: Vec<(Water, f32)>,
    /// Waters that differ from the renderer's defaults, one parameter at a time.
    pub departures: Vec<Departure>,
    /// Where the departures run (with the main table's variants).
    pub depart_at: Vec<(Water, f32)>,
    /// The landmark-quality gate in front of the recognizer.
    pub gate: QualityGate,
}

/// One (water, range, variant) cell.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Row {
    /// Water type.
    pub water: String,
    /// Range, metres.
    pub range_m: f32,
    /// Variant.
    pub variant: String,
    /// The view's departure from the renderer's defaults (`default` for none).
    pub view: String,
    /// Hands found on land in these photos.
    pub land_hands: usize,
    /// Of those, found in the view (same hand: median landmark distance under half its size).
    pub found: usize,
    /// `found / land_hands`.
    pub found_rate: f64,
    /// Median of the found hands' mean landmark error against land, pixels.
    pub error_median_px: Option<f64>,
    /// 90th percentile of the same.
    pub error_p90_px: Option<f64>,
    /// Photos of a vocabulary gesture with a hand on land.
    pub gesture_photos: usize,
    /// Recognized right on land.
    pub gesture_land: usize,
    /// Recognized right in the view.
    pub gesture_view: usize,
    /// Labelled photos (other shapes included) recognized as another gesture in the view: a wrong
    /// command (every other miss is `REJECT` or no hand, which issues nothing).
    pub gesture_wrong: usize,
    /// `gesture_view / gesture_land`.
    pub gesture_vs_land: f64,
    /// Hand-free scenes.
    pub hand_free_scenes: usize,
    /// Hands reported in them on land.
    pub hand_free_land: usize,
    /// Hands reported in them in the view.
    pub hand_free_view: usize,
    /// Views that the conditioning changed (auto: judged underwater).
    pub conditioned: usize,
    /// Views.
    pub views: usize,
}

/// Land, before any water.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Land {
    /// Photos.
    pub photos: usize,
    /// Hands found.
    pub hands: usize,
    /// Photos of a vocabulary gesture with a hand, and those recognized right.
    pub gesture_photos: usize,
    /// See `gesture_photos`.
    pub gesture_right: usize,
    /// Hand-free scenes, and the hands reported in them.
    pub hand_free_scenes: usize,
    /// See `hand_free_scenes`.
    pub hand_free_hands: usize,
    /// Photos and hand-free scenes that `auto` would condition (0 keeps land exactly as it was).
    pub auto_conditioned: usize,
}

/// The whole evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// Says what these numbers are.
    pub note: &'static str,
    /// The view parameters besides water and range.
    pub view: View,
    /// Land.
    pub land: Land,
    /// The main table.
    pub rows: Vec<Row>,
    /// The ablations.
    pub ablations: Vec<Row>,
    /// The departures from the renderer's defaults.
    pub departures: Vec<Row>,
}

/// The note every output carries.
pub const NOTE: &str = "SIMULATED underwater views of real land photos (revised image formation model, Jerlov water types); not real underwater footage";

struct Scene {
    image: RgbImage,
    hands: Vec<Landmarks>,
    label: Option<String>,
    /// For a photo of a vocabulary gesture with a hand on land: whether land got it right.
    land_right: Option<bool>,
}

/// Pixel landmarks of a hand in a `w × h` image.
fn pixels(l: &Landmarks, w: u32, h: u32) -> [[f32; 2]; 21] {
    l.map(|p| [p[0] * w as f32, p[1] * h as f32])
}

/// The box of a hand's landmarks in a `w × h` image, pixels: x0, y0, x1, y1.
pub(crate) fn landmark_box(l: &Landmarks, w: u32, h: u32) -> [f32; 4] {
    pixels(l, w, h).iter().fold([f32::MAX, f32::MAX, f32::MIN, f32::MIN], |b, q| {
        [b[0].min(q[0]), b[1].min(q[1]), b[2].max(q[0]), b[3].max(q[1])]
    })
}

/// For each land hand, the mean landmark error (pixels) of the view hand that is the same hand.
pub(crate) fn matches(land: &[Landmarks], view: &[Landmarks], w: u32, h: u32) -> Vec<Option<f64>> {
    land.iter()
        .map(|a| {
            let pa = pixels(a, w, h);
            let (lo, hi) = pa.iter().fold(([f32::MAX; 2], [f32::MIN; 2]), |(lo, hi), p| {
                ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
            });
            let size = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt();
            view.iter()
                .filter_map(|b| {
                    let pb = pixels(b, w, h);
                    let mut d: Vec<f32> = pa
                        .iter()
                        .zip(&pb)
                        .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
                        .collect();
                    let mean = d.iter().sum::<f32>() as f64 / 21.0;
                    d.sort_by(f32::total_cmp);
                    (d[10] < 0.5 * size).then_some(mean)
                })
                .min_by(f64::total_cmp)
        })
        .collect()
}

/// What the recognizer makes of a photo's hands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// Its gesture (or `REJECT` for a shape outside the vocabulary).
    Right,
    /// `REJECT` or `NONE` for a gesture: a missed command, not a wrong one.
    Unsure,
    /// Another gesture: a wrong command.
    Wrong,
}

/// The recognizer's verdict (through the quality `gate`) on these hands for a photo labelled
/// `label`.
pub(crate) fn verdict(
    cls: &Classifier,
    gate: &QualityGate,
    label: &str,
    hands: &[Seen],
    w: u32,
    h: u32,
) -> Verdict {
    let known = cls.classes.iter().any(|c| c == label);
    match predict(cls, gate, hands, w, h).outcome {
        Outcome::Class(c) if cls.classes[c as usize] == label => Verdict::Right,
        Outcome::Class(_) => Verdict::Wrong,
        _ if known => Verdict::Unsure,
        _ => Verdict::Right,
    }
}

/// Whether the recognizer gets `label` right on these hands.
fn recognized(cls: &Classifier, gate: &QualityGate, label: &str, hands: &[Seen], w: u32, h: u32) -> bool {
    verdict(cls, gate, label, hands, w, h) == Verdict::Right
}

/// The largest 4:3 crop (at least 160 × 120) of `img` clear of every hand (each hand's box grown
/// by a fifth of its size and 20 px), if there is one.
pub(crate) fn hand_free_crop(img: &RgbImage, hands: &[Landmarks]) -> Option<RgbImage> {
    let (w, h) = (img.width as i64, img.height as i64);
    let boxes: Vec<[i64; 4]> = hands
        .iter()
        .map(|l| {
            let [x0, y0, x1, y1] = landmark_box(l, img.width, img.height);
            let m = 0.6 * (x1 - x0).max(y1 - y0) + 20.0;
            let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            [(cx - m) as i64, (cy - m) as i64, (cx + m) as i64, (cy + m) as i64]
        })
        .collect();
    for cw in [w * 3 / 4, w / 2, w * 3 / 8] {
        let ch = cw * 3 / 4;
        if cw < 160 || ch < 120 || ch > h {
            continue;
        }
        for y0 in (0..=h - ch).step_by(16) {
            for x0 in (0..=w - cw).step_by(16) {
                let clear = boxes.iter().all(|b| x0 + cw < b[0] || x0 > b[2] || y0 + ch < b[1] || y0 > b[3]);
                if clear {
                    let mut data = Vec::with_capacity((cw * ch * 3) as usize);
                    for y in y0..y0 + ch {
                        let s = ((y * w + x0) * 3) as usize;
                        data.extend_from_slice(&img.data[s..s + (cw * 3) as usize]);
                    }
                    return RgbImage::new(cw as u32, ch as u32, data).ok();
                }
            }
        }
    }
    None
}

fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    (!sorted.is_empty()).then(|| sorted[((sorted.len() - 1) as f64 * q).round() as usize])
}

/// Perception as the evaluation calls it: image-normalised landmarks of the hands in an image.
/// The second image, when there is one, is a finer view of the same frame (a noisy underwater
/// frame's stretch at full resolution, `Conditioner::condition_views`), made only if perception
/// asks for it, for small hands.
pub type Perceive<'a> = dyn FnMut(&RgbImage, Option<&mut dyn LazyImage>) -> Result<Vec<Seen>, String> + 'a;

/// `c` on `view`, then perception on what it made; whether it conditioned.
fn seen(c: &mut Conditioner, view: &RgbImage, perceive: &mut Perceive) -> Result<(bool, Vec<Seen>), String> {
    match c.condition_views(view) {
        Some((frame, mut fine)) => {
            Ok((true, perceive(frame, fine.as_mut().map(|f| f as &mut dyn LazyImage))?))
        }
        None => Ok((false, perceive(view, None)?)),
    }
}

/// Runs the evaluation. `perceive` finds hands in one image (image mode: each on its own);
/// `progress` hears one line per finished cell.
pub fn evaluate(
    photos: &[Photo],
    plan: &Plan,
    cls: &Classifier,
    perceive: &mut Perceive,
    progress: &mut dyn FnMut(&str),
) -> Result<Evaluation, String> {
    let mut auto = Conditioner::new(Mode::Auto);
    let mut land = Land { photos: photos.len(), ..Land::default() };
    let mut scenes = Vec::new();
    let mut free = Vec::new();
    for p in photos {
        let seen = perceive(&p.image, None)?;
        let hands = landmarks(&seen);
        land.hands += hands.len();
        land.auto_conditioned += auto.condition(&p.image).is_some() as usize;
        let land_right = match (&p.label, hands.is_empty()) {
            (Some(l), false) if cls.classes.contains(l) => {
                Some(recognized(cls, &plan.gate, l, &seen, p.image.width, p.image.height))
            }
            _ => None,
        };
        if let Some(r) = land_right {
            land.gesture_photos += 1;
            land.gesture_right += r as usize;
        }
        let crop = if hands.is_empty() { Some(p.image.clone()) } else { hand_free_crop(&p.image, &hands) };
        if let Some(c) = crop {
            let n = perceive(&c, None)?.len();
            land.hand_free_hands += n;
            land.auto_conditioned += auto.condition(&c).is_some() as usize;
            free.push((c, n));
        }
        scenes.push(Scene { image: p.image.clone(), hands, label: p.label.clone(), land_right });
    }
    land.hand_free_scenes = free.len();
    let mut rows = Vec::new();
    let default = Departure { name: "default".into(), view: plan.base };
    let ctx = Context { scenes: &scenes, free: &free, gate: &plan.gate, cls };
    for &water in &plan.waters {
        for &range in &plan.ranges {
            rows.extend(ctx.cell(&default, water, range, &plan.variants, perceive)?);
            progress(&format!("{water} at {range} m"));
        }
    }
    let mut ablations = Vec::new();
    for &(water, range) in &plan.ablate_at {
        ablations.extend(ctx.cell(&default, water, range, &plan.ablations, perceive)?);
        progress(&format!("ablations: {water} at {range} m"));
    }
    let mut departures = Vec::new();
    for d in &plan.departures {
        for &(water, range) in &plan.depart_at {
            departures.extend(ctx.cell(d, water, range, &plan.variants, perceive)?);
        }
        progress(&d.name);
    }
    Ok(Evaluation { note: NOTE, view: plan.base, land, rows, ablations, departures })
}

/// What every cell is evaluated on.
struct Context<'a> {
    scenes: &'a [Scene],
    free: &'a [(RgbImage, usize)],
    gate: &'a QualityGate,
    cls: &'a Classifier,
}

impl Context<'_> {
    /// The rows of one (water, range) of the view `base` for each variant: every photo and hand-free
    /// scene rendered once.
    fn cell(
        &self,
        base: &Departure,
        water: Water,
        range: f32,
        variants: &[Variant],
        perceive: &mut Perceive,
    ) -> Result<Vec<Row>, String> {
        let Context { scenes, free, gate, cls } = *self;
        let mut conds: Vec<Conditioner> =
            variants.iter().map(|v| Conditioner::with_settings(v.mode, v.settings)).collect();
        let mut rows: Vec<Row> = variants
            .iter()
            .map(|v| Row {
                water: water.to_string(),
                range_m: range,
                variant: v.name.clone(),
                view: base.name.clone(),
                ..Row::default()
            })
            .collect();
        let mut errors: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
        // Each view's seed follows from the plan's, the scene and the cell, so any one view can be
        // rendered again on its own.
        let seed = |i: usize, hand_free: bool| {
            base.view.seed
                ^ ((i as u64) << 20)
                ^ ((hand_free as u64) << 40)
                ^ ((range * 100.0) as u64) << 44
                ^ water as u64
        };
        for (i, s) in scenes.iter().enumerate() {
            if s.hands.is_empty() {
                continue;
            }
            let v = View { water, range_m: range, seed: seed(i, false), ..base.view };
            let view = render(&s.image, &v).map_err(|e| e.to_string())?;
            for (k, c) in conds.iter_mut().enumerate() {
                let (conditioned, hands) = seen(c, &view, perceive)?;
                let r = &mut rows[k];
                r.views += 1;
                r.conditioned += conditioned as usize;
                r.land_hands += s.hands.len();
                for e in
                    matches(&s.hands, &landmarks(&hands), s.image.width, s.image.height).into_iter().flatten()
                {
                    r.found += 1;
                    errors[k].push(e);
                }
                let Some(label) = &s.label else { continue };
                let v = verdict(cls, gate, label, &hands, s.image.width, s.image.height);
                r.gesture_wrong += (v == Verdict::Wrong) as usize;
                if let Some(right) = s.land_right {
                    r.gesture_photos += 1;
                    r.gesture_land += right as usize;
                    r.gesture_view += (v == Verdict::Right) as usize;
                }
            }
        }
        for (i, (img, n)) in free.iter().enumerate() {
            let v = View { water, range_m: range, seed: seed(i, true), ..base.view };
            let view = render(img, &v).map_err(|e| e.to_string())?;
            for (k, c) in conds.iter_mut().enumerate() {
                let (_, hands) = seen(c, &view, perceive)?;
                let r = &mut rows[k];
                r.hand_free_scenes += 1;
                r.hand_free_land += n;
                r.hand_free_view += hands.len();
            }
        }
        for (r, e) in rows.iter_mut().zip(errors.iter_mut()) {
            e.sort_by(f64::total_cmp);
            r.found_rate = r.found as f64 / r.land_hands.max(1) as f64;
            r.error_median_px = quantile(e, 0.5);
            r.error_p90_px = quantile(e, 0.9);
            r.gesture_vs_land = r.gesture_view as f64 / r.gesture_land.max(1) as f64;
        }
        Ok(rows)
    }
}

fn px(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{v:.1}"))
}

fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| water | range | conditioning | hands found / land | landmark error median (p90), px | gestures right / land | wrong gestures | hands in hand-free scenes (land) | views conditioned |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} m | {} | {:.2} ({}/{}) | {} ({}) | {:.2} ({}/{}) | {} | {} ({}) | {}/{} |\n",
            r.water,
            r.range_m,
            r.variant,
            r.found_rate,
            r.found,
            r.land_hands,
            px(r.error_median_px),
            px(r.error_p90_px),
            r.gesture_vs_land,
            r.gesture_view,
            r.gesture_land,
            r.gesture_wrong,
            r.hand_free_view,
            r.hand_free_land,
            r.conditioned,
            r.views
        ));
    }
    s
}

/// The departures as one table: a row per departure, a column per cell, each entry the hands found
/// / land and the gestures right / land of every variant after the first, then the first's found
/// (the unconditioned view) in brackets.
fn departure_table(rows: &[Row]) -> String {
    let mut cells: Vec<(String, f32)> = Vec::new();
    let mut views: Vec<&str> = Vec::new();
    let mut variants: Vec<&str> = Vec::new();
    for r in rows {
        if !cells.iter().any(|c| c.0 == r.water && c.1 == r.range_m) {
            cells.push((r.water.clone(), r.range_m));
        }
        if !views.contains(&r.view.as_str()) {
            views.push(&r.view);
        }
        if !variants.contains(&r.variant.as_str()) {
            variants.push(&r.variant);
        }
    }
    let mut s = String::from("| view |");
    for (w, r) in &cells {
        s.push_str(&format!(" {w} {r} m |"));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(cells.len()));
    s.push('\n');
    for v in views {
        s.push_str(&format!("| {v} |"));
        for (w, r) in &cells {
            let at = |variant: &str| {
                rows.iter().find(|x| x.view == v && x.variant == variant && &x.water == w && x.range_m == *r)
            };
            let mut e: Vec<String> = variants
                .iter()
                .skip(1)
                .filter_map(|k| at(k))
                .map(|x| format!("**{:.2}** · {:.2}", x.found_rate, x.gesture_vs_land))
                .collect();
            if let Some(x) = variants.first().and_then(|k| at(k)) {
                e.push(format!("({:.2})", x.found_rate));
            }
            s.push_str(&format!(" {} |", e.join(" ")));
        }
        s.push('\n');
    }
    s
}

/// The evaluation as Markdown: what was run, land, the main table, the ablations, the departures.
pub fn markdown(e: &Evaluation) -> String {
    let v = &e.view;
    let l = &e.land;
    let mut s = format!(
        "# Perception under water (simulated)\n\n**{}.** Views: ambient light after {} m of water, veil {}, shot noise {}, read noise {}, camera gain up to {}×, forward-scatter blur {} px/m (at 640 px), seed {}.\n\n",
        NOTE, v.depth_m, v.veil, v.shot_noise, v.read_noise, v.max_gain, v.blur_per_m, v.seed
    );
    s.push_str(&format!(
        "Land: {} photos, {} hands found; gestures right on {} of {} photos of a vocabulary gesture; {} hand(s) reported in {} hand-free scenes; `auto` conditions {} land image(s).\n\n",
        l.photos, l.hands, l.gesture_right, l.gesture_photos, l.hand_free_hands, l.hand_free_scenes, l.auto_conditioned
    ));
    s.push_str("Hands found: land hands whose view hand is the same hand (median landmark distance under half the hand's size). Landmark error: mean distance of the 21 landmarks to the land ones, in the photo's pixels. Gestures: the bundled recognizer on the view's hands, over the photos of a vocabulary gesture, relative to its score on land; wrong gestures: labelled photos (other shapes too) recognized as another gesture — a wrong command; every other miss is `REJECT` or no hand, which issues nothing.\n\n");
    s.push_str(&table(&e.rows));
    if !e.ablations.is_empty() {
        s.push_str(
            "\n## Ablations (each part of the conditioning left out in turn, conditioning forced on)\n\n",
        );
        s.push_str(&table(&e.ablations));
    }
    if !e.departures.is_empty() {
        s.push_str("\n## Waters that differ from the renderer's defaults (one parameter at a time)\n\nEach entry: **hands found / land** · gestures right / land with the conditioning (`auto`), then (hands found / land without it, as MediaPipe). Every row's other parameters are the defaults above.\n\n");
        s.push_str(&departure_table(&e.departures));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand_at(cx: f32, cy: f32, size: f32) -> Landmarks {
        let mut l = [[0.0f32; 3]; 21];
        for (i, p) in l.iter_mut().enumerate() {
            let a = i as f32 / 21.0 * std::f32::consts::TAU;
            *p = [cx + size * a.cos(), cy + size * a.sin(), 0.0];
        }
        l
    }

    #[test]
    fn a_hand_matches_only_itself() {
        let a = hand_at(0.3, 0.5, 0.1);
        let near = hand_at(0.305, 0.5, 0.1);
        let other = hand_at(0.7, 0.5, 0.1);
        let m = matches(&[a], &[other, near], 640, 480);
        assert_eq!(m.len(), 1);
        let e = m[0].expect("matched");
        assert!((e - 3.2).abs() < 0.01, "0.005 × 640 px: {e}");
        assert_eq!(matches(&[a], &[other], 640, 480), vec![None]);
    }

    #[test]
    fn a_hand_free_crop_avoids_the_hands() {
        let img = RgbImage::new(640, 480, vec![90; 640 * 480 * 3]).unwrap();
        let c = hand_free_crop(&img, &[hand_at(0.8, 0.5, 0.05)]).expect("room on the left");
        assert!(c.width >= 240 && c.width * 3 == c.height * 4, "{}×{}", c.width, c.height);
        // A hand in the middle of a small image leaves no 160 × 120 crop.
        let small = RgbImage::new(200, 150, vec![90; 200 * 150 * 3]).unwrap();
        assert!(hand_free_crop(&small, &[hand_at(0.5, 0.5, 0.1)]).is_none());
    }
}
