//! Image conditioning for water, before hand perception (docs/underwater.md).
//!
//! Under water a frame is the scene dimmed per colour channel with range, plus backscatter — a
//! veil of the water's colour, the same on everything at one range — plus noise that the camera's
//! gain has raised. Per channel that is close to an affine map of the scene in linear light, so
//! the conditioning inverts one: it subtracts each channel's black point (the veil) and stretches
//! the channel to a common white (the colour cast), both from robust quantiles of a 4 × 4
//! block-mean thumbnail. The stretch multiplies the noise, so when the frame is noisy the result
//! is composed at half resolution — luma from 2 × 2 means, blurred as much as the noise measured
//! in the frame asks, chroma from the thumbnail (colour noise averaged over 16 pixels) — and
//! scaled back up; a clean frame is only stretched, at full resolution. That blur, chosen for
//! hands at full size, wipes out a hand 20 px wide, so beside a noisy frame's composition the
//! conditioner offers its **fine view**, the stretch at full resolution lightly denoised (a blur
//! of 0.4 of the composition's σ), made only when
//! perception asks ([`Conditioner::condition_views`]): a small hand the composition loses is
//! looked for there (docs/perception.md). In a stream the frames are first averaged where the
//! scene holds still ([`temporal`]; never an image): the noise falls, and with it the blur the
//! frame asks for. Local contrast equalisation (CLAHE) and a
//! grey output were tried and lose hands (docs/underwater.md).
//!
//! [`Mode::Auto`] conditions only frames that look underwater (a red deficit together with a
//! coloured veil, or a strong red deficit; smoothed over a stream with hysteresis) and hands every
//! other frame on untouched, so land images are processed exactly as without conditioning.

pub mod blur;
pub mod temporal;
pub mod water;

use diversign_core::image::{linear_to_srgb, srgb_decode_table, LazyImage, PixelBox, RgbImage};
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// When to condition frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Mode {
    /// Only frames that look underwater (the default).
    #[default]
    Auto,
    /// Every frame.
    On,
    /// Never: frames go to perception as they are.
    Off,
}

impl Mode {
    /// The mode's name (`auto`, `on`, `off`).
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Auto => "auto",
            Mode::On => "on",
            Mode::Off => "off",
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An unknown conditioning mode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown enhance mode {0:?}: expected auto, on or off")]
pub struct UnknownMode(pub String);

impl FromStr for Mode {
    type Err = UnknownMode;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Mode::Auto, Mode::On, Mode::Off]
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| UnknownMode(s.into()))
    }
}

/// Which parts of the conditioning run (all by default; the others are ablations).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Parts {
    /// Subtract each channel's black point (the veil of backscatter).
    pub backscatter: bool,
    /// Stretch each channel to a common white (the colour cast); off: one gain for all three.
    pub colour: bool,
    /// On a noisy frame, compose at half resolution with the thumbnail's chroma (off: the
    /// stretch alone, at full resolution, whatever the noise).
    pub denoise: bool,
    /// Blur the half-resolution luma as much as the measured noise asks.
    pub luma_blur: bool,
    /// On a noisy frame, offer the stretch at full resolution beside the composition
    /// ([`Conditioner::condition_views`]): perception looks for small hands there, which the
    /// half-resolution blur wipes out.
    pub fine_view: bool,
}

impl Default for Parts {
    fn default() -> Self {
        Parts { backscatter: true, colour: true, denoise: true, luma_blur: true, fine_view: true }
    }
}

/// How a frame is judged to look underwater (thresholds on [`FrameStats`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Detect {
    /// A frame with `cast` below this, `haze` above `min_haze` and `dark` below
    /// `max_dark_veiled` (its darks not neutral) looks underwater.
    pub max_cast: f32,
    /// See `max_cast`.
    pub min_haze: f32,
    /// See `max_cast`.
    pub max_dark_veiled: f32,
    /// A frame with `cast` below this and `dark` below `max_dark` looks underwater whatever its
    /// haze (deep, clear water)…
    pub strong_cast: f32,
    /// See `strong_cast`.
    pub max_dark: f32,
    /// …and one with `cast` below this and `dark` below `max_dark_extreme`, whatever its haze.
    pub extreme_cast: f32,
    /// See `extreme_cast`.
    pub max_dark_extreme: f32,
    /// Frames darker than this (green and blue means, linear) are never judged.
    pub min_level: f32,
    /// Weight of a new frame in the stream's running evidence.
    pub smoothing: f32,
    /// The running evidence turns conditioning on at or above this…
    pub on_at: f32,
    /// …and off at or below this.
    pub off_at: f32,
}

impl Default for Detect {
    fn default() -> Self {
        // On the repository's land photos and frames the cast is ≥ 0.91; the generator's views
        // (docs/underwater.md) stay ≤ 0.85 from 1 m of range in every water type, with haze
        // ≥ 0.07 in all but the clearest oceanic water (which has the strong cast instead), and
        // their darkest 2 % tinted ≤ 0.82 (≤ 0.57 where the cast is under 0.6). Land photos in
        // front of a blue wall (docs/underwater.md "When auto says water") reach a cast of 0.32
        // but keep their darks near-neutral (a tint of 0.45 and more, 0.84 where the cast is
        // under 0.3); real underwater photos have casts of 0.01–0.4. Black (luma under 8) carries
        // no tint and is left out of it.
        Detect {
            max_cast: 0.84,
            min_haze: 0.06,
            max_dark_veiled: 0.9,
            strong_cast: 0.6,
            max_dark: 0.45,
            extreme_cast: 0.3,
            max_dark_extreme: 0.8,
            min_level: 0.01,
            smoothing: 0.2,
            on_at: 0.6,
            off_at: 0.4,
        }
    }
}

