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
//! conditioner offers its **fine view**, the stretch alone at full resolution, made only when
//! perception asks ([`Conditioner::condition_views`]): a small hand the composition loses is
//! looked for there (docs/perception.md). Local contrast equalisation (CLAHE) and a
//! grey output were tried and lose hands (docs/underwater.md).
//!
//! [`Mode::Auto`] conditions only frames that look underwater (a red deficit together with a
//! coloured veil, or a strong red deficit; smoothed over a stream with hysteresis) and hands every
//! other frame on untouched, so land images are processed exactly as without conditioning.

pub mod blur;
pub mod water;

use diversign_core::image::{linear_to_srgb, srgb_decode_table, RgbImage};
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

    #[inline]
    fn add(&mut self, r: u8, g: u8, b: u8) {
        self.counts[0][r as usize] += 1;
        self.counts[1][g as usize] += 1;
        self.counts[2][b as usize] += 1;
        self.n += 1;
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
/// (into 2 × 2 sums) and written once; everything between runs on half- and quarter-resolution
/// planes, the per-channel stretch is one table per channel, and no buffer is allocated once the
/// frame size is known.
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
    /// A noisy frame's stretch table, and its fine view once made.
    table: [[u8; 256]; 3],
    fine: RgbImage,
    report: Report,
}

/// The fine view of a noisy frame ([`Conditioner::condition_views`]): the frame's stretch at full
/// resolution, without the composition's denoising, made when first asked for — a frame whose
/// hands need no second look does not pay the pass over the frame.
pub struct Fine<'a> {
    src: &'a RgbImage,
    table: &'a [[u8; 256]; 3],
    out: &'a mut RgbImage,
    made: bool,
}

