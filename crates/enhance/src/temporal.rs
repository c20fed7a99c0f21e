//! Averaging a stream's frames where the scene holds still, before the conditioning: under water
//! the camera's gain raises the sensor's noise and the stretch raises it again, which loses a
//! small hand (docs/perception.md "Averaging over frames"); a diver holding a gesture and a
//! vehicle keeping station show the same scene frame after frame, so its noise can be averaged
//! away there.
//!
//! Motion-adaptive and recursive, per 2 × 2 block: the block's mean difference from the running
//! average is compared, per channel, with the spread that difference has over the frame (its
//! lower quartile, robust to the part of the frame that moves; at most what the frame's own noise
//! gives, so that a cut or a pan, where every block differs, is not taken for noise); a block whose difference is
//! beyond what the noise explains (χ² over the three channels above its 99.9 % point) starts
//! again from the new frame, a still block is the running mean of its last frames — of 1, 2, …
//! `frames` frames, and from then on each new frame weighs 1/`frames` (an exponential mean:
//! the noise's σ × √(1/(2·`frames` − 1)), 0.38 of it with 4 frames). Nothing moves that is
//! not in the frame: a moving hand is the new frame, as without averaging.

use diversign_core::image::RgbImage;

/// χ² with 3 degrees of freedom at 99.9 %: a still block's squared, noise-scaled difference
/// exceeds it once in a thousand frames.
const CHI2_3: f32 = 16.27;
/// |difference| histogram: bins of 1/8 level up to 64 levels.
const BINS: usize = 512;
const BIN: f32 = 8.0;
/// The lower quartile of |x| for a normal x is 0.3186 σ.
const Q25_TO_SIGMA: f32 = 1.0 / 0.3186;
/// The most frames a block is averaged over (the setting is clamped to it).
pub const MAX_FRAMES: u8 = 64;
/// The smallest spread taken for a block mean's difference, levels (a noise-free frame).
const MIN_SIGMA: f32 = 0.25;

/// The running average of a stream's frames and its working memory (kept from frame to frame).
pub struct Average {
    size: (u32, u32),
    /// The running average, per pixel and channel, 0–255.
    avg: Vec<f32>,
    /// Frames averaged in each 2 × 2 block (0: nothing yet).
    count: Vec<u8>,
    /// Each block's mean difference of this frame from the average, per channel.
    diff: Vec<[f32; 3]>,
    /// Each block's weight of the new frame (1 / its count).
    weight: Vec<f32>,
    /// One row's values: its differences from the average, then its weights.
    row: Vec<f32>,
    hist: Vec<[u32; BINS]>,
    /// The average as an image.
    out: RgbImage,
    /// Of this frame's blocks, those averaged over more than one frame.
    still: f32,
}

impl Default for Average {
    fn default() -> Self {
        Average {
            size: (0, 0),
            avg: Vec::new(),
            count: Vec::new(),
            diff: Vec::new(),
            weight: Vec::new(),
            row: Vec::new(),
            hist: Vec::new(),
            out: RgbImage { width: 1, height: 1, data: vec![0; 3] },
            still: 0.0,
        }
    }
}

impl Average {
    /// Forgets the history: the next frame starts the average.
    pub fn reset(&mut self) {
        self.count.iter_mut().for_each(|c| *c = 0);
        self.still = 0.0;
    }

    /// The last average (a 1 × 1 black image before the first frame).
    pub fn image(&self) -> &RgbImage {
        &self.out
    }

    /// The share of the last frame's blocks averaged over more than one frame.
    pub fn still_share(&self) -> f32 {
        self.still
    }