/// The conditioning's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Settings {
    /// Which parts run.
    pub parts: Parts,
    /// Quantile of each channel taken as its black point.
    pub black_quantile: f32,
    /// Quantile of each channel taken as its white point.
    pub white_quantile: f32,
    /// Linear level the white point is stretched to.
    pub white: f32,
    /// Largest gain of one channel.
    pub max_gain: f32,
    /// Luma blur σ (full-resolution pixels) = `luma_scale` · √(noise / `luma_ref`), at most
    /// `luma_max`; a frame asking for less than `noisy_at` is only stretched.
    pub luma_scale: f32,
    /// See `luma_scale`.
    pub luma_ref: f32,
    /// See `luma_scale`.
    pub luma_max: f32,
    /// See `luma_scale`.
    pub noisy_at: f32,
    /// Weight of a new frame's black and white points in a stream.
    pub param_smoothing: f32,
    /// The fine view's light denoising: a blur of σ this fraction of the composition's luma σ,
    /// at full resolution (0: the stretch alone). 0.4 by the development set (0.8 found fewer
    /// small hands; docs/perception.md "The fine view").
    pub fine_blur: f32,
    /// In a stream, frames averaged where the scene holds still, before the conditioning
    /// ([`temporal`]; 1: none). Images are never averaged.
    pub average_frames: u8,
    /// When a frame looks underwater.
    pub detect: Detect,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            parts: Parts::default(),
            black_quantile: 0.005,
            white_quantile: 0.995,
            white: 0.8,
            max_gain: 16.0,
            luma_scale: 0.6,
            luma_ref: 0.01,
            luma_max: 2.5,
            noisy_at: 0.7,
            param_smoothing: 0.5,
            fine_blur: 0.4,
            average_frames: 4,
            detect: Detect::default(),
        }
    }
}

/// Colour statistics of a frame (linear light, 0–1), from which it is judged.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FrameStats {
    /// Mean of each channel.
    pub mean: [f32; 3],
    /// Black point of each channel (low quantile).
    pub black: [f32; 3],
    /// White point of each channel (high quantile).
    pub white: [f32; 3],
    /// Red deficit: mean red over the larger of mean green and mean blue (≈ 1 on land).
    pub cast: f32,
    /// Veil: the larger green/blue black point over the larger green/blue white point.
    pub haze: f32,
    /// Tint of the darkest samples that are not black ([`DARK_SHARE`] of them, by luma): their
    /// mean red over the larger of their mean green and blue. Water veils the dark parts of a scene in its own
    /// blue-green; on land they stay near-neutral, whatever colour the wall behind is.
    pub dark: f32,
}

/// The share of a frame's samples that are not black, darkest first, whose tint is
/// [`FrameStats::dark`].
pub const DARK_SHARE: f32 = 0.02;
/// Samples of a luma (8-bit, as video codes it) under this are black: they carry no tint.
pub const DARK_FLOOR: usize = 8;

/// What the conditioning did with the last frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// The frame was conditioned.
    pub applied: bool,
    /// This frame on its own looks underwater.
    pub looks_underwater: bool,
    /// The stream's running evidence that it is underwater (0–1; the frame's own vote in image
    /// mode).
    pub evidence: f32,
    /// The frame's statistics.
    pub stats: FrameStats,
    /// Black points subtracted (linear), when applied.
    pub black: [f32; 3],
    /// Gains applied, when applied.
    pub gain: [f32; 3],
    /// Noise of the stretched luma, σ in 0–1 units at full resolution.
    pub noise: f32,
    /// σ of the luma blur in full-resolution pixels (0: none).
    pub luma_sigma: f32,
    /// The frame was composed at half resolution (noisy) rather than only stretched.
    pub half_resolution: bool,
    /// A fine view was offered beside it ([`Conditioner::condition_views`]).
    pub fine: bool,
    /// In a stream, the share of the frame conditioned from an average of frames (where the
    /// scene held still; [`Settings::average_frames`]).
    pub averaged: f32,
}

/// Rec. 709 luma weights × 256 (applied to gamma-encoded values, as video luma is).
const LUMA16: [u32; 3] = [54, 183, 19];
/// Side of the thumbnail's blocks.
const BLOCK: usize = 4;

/// Per-channel histograms of 8-bit (sRGB) levels, and the colour of the samples by their luma.
struct Histogram {
    counts: [[u32; 256]; 3],
    n: u64,
    /// Per luma level (0–255): samples, and their summed 8-bit levels per channel.
    by_luma: [(u32, [u32; 3]); 256],
}

impl Histogram {
    fn new() -> Histogram {
        Histogram { counts: [[0; 256]; 3], n: 0, by_luma: [(0, [0; 3]); 256] }
    }

    /// Counts one sample in the channels' histograms only (its colour by luma left out: the
    /// stretch's statistics do not need it).
    #[inline]
    fn add_levels(&mut self, r: u8, g: u8, b: u8) {
        self.counts[0][r as usize] += 1;
        self.counts[1][g as usize] += 1;
        self.counts[2][b as usize] += 1;
        self.n += 1;
    }

    #[inline]
    fn add(&mut self, r: u8, g: u8, b: u8) {
        self.add_levels(r, g, b);
        let y = (LUMA16[0] * r as u32 + LUMA16[1] * g as u32 + LUMA16[2] * b as u32) >> 8;
        let e = &mut self.by_luma[y.min(255) as usize];
        e.0 += 1;
        e.1[0] += r as u32;
        e.1[1] += g as u32;
        e.1[2] += b as u32;
    }

    /// The tint of the darkest `q` of the samples (by luma) that are not black: their mean red
    /// over the larger of their mean green and blue, in linear light. Black samples (luma under
    /// [`DARK_FLOOR`]: letterbox bars, a housing's vignette, a black wetsuit, crushed video
    /// blacks) carry no tint and are left out; 1 (neutral) when nothing else is dark.
    fn dark_tint(&self, q: f32, dec: &[f32; 256]) -> f32 {
        let lit: u64 = self.by_luma[DARK_FLOOR..].iter().map(|(k, _)| *k as u64).sum();
        let want = ((q as f64 * lit as f64).ceil() as u64).max(1);
        let (mut n, mut sum) = (0u64, [0u64; 3]);
        for (k, s) in self.by_luma[DARK_FLOOR..].iter() {
            if n >= want {
                break;
            }
            n += *k as u64;
            for c in 0..3 {
                sum[c] += s[c] as u64;
            }
        }
        let lin = sum.map(|v| dec[((v as f64 / n.max(1) as f64).round() as usize).min(255)]);
        let gb = lin[1].max(lin[2]);
        if gb > 1e-3 {
            lin[0] / gb
        } else {
            1.0
        }
    }

    /// The level below which a fraction `q` of the samples of channel `c` lie.
    fn quantile(&self, c: usize, q: f32) -> u8 {
        let target = (q.clamp(0.0, 1.0) as f64 * self.n as f64).ceil().max(1.0) as u64;
        let mut acc = 0u64;
        for (i, &k) in self.counts[c].iter().enumerate() {
            acc += k as u64;
            if acc >= target {
                return i as u8;
            }
        }
        255
    }