impl diversign_core::image::LazyImage for Fine<'_> {
    fn size(&self) -> (u32, u32) {
        (self.src.width, self.src.height)
    }

    fn get(&mut self) -> &RgbImage {
        if !self.made {
            stretch_into(self.src, self.table, self.out);
            self.made = true;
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
    /// Half-resolution luma of the stretched frame, 0–255.
    luma: Vec<f32>,
    /// Scratch for the blur.
    tmp: Vec<f32>,
    /// Scratch for the upscale: one row.
    row: Vec<f32>,
    /// Chroma planes at quarter and at half resolution.
    chroma: [Vec<f32>; 3],
    chroma_half: [Vec<f32>; 3],
    /// One output row, per channel.
    planes: [Vec<u8>; 3],
}

/// Luma of an 8-bit RGB triple, 0–255.
fn luma(p: [f32; 3]) -> f32 {
    (LUMA16[0] as f32 * p[0] + LUMA16[1] as f32 * p[1] + LUMA16[2] as f32 * p[2]) * (1.0 / 256.0)
}

/// For each row of an image scaled up twice (`n` source rows, `m` = 2n or 2n + 1 output rows,
/// centres aligned): the two source rows and the quarters of weight the second gets (0, 1 or 3).
fn double_rows(n: usize, m: usize) -> impl Iterator<Item = (usize, usize, u16)> {
    (0..m).map(move |y| {
        if y == 0 || y >= 2 * n - 1 {
            let j = if y == 0 { 0 } else { n - 1 };
            (j, j, 0)
        } else if y % 2 == 1 {
            ((y - 1) / 2, y.div_ceil(2), 1)
        } else {
            (y / 2 - 1, y / 2, 3)
        }
    })
}

/// Scales the plane `src` (`sw × sh`) up twice into `dst` (`2sw × 2sh`), bilinearly with centres
/// aligned; `tmp` is scratch.
fn double_plane(src: &[f32], sw: usize, sh: usize, dst: &mut Vec<f32>, tmp: &mut Vec<f32>) {
    let (dw, dh) = (2 * sw, 2 * sh);
    dst.resize(dw * dh, 0.0);
    tmp.resize(sw, 0.0);
    for (row, (j0, j1, q)) in dst.chunks_exact_mut(dw).zip(double_rows(sh, dh)) {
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
            fine: RgbImage { width: 1, height: 1, data: vec![0; 3] },
            report: Report::default(),
        }
    }

    /// Frames are a stream (a video, a camera): the decision and the black and white points are
    /// smoothed from frame to frame. Otherwise every image is judged and conditioned on its own.
    pub fn set_stream(&mut self, stream: bool) {
        self.stream = stream;
        self.reset();
    }

    /// Forgets the stream's history (a new clip, or after a bad frame).
    pub fn reset(&mut self) {
        self.evidence = None;
        self.on = false;
        self.params = None;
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

    /// The last conditioned frame (meaningful when the last report says `applied`).
    pub fn last(&self) -> &RgbImage {
        &self.out
    }

    /// Conditions `img` when its mode says so: `Some` with the conditioned frame, `None` when the
    /// frame is to be used as it is (mode off, a frame that does not look underwater under auto,
    /// or one smaller than 8 × 8 pixels).
    pub fn condition(&mut self, img: &RgbImage) -> Option<&RgbImage> {
        self.condition_in_place(img).then_some(&self.out)
    }

    /// [`Conditioner::condition`], and beside a noisy frame's half-resolution composition its
    /// [`Fine`] view (the report's `fine`): the view for small hands, which the composition's blur,
    /// chosen for hands at full size, wipes out (perception crops a small hand from it when the
    /// composition's crop gives none). No fine view when the frame was only stretched (the
    /// conditioned frame is then that view already) or the part is off.
    pub fn condition_views<'a>(&'a mut self, img: &'a RgbImage) -> Option<(&'a RgbImage, Option<Fine<'a>>)> {
        if !self.condition_in_place(img) {
            return None;
        }
        let fine = self.report.fine.then_some(Fine {
            src: img,
            table: &self.table,
            out: &mut self.fine,
            made: false,
        });
        Some((&self.out, fine))
    }

    /// Conditions `img` into `self.out` when its mode says so; whether it did.
    fn condition_in_place(&mut self, img: &RgbImage) -> bool {
        self.report = Report::default();
        let (w, h) = (img.width as usize, img.height as usize);
        if self.mode == Mode::Off || w < 2 * BLOCK || h < 2 * BLOCK || img.data.len() != w * h * 3 {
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
            return false;
        }
        self.apply(img);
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

    /// Conditions `img` into `self.out`.
    fn apply(&mut self, img: &RgbImage) {
        let s = self.settings;
        let (hw, hh) = halve(img, &mut self.bufs);
        let (tw, th, hist) = thumbnail(hw, hh, &mut self.bufs);
        let st = hist.stats(&s, &self.decode);
        let (black, gain) = self.stretch(&st);
        self.report.black = black;
        self.report.gain = gain;
        // The stretch of each channel as a table of the 8-bit level.
        let mut table = [[0u8; 256]; 3];
        for (c, t) in table.iter_mut().enumerate() {
            for (v, o) in t.iter_mut().enumerate() {
                let lin = ((self.decode[v] - black[c]) * gain[c]).clamp(0.0, 1.0);
                *o = (linear_to_srgb(lin) * 255.0 + 0.5) as u8;
            }
        }
        // Half-resolution luma of the stretched frame (tables of the 2 × 2 sums), and its noise.
        let b = &mut self.bufs;
        let sums: [Vec<f32>; 3] = [0, 1, 2].map(|c| {
            (0..=1020usize).map(|v| LUMA16[c] as f32 / 256.0 * table[c][(v + 2) / 4] as f32).collect()
        });
        let (l0, l1, l2) = (&sums[0], &sums[1], &sums[2]);
        b.luma.clear();
        b.luma.extend(
            b.half.chunks_exact(3).map(|p| l0[p[0] as usize] + l1[p[1] as usize] + l2[p[2] as usize]),
        );
        let noise = noise(&b.luma, hw, hh);
        self.report.noise = noise;
        let sigma = (s.luma_scale * (noise / s.luma_ref).max(0.0).sqrt()).min(s.luma_max);
        if !s.parts.denoise || sigma < s.noisy_at {
            // A clean frame: the stretch alone, at full resolution.
            stretch_into(img, &table, &mut self.out);
            return;
        }
        self.report.half_resolution = true;
        if s.parts.fine_view {
            self.table = table;
            self.report.fine = true;
        }
        if s.parts.luma_blur {
            // σ in half-resolution pixels.
            blur::gaussian(&mut b.luma, hw, hh, sigma / 2.0, &mut b.tmp);
            self.report.luma_sigma = sigma;
        }
        // Chroma of the stretched thumbnail (three planes), scaled up to half resolution.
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
        for c in 0..3 {
            double_plane(&b.chroma[c], tw, th, &mut b.chroma_half[c], &mut b.row);
        }
        // Luma + chroma → the output, at half resolution (normalised coordinates are those of the
        // input).
        compose(&b.luma, &b.chroma_half, (hw, hh), (tw, th), &mut b.planes, &mut self.out);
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

/// Fills `b.half` with 2 × 2 sums of `img` (the one full-resolution read): rows summed in pairs (a
/// widening add over whole rows), then neighbouring pixels.
fn halve(img: &RgbImage, b: &mut Buffers) -> (usize, usize) {
    let w = img.width as usize;
    let (hw, hh) = (w / 2, img.height as usize / 2);
    b.half.resize(hw * hh * 3, 0);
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
    }
    (hw, hh)
}

/// Fills the thumbnail (4 × 4 block means) from the half-resolution sums and returns its size and
/// histogram.
fn thumbnail(hw: usize, hh: usize, b: &mut Buffers) -> (usize, usize, Histogram) {
    let (tw, th) = (hw / 2, hh / 2);
    b.thumb.resize(tw * th * 3, 0);
    let mut hist = Histogram::new();
    for ty in 0..th {
        let r0 = &b.half[2 * ty * hw * 3..][..tw * 6];
        let r1 = &b.half[(2 * ty + 1) * hw * 3..][..tw * 6];
        let out = &mut b.thumb[ty * tw * 3..(ty + 1) * tw * 3];
        for ((o, p), q) in out.chunks_exact_mut(3).zip(r0.chunks_exact(6)).zip(r1.chunks_exact(6)) {
            let m =
                |c: usize| ((p[c] as u32 + p[c + 3] as u32 + q[c] as u32 + q[c + 3] as u32 + 8) >> 4) as u8;
            let (r, g, bl) = (m(0), m(1), m(2));
            o[0] = r;
            o[1] = g;
            o[2] = bl;
            hist.add(r, g, bl);
        }
    }
    (tw, th, hist)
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
    for y in (0..hh).step_by(4) {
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