    /// Adds `img` to the average of up to `frames` frames and returns the average (`img` itself,
    /// copied, for the first frame, after a change of size or where the scene moved).
    pub fn push(&mut self, img: &RgbImage, frames: u8) -> &RgbImage {
        let (w, h) = (img.width as usize, img.height as usize);
        if w == 0 || h == 0 || img.data.len() != w * h * 3 {
            // Nothing to average (the conditioner never passes such a frame).
            self.reset();
            self.out = img.clone();
            return &self.out;
        }
        let (bw, bh) = (w.div_ceil(2), h.div_ceil(2));
        if self.size != (img.width, img.height) || self.avg.len() != w * h * 3 {
            self.size = (img.width, img.height);
            self.avg.clear();
            self.avg.resize(w * h * 3, 0.0);
            self.count.clear();
            self.count.resize(bw * bh, 0);
            self.out = RgbImage { width: img.width, height: img.height, data: vec![0; w * h * 3] };
        }
        self.diff.resize(bw * bh, [0.0; 3]);
        self.hist.resize(3, [0; BINS]);
        self.hist.iter_mut().for_each(|h| h.fill(0));
        // Each block's mean difference, and its histogram over the blocks averaged already: the
        // rows' differences summed into their blocks, two pixels (six values) a block.
        self.diff.iter_mut().for_each(|d| *d = [0.0; 3]);
        self.row.resize(w * 3, 0.0);
        for y in 0..h {
            let (i, j) = (y * w * 3, (y + 1) * w * 3);
            // The row's differences (a flat loop the compiler vectorises), then summed by block.
            let n = j - i;
            let (r, v, a) = (&mut self.row[..n], &img.data[i..j], &self.avg[i..j]);
            for k in 0..n {
                r[k] = v[k] as f32 - a[k];
            }
            let blocks = &mut self.diff[(y / 2) * bw..(y / 2 + 1) * bw];
            let pairs = self.row.chunks_exact(6);
            let tail = pairs.remainder();
            for (d, p) in blocks.iter_mut().zip(pairs) {
                d[0] += p[0] + p[3];
                d[1] += p[1] + p[4];
                d[2] += p[2] + p[5];
            }
            if let [r, g, b] = *tail {
                let d = &mut blocks[bw - 1];
                d[0] += r;
                d[1] += g;
                d[2] += b;
            }
        }
        let mut seen = 0u32;
        for by in 0..bh {
            let rows = if 2 * by + 1 < h { 2 } else { 1 };
            for bx in 0..bw {
                let cols = if 2 * bx + 1 < w { 2 } else { 1 };
                let b = by * bw + bx;
                let n = (rows * cols) as f32;
                let d = self.diff[b].map(|v| v / n);
                self.diff[b] = d;
                if self.count[b] > 0 {
                    seen += 1;
                    for (hist, v) in self.hist.iter_mut().zip(d) {
                        hist[((v.abs() * BIN) as usize).min(BINS - 1)] += 1;
                    }
                }
            }
        }
        let sigma: [f32; 3] = std::array::from_fn(|c| {
            let q = bin_at(&self.hist[c], seen.div_ceil(4));
            let q = q.map_or(BINS as f32, |i| i as f32 + 0.5) / BIN;
            q * Q25_TO_SIGMA
        });
        // The frame's own noise bounds it: after a cut, a pan or a change of exposure every block
        // differs, and the differences' spread alone would call them all noise.
        let spatial = spatial_sigma(img);
        let sigma: [f32; 3] = std::array::from_fn(|c| sigma[c].min(spatial[c]).max(MIN_SIGMA));
        let inv = sigma.map(|s| 1.0 / (s * s));
        // Each block's count and weight, then the rows updated two pixels (a block) at a time. A
        // block of the last column or row holds fewer pixels: its mean's spread is larger.
        let frames = frames.clamp(1, MAX_FRAMES);
        let mut still = 0usize;
        self.weight.resize(bw * bh, 0.0);
        for (b, ((c, d), f)) in self.count.iter_mut().zip(&self.diff).zip(self.weight.iter_mut()).enumerate()
        {
            let (bx, by) = (b % bw, b / bw);
            let pixels = (1 + (2 * bx + 1 < w) as usize) * (1 + (2 * by + 1 < h) as usize);
            let share = pixels as f32 / 4.0;
            let z2 = (d[0] * d[0] * inv[0] + d[1] * d[1] * inv[1] + d[2] * d[2] * inv[2]) * share;
            let n = if *c > 0 && z2 <= CHI2_3 { c.saturating_add(1).min(frames) } else { 1 };
            *c = n;
            still += (n > 1) as usize;
            *f = 1.0 / n as f32;
        }
        for y in 0..h {
            if y % 2 == 0 {
                // The block row's weights, one per value (so the update is one flat loop).
                let weights = &self.weight[(y / 2) * bw..(y / 2 + 1) * bw];
                for (r, &f) in self.row.chunks_mut(6).zip(weights) {
                    r.fill(f);
                }
            }
            let (i, j) = (y * w * 3, (y + 1) * w * 3);
            let n = j - i;
            let (v, a, o, f) =
                (&img.data[i..j], &mut self.avg[i..j], &mut self.out.data[i..j], &self.row[..n]);
            for k in 0..n {
                a[k] += f[k] * (v[k] as f32 - a[k]);
                // 0–255 by construction (a mean of levels): the cast through i32 vectorises.
                o[k] = (a[k] + 0.5) as i32 as u8;
            }
        }
        self.still = still as f32 / (bw * bh).max(1) as f32;
        &self.out
    }
}

/// The first bin of the histogram `counts` at which the running count reaches `target` (at
/// least 1): the bin of a quantile.
fn bin_at(counts: &[u32], target: u32) -> Option<usize> {
    let mut acc = 0;
    counts.iter().position(|&k| {
        acc += k;
        acc >= target.max(1)
    })
}