    fn stats(&self, s: &Settings, dec: &[f32; 256]) -> FrameStats {
        let n = self.n.max(1) as f64;
        let mean = [0, 1, 2].map(|c| {
            (self.counts[c].iter().zip(dec).map(|(&k, &d)| k as f64 * d as f64).sum::<f64>() / n) as f32
        });
        let black = [0, 1, 2].map(|c| dec[self.quantile(c, s.black_quantile) as usize]);
        let white = [0, 1, 2].map(|c| dec[self.quantile(c, s.white_quantile) as usize]);
        let gb = mean[1].max(mean[2]);
        FrameStats {
            mean,
            black,
            white,
            cast: if gb > 0.0 { mean[0] / gb } else { 1.0 },
            haze: black[1].max(black[2]) / white[1].max(white[2]).max(1e-4),
            dark: self.dark_tint(DARK_SHARE, dec),
        }
    }
}

impl Detect {
    /// Whether a frame with these statistics looks underwater: a red deficit with a veil, a
    /// strong red deficit with darks tinted as water tints them, or a red deficit no land scene
    /// shows with darks that are not neutral.
    pub fn looks_underwater(&self, s: &FrameStats) -> bool {
        s.mean[1].max(s.mean[2]) >= self.min_level
            && ((s.cast < self.max_cast && s.haze > self.min_haze && s.dark < self.max_dark_veiled)
                || (s.cast < self.strong_cast && s.dark < self.max_dark)
                || (s.cast < self.extreme_cast && s.dark < self.max_dark_extreme))
    }
}

/// The conditioning of a stream of frames or of independent images: decides per frame whether to
/// condition (by its [`Mode`]) and does it, keeping its buffers from frame to frame.
///
/// Arranged for speed (docs/performance.md): a conditioned frame is read once at full resolution
/// (into 2 × 2 sums, from which its statistics and its noise come) and its output is made either
/// whole ([`Conditioner::condition`]) or only where perception reads it
/// ([`Conditioner::condition_frame`]: a tracked hand's crop), in tiles, the same pixels either
/// way. Everything between runs on half- and quarter-resolution planes, the per-channel stretch
/// is one table per channel, and no buffer is allocated once the frame size is known.
pub struct Conditioner {
    mode: Mode,
    settings: Settings,
    stream: bool,
    evidence: Option<f32>,
    on: bool,
    params: Option<([f32; 3], [f32; 3])>,
    decode: [f32; 256],
    bufs: Buffers,
    out: RgbImage,
    /// The frame's stretch table, and how its output is made.
    table: [[u8; 256]; 3],
    plan: Plan,
    /// The output's tiles made on this frame.
    tiles: Tiles,
    /// A noisy frame's fine view, and its tiles made.
    fine: RgbImage,
    fine_tiles: Tiles,
    fine_scratch: (Vec<f32>, Vec<f32>),
    /// A stream's running average, and whether this frame is conditioned from it.
    average: temporal::Average,
    /// Where the tracked hands are expected ([`Conditioner::set_follow`]).
    follow: Vec<PixelBox>,
    averaged: bool,
    averaging: bool,
    check: bool,
    /// The size of the frame last prepared.
    src_size: (u32, u32),
    report: Report,
}

/// How a conditioned frame's output is made from the frame (decided by its noise).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Plan {
    /// The stretch alone, at full resolution.
    Clean,
    /// Composed at half resolution (`hw × hh`) from the blurred luma (with `Buffers::kernel`
    /// when `blur`) and the thumbnail's (`tw × th`) chroma.
    Noisy { half: (usize, usize), thumb: (usize, usize), blur: bool },
}

/// Side, in output pixels, of the tiles a lazily made image is made in.
pub const TILE: usize = 32;

/// Which tiles of an image have been made on this frame.
#[derive(Default)]
struct Tiles {
    cols: usize,
    done: Vec<bool>,
    all: bool,
    /// The tiles [`Tiles::claim`] found to make: their pixel ranges (columns, rows).
    todo: Vec<[usize; 4]>,
}

impl Tiles {
    /// Nothing made yet, for a `w × h` image.
    fn reset(&mut self, w: usize, h: usize) {
        self.cols = w.div_ceil(TILE);
        self.done.clear();
        self.done.resize(self.cols * h.div_ceil(TILE), false);
        self.all = false;
    }

    /// The tiles of a `w × h` image that meet `boxes` and are not made yet into `todo`, each
    /// marked made.
    fn claim(&mut self, boxes: &[PixelBox], w: usize, h: usize) {
        let todo = &mut self.todo;
        todo.clear();
        if self.all {
            return;
        }
        for b in boxes {
            let (x1, y1) = ((b.x1 as usize).min(w), (b.y1 as usize).min(h));
            let (x0, y0) = (b.x0 as usize, b.y0 as usize);
            if x0 >= x1 || y0 >= y1 {
                continue;
            }
            for ty in y0 / TILE..y1.div_ceil(TILE) {
                let row_start = todo.len();
                for tx in x0 / TILE..x1.div_ceil(TILE) {
                    let Some(d) = self.done.get_mut(ty * self.cols + tx) else { continue };
                    if !*d {
                        *d = true;
                        let t = [tx * TILE, ((tx + 1) * TILE).min(w), ty * TILE, ((ty + 1) * TILE).min(h)];
                        // Tiles side by side are one run, and runs of the same columns one
                        // above the other one rectangle: long rows, and the blur's margin
                        // paid once.
                        match todo.last_mut() {
                            Some(l) if l[2] == t[2] && l[3] == t[3] && l[1] == t[0] => l[1] = t[1],
                            _ => todo.push(t),
                        }
                    }
                }
                // One run made on this row, with the columns of the rectangle above it: joined.
                if todo.len() == row_start + 1 && row_start > 0 {
                    let (r, above) = (todo[row_start], todo[row_start - 1]);
                    if above[0] == r[0] && above[1] == r[1] && above[3] == r[2] {
                        todo[row_start - 1][3] = r[3];
                        todo.pop();
                    }
                }
            }
        }
    }
}

/// A conditioned frame ([`Conditioner::condition_frame`]), made where it is read: the whole of it
/// on [`LazyImage::get`], the tiles that meet the boxes asked for on [`LazyImage::regions`] — the
/// same pixels either way.
pub struct Conditioned<'a> {
    src: &'a RgbImage,
    table: &'a [[u8; 256]; 3],
    plan: Plan,
    bufs: &'a mut Buffers,
    out: &'a mut RgbImage,
    tiles: &'a mut Tiles,
}

impl LazyImage for Conditioned<'_> {
    fn size(&self) -> (u32, u32) {
        (self.out.width, self.out.height)
    }

    fn get(&mut self) -> &RgbImage {
        ensure_whole(self.src, self.table, self.plan, self.bufs, self.out, self.tiles);
        self.out
    }

    fn regions(&mut self, boxes: &[PixelBox]) -> &RgbImage {
        let (w, h) = (self.out.width as usize, self.out.height as usize);
        self.tiles.claim(boxes, w, h);
        for &t in &self.tiles.todo {
            match self.plan {
                Plan::Clean => stretch_tile(self.src, self.table, t, self.out),
                Plan::Noisy { half, thumb, blur } => compose_tile(self.bufs, half, thumb, blur, t, self.out),
            }
        }
        self.out
    }
}

/// The fine view of a noisy frame ([`Conditioner::condition_views`]): the frame's stretch at full
/// resolution, lightly denoised ([`Settings::fine_blur`]) instead of composed, made when first
/// asked for — the whole of it (the search's windows; with the light blur, always whole), or,
/// without the blur, the tiles a small hand's crop reads — so a frame whose hands need no second
/// look does not pay the pass over the frame.
pub struct Fine<'a> {
    src: &'a RgbImage,
    table: &'a [[u8; 256]; 3],
    out: &'a mut RgbImage,
    tiles: &'a mut Tiles,
    /// σ of its light blur, full-resolution pixels (0: none), and the blur's scratch planes.
    sigma: f32,
    scratch: &'a mut (Vec<f32>, Vec<f32>),
}

impl LazyImage for Fine<'_> {
    fn size(&self) -> (u32, u32) {
        (self.src.width, self.src.height)
    }

    fn get(&mut self) -> &RgbImage {
        if !self.tiles.all {
            stretch_into(self.src, self.table, self.out);
            if self.sigma > 0.0 {
                // Each channel blurred (the noise is in all three), as floats.
                let (w, h) = (self.out.width as usize, self.out.height as usize);
                let (plane, tmp) = &mut *self.scratch;
                plane.resize(w * h, 0.0);
                for c in 0..3 {
                    for (p, v) in plane.iter_mut().zip(self.out.data.iter().skip(c).step_by(3)) {
                        *p = *v as f32;
                    }
                    blur::gaussian(plane, w, h, self.sigma, tmp);
                    for (v, p) in self.out.data.iter_mut().skip(c).step_by(3).zip(plane.iter()) {
                        *v = level(*p);
                    }
                }
            }
            self.tiles.all = true;
        }
        self.out
    }

    fn regions(&mut self, boxes: &[PixelBox]) -> &RgbImage {
        if self.sigma > 0.0 {
            return self.get();
        }
        let (w, h) = (self.out.width as usize, self.out.height as usize);
        self.tiles.claim(boxes, w, h);
        for &t in &self.tiles.todo {
            stretch_tile(self.src, self.table, t, self.out);
        }
        self.out
    }
}

/// Working memory, kept from frame to frame.
#[derive(Default)]
struct Buffers {
    /// Two full-resolution rows summed.
    pair: Vec<u16>,
    /// Half resolution: 2 × 2 sums (0–1020) per channel, interleaved.
    half: Vec<u16>,
    /// Quarter resolution: 4 × 4 means, interleaved.
    thumb: Vec<u8>,
    /// Per channel, the stretched luma's share of each 2 × 2 sum (0–1020).
    sums: [Vec<f32>; 3],
    /// Half-resolution luma of the stretched frame, 0–255 (blurred in place when made whole).
    luma: Vec<f32>,
    /// The luma blur's taps (half-resolution pixels).
    kernel: Vec<f32>,
    /// Scratch for the blur.
    tmp: Vec<f32>,
    /// A tile's blurred luma.
    tile: Vec<f32>,
    /// Scratch for the upscale: one row.
    row: Vec<f32>,
    /// Chroma planes at quarter and at half resolution.
    chroma: [Vec<f32>; 3],
    chroma_half: [Vec<f32>; 3],
    /// A tile row's chroma, per channel.
    chroma_row: [Vec<f32>; 3],
    /// One output row, per channel.
    planes: [Vec<u8>; 3],
}

/// Luma of an 8-bit RGB triple, 0–255.
fn luma(p: [f32; 3]) -> f32 {
    (LUMA16[0] as f32 * p[0] + LUMA16[1] as f32 * p[1] + LUMA16[2] as f32 * p[2]) * (1.0 / 256.0)
}

/// Row `y` of an image of `n` rows scaled up twice (centres aligned): the two source rows and the
/// quarters of weight the second gets (0, 1 or 3).
fn double_row(n: usize, y: usize) -> (usize, usize, u16) {
    if y == 0 || y >= 2 * n - 1 {
        let j = if y == 0 { 0 } else { n - 1 };
        (j, j, 0)
    } else if y % 2 == 1 {
        ((y - 1) / 2, y.div_ceil(2), 1)
    } else {
        (y / 2 - 1, y / 2, 3)
    }
}

/// Scales the plane `src` (`sw × sh`) up twice into `dst` (`2sw × 2sh`), bilinearly with centres
/// aligned; `tmp` is scratch.
fn double_plane(src: &[f32], sw: usize, sh: usize, dst: &mut Vec<f32>, tmp: &mut Vec<f32>) {
    let (dw, dh) = (2 * sw, 2 * sh);
    dst.resize(dw * dh, 0.0);
    tmp.resize(sw, 0.0);
    for (y, row) in dst.chunks_exact_mut(dw).enumerate() {
        let (j0, j1, q) = double_row(sh, y);
        let f = q as f32 * 0.25;
        for ((t, &a), &b) in
            tmp.iter_mut().zip(&src[j0 * sw..(j0 + 1) * sw]).zip(&src[j1 * sw..(j1 + 1) * sw])
        {
            *t = a + f * (b - a);
        }
        row[0] = tmp[0];
        row[dw - 1] = tmp[sw - 1];
        for ((o, &c), &n) in row[1..dw - 1].chunks_exact_mut(2).zip(&tmp[..sw - 1]).zip(&tmp[1..]) {
            o[0] = 0.75 * c + 0.25 * n;
            o[1] = 0.25 * c + 0.75 * n;
        }
    }
}

/// [`double_plane`]'s value at column `x` of a doubled row, from `t`, the row's values before
/// the horizontal doubling (`sw` of them), bit for bit.
#[inline(always)]
fn doubled_x(t: impl Fn(usize) -> f32, sw: usize, x: usize) -> f32 {
    if x == 0 {
        t(0)
    } else if x == 2 * sw - 1 {
        t(sw - 1)
    } else if x % 2 == 1 {
        let m = (x - 1) / 2;
        0.75 * t(m) + 0.25 * t(m + 1)
    } else {
        let m = x / 2 - 1;
        0.25 * t(m) + 0.75 * t(m + 1)
    }
}