/// Per channel, the spread a 2 × 2 block mean's difference between two frames of a still scene
/// would have, from `img` alone: the pixel noise σ from the median absolute difference of
/// horizontal neighbours (every fourth row; texture only raises it), and a block mean of two
/// frames' difference σ/√2 (two means of four pixels each).
fn spatial_sigma(img: &RgbImage) -> [f32; 3] {
    let w = img.width as usize;
    let mut hist = [[0u32; 256]; 3];
    let mut n = 0u32;
    for row in img.data.chunks_exact(w * 3).step_by(4) {
        for (a, b) in row.chunks_exact(3).zip(row[3..].chunks_exact(3)) {
            for c in 0..3 {
                hist[c][a[c].abs_diff(b[c]) as usize] += 1;
            }
            n += 1;
        }
    }
    std::array::from_fn(|c| {
        let m = bin_at(&hist[c], n.max(1).div_ceil(2));
        // Median |a − b| of two independent normal pixels: 0.6745 · √2 σ.
        let sigma = m.map_or(255.0, |m| m as f32 + 0.5) / (0.6745 * std::f32::consts::SQRT_2);
        sigma / std::f32::consts::SQRT_2
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic noise in −a..a (a hash of the index and the frame).
    fn noise(i: usize, t: usize, a: f32) -> f32 {
        let mut x =
            (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (t as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        x ^= x >> 31;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 29;
        ((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) as f32 * a
    }

    /// A 64 × 48 grey frame with noise, and a bright 8 × 8 square at column `sx`.
    fn frame(t: usize, sx: usize) -> RgbImage {
        let (w, h) = (64, 48);
        let mut data = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let base = if (sx..sx + 8).contains(&x) && (20..28).contains(&y) { 200.0 } else { 100.0 };
                for c in 0..3 {
                    let i = (y * w + x) * 3 + c;
                    data[i] = (base + noise(i, t, 20.0)).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        RgbImage { width: w as u32, height: h as u32, data }
    }

    fn spread(img: &RgbImage, rows: std::ops::Range<usize>) -> f32 {
        let w = img.width as usize;
        let v: Vec<f32> =
            rows.flat_map(|y| img.data[y * w * 3..(y + 1) * w * 3].iter().map(|&v| v as f32)).collect();
        let m = v.iter().sum::<f32>() / v.len() as f32;
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / v.len() as f32).sqrt()
    }

    #[test]
    fn a_still_scene_keeps_0_38_of_its_noise_with_four_frames() {
        let mut a = Average::default();
        let first = spread(a.push(&frame(0, 10), 4), 0..16);
        let mut last = 0.0;
        for t in 1..8 {
            last = spread(a.push(&frame(t, 10), 4), 0..16);
        }
        // Uniform noise of ±20 levels: σ 11.5. A running mean over 1, 2, 3, then 4 frames and then
        // a weight of 1/4 for each new frame: σ × √(1/7) = 0.38 of the frame's.
        assert!((first - 11.5).abs() < 1.0, "the first frame is the frame: {first}");
        assert!(last < 0.43 * first && last > 0.33 * first, "the noise averaged: {first} -> {last}");
        assert!(a.still_share() > 0.98, "{}", a.still_share());
    }

    #[test]
    fn where_the_scene_moves_the_frame_is_the_new_frame() {
        let mut a = Average::default();
        for t in 0..6 {
            a.push(&frame(t, 10), 4);
        }
        let moved = frame(6, 40);
        let out = a.push(&moved, 4).clone();
        let w = 64;
        // The square's new place and the place it left are this frame's pixels exactly.
        for y in 20..28 {
            for x in (10..18).chain(40..48) {
                let i = (y * w + x) * 3;
                assert_eq!(out.data[i..i + 3], moved.data[i..i + 3], "pixel {x},{y}");
            }
        }
        // The still rows are averaged.
        assert!(spread(&out, 0..16) < 0.7 * spread(&moved, 0..16));
    }

    #[test]
    fn one_frame_or_a_new_size_or_a_reset_is_the_frame_itself() {
        let mut a = Average::default();
        for t in 0..4 {
            a.push(&frame(t, 10), 4);
        }
        let f = frame(4, 10);
        assert_eq!(a.clone_push(&f, 1), f.data, "frames 1: no averaging");
        a.reset();
        assert_eq!(a.clone_push(&f, 4), f.data, "after a reset");
        let small = RgbImage { width: 5, height: 3, data: (0..45).map(|v| v as u8).collect() };
        assert_eq!(a.clone_push(&small, 4), small.data, "a new size, odd sides");
        assert_eq!(a.clone_push(&small, 4), small.data, "a noise-free still frame stays itself");
    }

    impl Average {
        fn clone_push(&mut self, img: &RgbImage, frames: u8) -> Vec<u8> {
            self.push(img, frames).data.clone()
        }
    }
}