/// The stretched luma of half-resolution pixels `x0..x1` of row `y`, from the 2 × 2 sums.
fn luma_span(b: &mut Buffers, hw: usize, y: usize, (x0, x1): (usize, usize)) {
    let [l0, l1, l2] = &b.sums;
    let half = &b.half[(y * hw + x0) * 3..(y * hw + x1) * 3];
    for (o, p) in b.luma[y * hw + x0..y * hw + x1].iter_mut().zip(half.chunks_exact(3)) {
        *o = l0[p[0] as usize] + l1[p[1] as usize] + l2[p[2] as usize];
    }
}

/// The whole conditioned frame into `out`, as `plan` says.
fn make_whole(src: &RgbImage, table: &[[u8; 256]; 3], plan: Plan, b: &mut Buffers, out: &mut RgbImage) {
    match plan {
        Plan::Clean => stretch_into(src, table, out),
        Plan::Noisy { half: (hw, hh), thumb: (tw, th), blur } => {
            for y in 0..hh {
                luma_span(b, hw, y, (0, hw));
            }
            if blur {
                blur::convolve(&mut b.luma, hw, hh, &b.kernel, &mut b.tmp);
            }
            for c in 0..3 {
                double_plane(&b.chroma[c], tw, th, &mut b.chroma_half[c], &mut b.row);
            }
            // Luma + chroma → the output, at half resolution (normalised coordinates are those
            // of the input).
            compose(&b.luma, &b.chroma_half, (hw, hh), (tw, th), &mut b.planes, out);
        }
    }
}

/// [`make_whole`], unless `tiles` says the whole output is made already on this frame.
fn ensure_whole(
    src: &RgbImage,
    table: &[[u8; 256]; 3],
    plan: Plan,
    b: &mut Buffers,
    out: &mut RgbImage,
    tiles: &mut Tiles,
) {
    if !tiles.all {
        make_whole(src, table, plan, b, out);
        tiles.all = true;
    }
}

/// The stretch of tile `[x0, x1, y0, y1]` of `src` into `out` (the frame's size).
fn stretch_tile(src: &RgbImage, table: &[[u8; 256]; 3], [x0, x1, y0, y1]: [usize; 4], out: &mut RgbImage) {
    let w = src.width as usize;
    let [t0, t1, t2] = table;
    for y in y0..y1 {
        let (i, j) = ((y * w + x0) * 3, (y * w + x1) * 3);
        for (o, v) in out.data[i..j].chunks_exact_mut(3).zip(src.data[i..j].chunks_exact(3)) {
            o[0] = t0[v[0] as usize];
            o[1] = t1[v[1] as usize];
            o[2] = t2[v[2] as usize];
        }
    }
}

/// Tile `[x0, x1, y0, y1]` of a noisy frame's composition into `out` (`hw × hh`), bit for bit
/// as [`make_whole`] makes it: the stretched luma around the tile, blurred there
/// ([`blur::convolve_region`]), plus the thumbnail's chroma scaled up ([`doubled_x`]).
fn compose_tile(
    b: &mut Buffers,
    (hw, hh): (usize, usize),
    (tw, th): (usize, usize),
    blur: bool,
    [x0, x1, y0, y1]: [usize; 4],
    out: &mut RgbImage,
) {
    let r = if blur { b.kernel.len() / 2 } else { 0 };
    let xs = (x0.saturating_sub(r), (x1 + r).min(hw));
    for y in y0.saturating_sub(r)..(y1 + r).min(hh) {
        luma_span(b, hw, y, xs);
    }
    if blur {
        let scratch = (&mut b.tmp, &mut b.row);
        blur::convolve_region(&b.luma, hw, hh, &b.kernel, (x0, x1), (y0, y1), scratch, &mut b.tile);
    } else {
        b.tile.clear();
        for y in y0..y1 {
            b.tile.extend_from_slice(&b.luma[y * hw + x0..y * hw + x1]);
        }
    }
    let (cw, ch) = (2 * tw, 2 * th);
    let n = x1 - x0;
    // The thumbnail columns the tile's chroma comes from (a superset).
    let (cx0, cx1) = (x0.min(cw - 1), (x1 - 1).min(cw - 1));
    let (m0, m1) = (cx0.saturating_sub(2) / 2, cx1.div_ceil(2).min(tw - 1));
    for (y, lrow) in (y0..y1).zip(b.tile.chunks_exact(n)) {
        let (j0, j1, q) = double_row(th, y.min(ch - 1));
        let f = q as f32 * 0.25;
        for (c, crow) in b.chroma_row.iter_mut().enumerate() {
            let src = &b.chroma[c];
            b.row.clear();
            b.row.extend((m0..=m1).map(|j| {
                let (a, v) = (src[j0 * tw + j], src[j1 * tw + j]);
                a + f * (v - a)
            }));
            let row = &b.row;
            crow.clear();
            crow.extend((x0..x1).map(|x| doubled_x(|j| row[j - m0], tw, x.min(cw - 1))));
        }
        let o = &mut out.data[(y * hw + x0) * 3..(y * hw + x1) * 3];
        let [c0, c1, c2] = &b.chroma_row;
        for ((((o, &l), &r), &g), &bl) in o.chunks_exact_mut(3).zip(lrow).zip(c0).zip(c1).zip(c2) {
            o[0] = level(l + r);
            o[1] = level(l + g);
            o[2] = level(l + bl);
        }
    }
}

impl Conditioner {
    /// A conditioner with the default settings. Images are independent until
    /// [`Conditioner::set_stream`] says they are a stream.
    pub fn new(mode: Mode) -> Conditioner {
        Conditioner::with_settings(mode, Settings::default())
    }

    /// A conditioner with the given settings.
    pub fn with_settings(mode: Mode, settings: Settings) -> Conditioner {
        Conditioner {
            mode,
            settings,
            stream: false,
            evidence: None,
            on: false,
            params: None,
            decode: srgb_decode_table(),
            bufs: Buffers::default(),
            out: RgbImage { width: 1, height: 1, data: vec![0; 3] },
            table: [[0; 256]; 3],
            plan: Plan::Clean,
            tiles: Tiles::default(),
            fine: RgbImage { width: 1, height: 1, data: vec![0; 3] },
            fine_tiles: Tiles::default(),
            fine_scratch: (Vec::new(), Vec::new()),
            average: temporal::Average::default(),
            follow: Vec::new(),
            averaged: false,
            averaging: true,
            check: false,
            src_size: (0, 0),
            report: Report::default(),
        }
    }

    /// Frames are a stream (a video, a camera): the decision and the black and white points are
    /// smoothed from frame to frame. Otherwise every image is judged and conditioned on its own.
    pub fn set_stream(&mut self, stream: bool) {
        self.stream = stream;
        self.reset();
    }

    /// Whether a stream's next frames are averaged ([`Settings::average_frames`]; on unless
    /// said): perception turns it off while every hand it wants is tracked and none is small,
    /// and the average starts again when it is turned back on.
    pub fn set_averaging(&mut self, on: bool) {
        if !on && self.averaging {
            self.average.reset();
        }
        self.averaging = on;
    }

    /// Where perception expects its tracked hands in the next frame (boxes in the frame's
    /// pixels): a stream's average follows what moves inside each on its own, so a moving hand
    /// stays averaged (`temporal::Average::push_following`).
    pub fn set_follow(&mut self, regions: &[PixelBox]) {
        self.follow.clear();
        self.follow.extend_from_slice(regions);
    }

    /// Forgets the stream's history (a new clip, or after a bad frame).
    pub fn reset(&mut self) {
        self.evidence = None;
        self.on = false;
        self.params = None;
        self.average.reset();
    }

    /// For checks of a reader of [`Conditioner::condition_frame`]: every pixel of a lazily made
    /// frame (and fine view) starts magenta, so a reader that samples outside the regions it
    /// asked for sees something else than the whole frame would have shown it.
    pub fn check_regions(&mut self, on: bool) {
        self.check = on;
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// What happened to the last frame.
    pub fn report(&self) -> &Report {
        &self.report
    }

    /// The last conditioned frame as far as it was made (meaningful when the last report says
    /// `applied`; whole after [`Conditioner::condition`]).
    pub fn last(&self) -> &RgbImage {
        &self.out
    }

    /// Makes the last conditioned frame whole, for a picture of it (`img`: the frame it was
    /// conditioned from; after [`Conditioner::condition_frame`] only the regions asked for were
    /// made): whether [`Conditioner::last`] is now the whole conditioned frame — false when the
    /// last frame was not conditioned or `img` is not its size.
    pub fn complete(&mut self, img: &RgbImage) -> bool {
        if !self.report.applied || (img.width, img.height) != self.src_size {
            return false;
        }
        let img = if self.averaged { self.average.image() } else { img };
        ensure_whole(img, &self.table, self.plan, &mut self.bufs, &mut self.out, &mut self.tiles);
        true
    }

    /// Conditions `img` when its mode says so: `Some` with the conditioned frame, `None` when the
    /// frame is to be used as it is (mode off, a frame that does not look underwater under auto,
    /// or one smaller than 8 × 8 pixels).
    pub fn condition(&mut self, img: &RgbImage) -> Option<&RgbImage> {
        (self.condition_in_place(img) && self.complete(img)).then_some(&self.out)
    }

    /// [`Conditioner::condition`], and beside a noisy frame's half-resolution composition its
    /// [`Fine`] view (the report's `fine`): the view for small hands, which the composition's blur,
    /// chosen for hands at full size, wipes out (the small-hand search's windows look at it, and
    /// perception crops a small hand from it when the composition's crop gives none). No fine view when the frame was only stretched (the
    /// conditioned frame is then that view already) or the part is off.
    pub fn condition_views<'a>(&'a mut self, img: &'a RgbImage) -> Option<(&'a RgbImage, Option<Fine<'a>>)> {
        let (frame, fine) = self.condition_frame(img)?;
        Some((frame.whole(), fine))
    }

    /// [`Conditioner::condition_views`] with the conditioned frame made where it is read: a
    /// [`Conditioned`] frame makes its tiles as a reader asks for regions of it
    /// ([`LazyImage::regions`]: the crop of a tracked hand) and the whole frame only when asked
    /// for it ([`LazyImage::get`]: the palm detector's letterbox), the same pixels either way. So a
    /// frame on which perception only crops its tracked hands pays the frame's statistics and
    /// noise (one read of it) and those crops' tiles, not the pass that writes the whole output.
    pub fn condition_frame<'a>(
        &'a mut self,
        img: &'a RgbImage,
    ) -> Option<(Conditioned<'a>, Option<Fine<'a>>)> {
        if !self.condition_in_place(img) {
            return None;
        }
        let src = if self.averaged { self.average.image() } else { img };
        let frame = Conditioned {
            src,
            table: &self.table,
            plan: self.plan,
            bufs: &mut self.bufs,
            out: &mut self.out,
            tiles: &mut self.tiles,
        };
        let fine = self.report.fine.then_some(Fine {
            src,
            table: &self.table,
            out: &mut self.fine,
            tiles: &mut self.fine_tiles,
            sigma: self.report.luma_sigma * self.settings.fine_blur,
            scratch: &mut self.fine_scratch,
        });
        Some((frame, fine))
    }

    /// Judges `img` and, when its mode says so, prepares its conditioning (statistics, stretch,
    /// noise, plan; nothing of the output made yet); whether it did.
    fn condition_in_place(&mut self, img: &RgbImage) -> bool {
        self.report = Report::default();
        self.averaged = false;
        let (w, h) = (img.width as usize, img.height as usize);
        if self.mode == Mode::Off || w < 2 * BLOCK || h < 2 * BLOCK || img.data.len() != w * h * 3 {
            self.average.reset();
            return false;
        }
        let stats = self.sample_stats(img);
        let vote = self.settings.detect.looks_underwater(&stats);
        self.report.stats = stats;
        self.report.looks_underwater = vote;
        let on = match self.mode {
            Mode::On => true,
            _ => self.decide(vote),
        };
        if !on {
            self.average.reset();
            return false;
        }
        // A stream's still parts averaged over frames first (the decision above is the frame's).
        self.averaged = self.stream && self.averaging && self.settings.average_frames > 1;
        if self.averaged {
            let mut average = std::mem::take(&mut self.average);
            average.push_following(img, self.settings.average_frames, &self.follow);
            self.prepare(average.image());
            self.report.averaged = average.still_share();
            self.average = average;
        } else {
            self.prepare(img);
        }
        self.report.applied = true;
        true
    }

    /// Statistics for the decision from a sparse grid (2 × 2 means every 4 pixels): cheap enough
    /// to run on every frame of a land stream.
    fn sample_stats(&self, img: &RgbImage) -> FrameStats {
        let (w, h) = (img.width as usize, img.height as usize);
        let mut hist = Histogram::new();
        for y in (0..h - 1).step_by(4) {
            let r0 = &img.data[y * w * 3..(y + 1) * w * 3];
            let r1 = &img.data[(y + 1) * w * 3..(y + 2) * w * 3];
            for (a, b) in r0.chunks_exact(12).zip(r1.chunks_exact(12)) {
                let m = |c: usize| {
                    ((a[c] as u16 + a[c + 3] as u16 + b[c] as u16 + b[c + 3] as u16 + 2) >> 2) as u8
                };
                hist.add(m(0), m(1), m(2));
            }
        }
        hist.stats(&self.settings, &self.decode)
    }

    /// The stream's decision with hysteresis (the frame's own vote in image mode).
    fn decide(&mut self, vote: bool) -> bool {
        let v = if vote { 1.0 } else { 0.0 };
        if !self.stream {
            self.report.evidence = v;
            return vote;
        }
        let d = &self.settings.detect;
        let e = match self.evidence {
            None => v,
            Some(e) => e + d.smoothing * (v - e),
        };
        self.evidence = Some(e);
        self.report.evidence = e;
        if self.on && e <= d.off_at {
            self.on = false;
        } else if !self.on && e >= d.on_at {
            self.on = true;
        }
        self.on
    }

    /// The per-channel stretch from black and white points (smoothed in a stream).
    fn stretch(&mut self, st: &FrameStats) -> ([f32; 3], [f32; 3]) {
        let s = &self.settings;
        let black = if s.parts.backscatter { st.black } else { [0.0; 3] };
        let span = [0, 1, 2].map(|c| (st.white[c] - black[c]).max(1e-3));
        let gain = if s.parts.colour {
            span.map(|sp| (s.white / sp).min(s.max_gain))
        } else {
            [(s.white / span.iter().fold(0.0f32, |a, &b| a.max(b))).min(s.max_gain); 3]
        };
        let (black, gain) = match (self.stream, self.params) {
            (true, Some((b0, g0))) => {
                let a = s.param_smoothing;
                (
                    [0, 1, 2].map(|c| b0[c] + a * (black[c] - b0[c])),
                    [0, 1, 2].map(|c| g0[c] + a * (gain[c] - g0[c])),
                )
            }
            _ => (black, gain),
        };
        self.params = Some((black, gain));
        (black, gain)
    }

    /// Prepares `img`'s conditioning: its statistics and stretch from the one full-resolution read
    /// (2 × 2 sums, 4 × 4 thumbnail), the noise of the stretched luma, and from it the plan — the
    /// stretch alone, or the half-resolution composition (blur taps, the thumbnail's chroma) —
    /// with the output's size set and none of its tiles made.
    fn prepare(&mut self, img: &RgbImage) {
        let s = self.settings;
        self.src_size = (img.width, img.height);
        let ((hw, hh), (tw, th), hist) = halve(img, &mut self.bufs);
        // Black and white points only: this histogram has no colour by luma (its `dark` is not
        // measured; the report's statistics are the decision's).
        let st = hist.stats(&s, &self.decode);
        let (black, gain) = self.stretch(&st);
        self.report.black = black;
        self.report.gain = gain;
        // The stretch of each channel as a table of the 8-bit level.
        for (c, t) in self.table.iter_mut().enumerate() {
            for (v, o) in t.iter_mut().enumerate() {
                let lin = ((self.decode[v] - black[c]) * gain[c]).clamp(0.0, 1.0);
                *o = (linear_to_srgb(lin) * 255.0 + 0.5) as u8;
            }
        }
        let table = &self.table;
        // Half-resolution luma of the stretched frame (tables of the 2 × 2 sums) on the rows its
        // noise is measured on.
        let b = &mut self.bufs;
        for (c, sums) in b.sums.iter_mut().enumerate() {
            sums.clear();
            sums.extend((0..=1020usize).map(|v| LUMA16[c] as f32 / 256.0 * table[c][(v + 2) / 4] as f32));
        }
        b.luma.resize(hw * hh, 0.0);
        for y in (0..hh).step_by(NOISE_ROWS) {
            luma_span(b, hw, y, (0, hw));
        }
        let noise = noise(&b.luma, hw, hh);
        self.report.noise = noise;
        let sigma = (s.luma_scale * (noise / s.luma_ref).max(0.0).sqrt()).min(s.luma_max);
        let (w, h) = (img.width as usize, img.height as usize);
        let (ow, oh) = if !s.parts.denoise || sigma < s.noisy_at {
            // A clean frame: the stretch alone, at full resolution.
            self.plan = Plan::Clean;
            (w, h)
        } else {
            self.report.half_resolution = true;
            if s.parts.fine_view {
                self.report.fine = true;
                size_to(&mut self.fine, w, h, self.check);
                self.fine_tiles.reset(w, h);
            }
            // σ in half-resolution pixels (none asked for: no blur, as the Gaussian of σ 0).
            let blur = s.parts.luma_blur && sigma > 0.0;
            if blur {
                blur::kernel_into(sigma / 2.0, &mut b.kernel);
            }
            if s.parts.luma_blur {
                self.report.luma_sigma = sigma;
            }
            // Chroma of the stretched thumbnail (three planes).
            for p in b.chroma.iter_mut() {
                p.resize(tw * th, 0.0);
            }
            for (i, t) in b.thumb.chunks_exact(3).enumerate() {
                let v = [
                    table[0][t[0] as usize] as f32,
                    table[1][t[1] as usize] as f32,
                    table[2][t[2] as usize] as f32,
                ];
                let y = luma(v);
                for (plane, v) in b.chroma.iter_mut().zip(v) {
                    plane[i] = v - y;
                }
            }
            self.plan = Plan::Noisy { half: (hw, hh), thumb: (tw, th), blur };
            (hw, hh)
        };
        size_to(&mut self.out, ow, oh, self.check);
        self.tiles.reset(ow, oh);
    }
}

/// Every how many half-resolution rows the noise is measured ([`noise`]).
const NOISE_ROWS: usize = 4;

/// Sizes `img` to `w × h` (its buffer reused); `poison`: every pixel magenta
/// ([`Conditioner::check_regions`]).
fn size_to(img: &mut RgbImage, w: usize, h: usize, poison: bool) {
    img.width = w as u32;
    img.height = h as u32;
    img.data.resize(w * h * 3, 0);
    if poison {
        for p in img.data.chunks_exact_mut(3) {
            p.copy_from_slice(&[255, 0, 255]);
        }
    }
}

impl<'a> Conditioned<'a> {
    /// The whole frame ([`LazyImage::get`]), for a reader that keeps it.
    pub fn whole(self) -> &'a RgbImage {
        ensure_whole(self.src, self.table, self.plan, self.bufs, self.out, self.tiles);
        self.out
    }
}

/// `img` through the per-channel `table` into `out`, at full resolution.
fn stretch_into(img: &RgbImage, table: &[[u8; 256]; 3], out: &mut RgbImage) {
    out.width = img.width;
    out.height = img.height;
    out.data.resize(img.data.len(), 0);
    let [t0, t1, t2] = table;
    for (o, v) in out.data.chunks_exact_mut(3).zip(img.data.chunks_exact(3)) {
        o[0] = t0[v[0] as usize];
        o[1] = t1[v[1] as usize];
        o[2] = t2[v[2] as usize];
    }
}

/// `v` rounded to the nearest level, clamped to 0–255: clamped first (a NaN becomes 0), then
/// added to 1.5 · 2²³, whose float spacing is 1, so the level is the low byte of the sum's bits —
/// a bit pattern, not a saturating conversion, which keeps the loops around it vectorised.
#[inline(always)]
#[allow(clippy::manual_clamp)] // `clamp` keeps a NaN; max/min turn it into 0
fn level(v: f32) -> u8 {
    (v.max(0.0).min(255.0) + 12_582_912.0).to_bits() as u8
}

/// Luma plus chroma into `out` (`hw × hh`; chroma planes `2tw × 2th`, an odd last row or column
/// taking the chroma of the one before): each channel over whole rows (contiguous: vectorised),
/// then interleaved.
fn compose(
    luma: &[f32],
    chroma: &[Vec<f32>; 3],
    (hw, hh): (usize, usize),
    (tw, th): (usize, usize),
    planes: &mut [Vec<u8>; 3],
    out: &mut RgbImage,
) {
    out.width = hw as u32;
    out.height = hh as u32;
    out.data.resize(hw * hh * 3, 0);
    let cw = 2 * tw;
    let [p0, p1, p2] = planes;
    for p in [&mut *p0, &mut *p1, &mut *p2] {
        p.resize(hw, 0);
    }
    for y in 0..hh {
        let cy = y.min(2 * th - 1);
        let lrow = &luma[y * hw..(y + 1) * hw];
        for (p, ch) in [&mut *p0, &mut *p1, &mut *p2].into_iter().zip(chroma) {
            let crow = &ch[cy * cw..(cy + 1) * cw];
            for ((o, &l), &c) in p.iter_mut().zip(lrow).zip(crow) {
                *o = level(l + c);
            }
            for x in cw..hw {
                p[x] = level(lrow[x] + crow[cw - 1]);
            }
        }
        let orow = &mut out.data[y * hw * 3..(y + 1) * hw * 3];
        for (((o, &r), &g), &bl) in orow.chunks_exact_mut(3).zip(p0.iter()).zip(p1.iter()).zip(p2.iter()) {
            o[0] = r;
            o[1] = g;
            o[2] = bl;
        }
    }
}

/// Fills `b.half` with 2 × 2 sums of `img` (the one full-resolution read: rows summed in pairs, a
/// widening add over whole rows, then neighbouring pixels) and, every second half-resolution row,
/// the thumbnail's row of 4 × 4 means from the two rows just made (still in the cache); returns
/// the half and thumbnail sizes and the thumbnail's histogram (of levels: its dark tint is not
/// needed, the decision has its own).
fn halve(img: &RgbImage, b: &mut Buffers) -> ((usize, usize), (usize, usize), Histogram) {
    let w = img.width as usize;
    let (hw, hh) = (w / 2, img.height as usize / 2);
    let (tw, th) = (hw / 2, hh / 2);
    b.half.resize(hw * hh * 3, 0);
    b.thumb.resize(tw * th * 3, 0);
    let mut hist = Histogram::new();
    let n = 2 * hw * 3;
    b.pair.resize(n, 0);
    for y in 0..hh {
        let r0 = &img.data[2 * y * w * 3..][..n];
        let r1 = &img.data[(2 * y + 1) * w * 3..][..n];
        for ((p, &a), &c) in b.pair.iter_mut().zip(r0).zip(r1) {
            *p = a as u16 + c as u16;
        }
        let out = &mut b.half[y * hw * 3..(y + 1) * hw * 3];
        for (o, p) in out.chunks_exact_mut(3).zip(b.pair.chunks_exact(6)) {
            o[0] = p[0] + p[3];
            o[1] = p[1] + p[4];
            o[2] = p[2] + p[5];
        }
        if y % 2 == 1 && y / 2 < th {
            let ty = y / 2;
            let r0 = &b.half[(y - 1) * hw * 3..][..tw * 6];
            let r1 = &b.half[y * hw * 3..][..tw * 6];
            let out = &mut b.thumb[ty * tw * 3..(ty + 1) * tw * 3];
            for ((o, p), q) in out.chunks_exact_mut(3).zip(r0.chunks_exact(6)).zip(r1.chunks_exact(6)) {
                let m = |c: usize| {
                    ((p[c] as u32 + p[c + 3] as u32 + q[c] as u32 + q[c + 3] as u32 + 8) >> 4) as u8
                };
                let (r, g, bl) = (m(0), m(1), m(2));
                o[0] = r;
                o[1] = g;
                o[2] = bl;
                hist.add_levels(r, g, bl);
            }
        }
    }
    ((hw, hh), (tw, th), hist)
}

/// σ of the noise of the stretched luma at full resolution (0–1 units), from the half-resolution
/// luma: the median absolute difference of horizontal neighbours on every fourth row, over
/// 0.6745 · √2 (a Gaussian's MAD, for the difference of two samples), doubled (2 × 2 means halve
/// white noise).
fn noise(luma: &[f32], hw: usize, hh: usize) -> f32 {
    const NB: usize = 1024;
    const PER_LEVEL: f32 = 16.0;
    let mut counts = [0u32; NB];
    let mut n = 0u64;
    for y in (0..hh).step_by(NOISE_ROWS) {
        for pair in luma[y * hw..(y + 1) * hw].windows(2) {
            let d = ((pair[1] - pair[0]).abs() * PER_LEVEL).min((NB - 1) as f32) as usize;
            counts[d] += 1;
            n += 1;
        }
    }
    let half = n.div_ceil(2);
    let mut acc = 0u64;
    let mut level = NB - 1;
    for (i, &k) in counts.iter().enumerate() {
        acc += k as u64;
        if acc >= half {
            level = i;
            break;
        }
    }
    2.0 * (level as f32 + 0.5) / PER_LEVEL / 255.0 / (0.6745 * std::f32::consts::SQRT_2)
}

#[cfg(test)]
mod tests;
