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
//! the noise's σ × √(1/(2·`frames` − 1)), 0.38 of it with 4 frames). What changes where it is
//! (a cut, a pan, what a moving hand uncovers) is the new frame, as without averaging.
//!
//! A camera on a vehicle keeping station drifts: the whole scene moves a pixel or two between
//! frames, and every block with an edge in it would start again. So the running average is first
//! moved with the scene ([`Average::shift`]): the whole-pixel shift, up to [`MAX_SHIFT`] a side,
//! that best lines up the frame's column and row profiles (each column's and row's sum)
//! with the average's, kept only when it also lowers the frames' difference itself (every fourth
//! row) — so a scene that holds still, or whose only motion is a hand before a background, is
//! not moved.
//!
//! A hand moves on its own: each region where a tracked hand is expected
//! ([`Average::push_following`]), then each [`TILE`]-pixel tile of the frame, is lined up the
//! same way inside it (its profiles matched, the frames' difference checked on every row of
//! it), and its 2 × 2 blocks that fit the frame better moved are moved (the hand), the others
//! left (the still background around it). The tiles' profiles and the scene's come from one
//! pass over the frame; the average's are made again only where it moved before the tiles.

use diversign_core::image::{PixelBox, RgbImage};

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
/// The largest shift of the scene between two frames, pixels a side, that the average follows
/// (on an axis shorter than twice it, at most half the axis).
pub const MAX_SHIFT: i32 = 6;
/// The most regions followed on their own in a frame (the tracker's hands: a handful).
pub const MAX_REGIONS: usize = 8;
/// A region narrower or shorter than this, pixels (after clipping to the frame), is not followed.
const MIN_REGION: u32 = 8;
/// The side of the tiles, pixels, each followed on its own after the scene and the given
/// regions (what moves there, a hand not tracked yet, stays averaged where it moved to).
pub const TILE: u32 = 32;
/// An axis's shift is taken when it matches the profiles with less than this share of the
/// mismatch unshifted (the profiles are sums over a whole row or column: the noise is averaged
/// out of them, what is left is the scene's own).
const SHIFT_GAIN: f32 = 0.97;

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
    /// The scene's shift the average followed on this frame, and scratch for it: the profiles
    /// (the frame's and the average's, columns then rows) and the counts before the move.
    shift: [i32; 2],
    profiles: [Vec<f32>; 4],
    moved: Vec<u8>,
    /// The shifts followed inside the regions, and scratch for a region's moved values.
    region_shifts: Vec<[i32; 2]>,
    region: Vec<f32>,
    /// The profiles of the tiles, the frame's (0) and the average's (1), made in one pass that
    /// also gives the scene's: per band of [`TILE`] rows each column's sum over the band, per
    /// strip of [`TILE`] columns each row's sum over the strip.
    band_cols: [Vec<f32>; 2],
    strip_rows: [Vec<f32>; 2],
    /// One row's sums of each pixel's three channels, the frame's and the average's.
    sums: [Vec<f32>; 2],
    /// The bands whose average's profiles are out of date (the scene or a region moved it after
    /// they were made).
    stale: Vec<bool>,
    /// Whether the tiles are followed (always, but in a test that compares).
    tiles: bool,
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
            shift: [0, 0],
            profiles: Default::default(),
            moved: Vec::new(),
            region_shifts: Vec::new(),
            region: Vec::new(),
            band_cols: Default::default(),
            strip_rows: Default::default(),
            sums: Default::default(),
            stale: Vec::new(),
            tiles: true,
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

    /// The shift of the scene (pixels, x and y) the average followed on the last frame.
    pub fn shift(&self) -> [i32; 2] {
        self.shift
    }

    /// The shift (pixels, x and y) the average followed inside each region given to the last
    /// [`Average::push_following`] (up to [`MAX_REGIONS`]; not the tiles'), after the scene's
    /// (empty before any history).
    pub fn region_shifts(&self) -> &[[i32; 2]] {
        &self.region_shifts
    }

    /// Adds `img` to the average of up to `frames` frames and returns the average (`img` itself,
    /// copied, for the first frame, after a change of size or where the scene moved); the
    /// average follows the scene's shift and what moves in each [`TILE`]-pixel tile.
    pub fn push(&mut self, img: &RgbImage, frames: u8) -> &RgbImage {
        self.push_following(img, frames, &[])
    }

    /// [`Average::push`], the average also following what moves inside each of the first
    /// [`MAX_REGIONS`] `regions` (where a tracked hand was, moved with the scene's shift) on its
    /// own, after the scene and before the tiles ([`Average::region_shifts`]).
    pub fn push_following(&mut self, img: &RgbImage, frames: u8, regions: &[PixelBox]) -> &RgbImage {
        let (w, h) = (img.width as usize, img.height as usize);
        if w == 0 || h == 0 || img.data.len() != w * h * 3 {
            // Nothing to average (the conditioner never passes such a frame).
            self.reset();
            self.shift = [0, 0];
            self.region_shifts.clear();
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
        self.shift = [0, 0];
        self.region_shifts.clear();
        if self.count.iter().any(|&c| c > 0) {
            // The profiles of every tile and of the scene, in one pass.
            let bands = tiles_along(h);
            for ty in 0..bands {
                self.band_profiles(img, ty, true);
            }
            self.stale.clear();
            self.stale.resize(bands, false);
            let d = self.find_shift(img);
            if d != [0, 0] {
                self.move_average(d, w, h);
                self.shift = d;
                // The average moved: its profiles again (the frame's stand).
                self.stale.fill(true);
            }
            // The regions are where the hands were: moved with the scene first.
            let moved = |v: u32, d: i32| (v as i64 + d as i64).clamp(0, u32::MAX as i64) as u32;
            for r in regions.iter().take(MAX_REGIONS) {
                let [dx, dy] = self.shift;
                let r = PixelBox {
                    x0: moved(r.x0, dx),
                    y0: moved(r.y0, dy),
                    x1: moved(r.x1, dx),
                    y1: moved(r.y1, dy),
                };
                let d = self.follow_region(img, r);
                self.region_shifts.push(d);
            }
            // Then whatever else moves on its own (a hand not tracked yet): tile by tile (a
            // tile's move changes the average inside it alone, so the others' profiles stand).
            if self.tiles {
                for ty in 0..bands {
                    if self.stale[ty] {
                        self.band_profiles(img, ty, false);
                    }
                    for tx in 0..tiles_along(w) {
                        self.follow_tile(img, tx, ty);
                    }
                }
            }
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
                o[k] = level(a[k]);
            }
        }
        self.still = still as f32 / (bw * bh).max(1) as f32;
        &self.out
    }
}

impl Average {
    /// The whole-pixel shift (x, y) that lines the average up with `img` (of the average's size):
    /// each axis's best match of the profiles within ±[`MAX_SHIFT`] ([`best_shift`]), kept when
    /// the frames' own difference is smaller at it than unshifted; else none. (In an even field
    /// of noise, where nothing lines up, a shift may be taken by chance: moving an even field
    /// changes nothing but restarts the blocks at its edges.)
    fn find_shift(&mut self, img: &RgbImage) -> [i32; 2] {
        let (w, h) = (img.width as usize, img.height as usize);
        // The scene's profiles are the bands' and the strips' summed ([`Average::band_profiles`]).
        let [fc, ac, fr, ar] = &mut self.profiles;
        for (p, bands) in [(&mut *fc, &self.band_cols[0]), (&mut *ac, &self.band_cols[1])] {
            p.clear();
            p.resize(w, 0.0);
            for band in bands.chunks_exact(w) {
                p.iter_mut().zip(band).for_each(|(p, b)| *p += b);
            }
        }
        for (p, strips) in [(&mut *fr, &self.strip_rows[0]), (&mut *ar, &self.strip_rows[1])] {
            p.clear();
            p.resize(h, 0.0);
            for strip in strips.chunks_exact(h) {
                p.iter_mut().zip(strip).for_each(|(p, s)| *p += s);
            }
        }
        checked_shift(img, &self.avg, [fc, ac, fr, ar], [0, 0, w, h], 4)
    }

    /// Makes the profiles of band `ty` (the rows of the tiles' row `ty`, [`tile_span`]): each
    /// column's sum over the band and, per strip of tiles' columns, each row's sum over the
    /// strip — the frame's and the average's, or (`frame` false) the average's alone (after it
    /// moved).
    fn band_profiles(&mut self, img: &RgbImage, ty: usize, frame: bool) {
        let (w, h) = (img.width as usize, img.height as usize);
        let (bands, strips) = (tiles_along(h), tiles_along(w));
        for k in 0..2 {
            self.band_cols[k].resize(bands * w, 0.0);
            self.strip_rows[k].resize(strips * h, 0.0);
            self.sums[k].resize(w, 0.0);
        }
        let first = if frame { 0 } else { 1 };
        for cols in &mut self.band_cols[first..] {
            cols[ty * w..(ty + 1) * w].fill(0.0);
        }
        let (y0, y1) = tile_span(ty, h);
        for y in y0..y1 {
            let (i, j) = (y * w * 3, (y + 1) * w * 3);
            if frame {
                for (s, v) in self.sums[0].iter_mut().zip(img.data[i..j].chunks_exact(3)) {
                    *s = (v[0] as u32 + v[1] as u32 + v[2] as u32) as f32;
                }
            }
            for (s, a) in self.sums[1].iter_mut().zip(self.avg[i..j].chunks_exact(3)) {
                *s = a[0] + a[1] + a[2];
            }
            for k in first..2 {
                let sums = &self.sums[k];
                let cols = &mut self.band_cols[k][ty * w..(ty + 1) * w];
                cols.iter_mut().zip(sums).for_each(|(c, s)| *c += s);
                for tx in 0..strips {
                    let (a, b) = tile_span(tx, w);
                    self.strip_rows[k][tx * h + y] = lane_sum(&sums[a..b]);
                }
            }
        }
    }

    /// Follows what moves inside tile (`tx`, `ty`) ([`tile_span`]: the box
    /// [`Average::follow_region`] would make of it) as that does, from the profiles
    /// [`Average::band_profiles`] made.
    fn follow_tile(&mut self, img: &RgbImage, tx: usize, ty: usize) {
        let (w, h) = (img.width as usize, img.height as usize);
        let ((x0, x1), (y0, y1)) = (tile_span(tx, w), tile_span(ty, h));
        if x1 < x0 + MIN_REGION as usize || y1 < y0 + MIN_REGION as usize {
            return;
        }
        let (c, r) = (ty * w, tx * h);
        let p = [
            &self.band_cols[0][c + x0..c + x1],
            &self.band_cols[1][c + x0..c + x1],
            &self.strip_rows[0][r + y0..r + y1],
            &self.strip_rows[1][r + y0..r + y1],
        ];
        // In the tests, every tile's profiles are checked against the frame and the average as
        // they are now (a band left stale after a region moved fails there).
        #[cfg(test)]
        tests::same_profiles(img, &self.avg, p, [x0, y0, x1, y1]);
        let d = checked_shift(img, &self.avg, p, [x0, y0, x1, y1], 1);
        if d != [0, 0] {
            self.move_region(img, d, [x0, y0, x1, y1]);
        }
    }

    /// [`Average::find_shift`] inside the box `[x0, y0, x1, y1]` (pixels, inside the frame):
    /// its columns' and rows' profiles matched, the frames' difference checked on every
    /// `step`-th row of it.
    fn shift_in(&mut self, img: &RgbImage, [x0, y0, x1, y1]: [usize; 4], step: usize) -> [i32; 2] {
        let w = img.width as usize;
        let [fc, ac, fr, ar] = &mut self.profiles;
        for p in [&mut *fc, &mut *ac] {
            p.clear();
            p.resize(x1 - x0, 0.0);
        }
        for p in [&mut *fr, &mut *ar] {
            p.clear();
            p.resize(y1 - y0, 0.0);
        }
        for y in y0..y1 {
            let (i, j) = ((y * w + x0) * 3, (y * w + x1) * 3);
            let (mut rf, mut ra) = (0.0f32, 0.0f32);
            for (x, (v, a)) in img.data[i..j].chunks_exact(3).zip(self.avg[i..j].chunks_exact(3)).enumerate()
            {
                let v = (v[0] as u32 + v[1] as u32 + v[2] as u32) as f32;
                let a = a[0] + a[1] + a[2];
                fc[x] += v;
                ac[x] += a;
                rf += v;
                ra += a;
            }
            fr[y - y0] = rf;
            ar[y - y0] = ra;
        }
        checked_shift(img, &self.avg, [fc, ac, fr, ar], [x0, y0, x1, y1], step)
    }

    /// Follows what moves inside `region` (pixels; clipped to the frame and widened to whole
    /// blocks): the shift that lines it up ([`Average::shift_in`], every row checked), and the
    /// blocks inside it that fit the frame better moved by it ([`Average::move_region`]) — each
    /// keeping the least count of the blocks its pixels came from, and the bands it overlaps
    /// marked for their profiles to be made again. Returns the shift ([0, 0]: none, or a region
    /// too small).
    fn follow_region(&mut self, img: &RgbImage, r: PixelBox) -> [i32; 2] {
        let (w, h) = (img.width, img.height);
        let PixelBox { x0, y0, x1, y1 } = r;
        let (x0, y0) = (x0.min(w) & !1, y0.min(h) & !1);
        let (x1, y1) = ((x1.min(w) + 1).min(w) & !1, (y1.min(h) + 1).min(h) & !1);
        let (x1, y1) = (if x1 + 1 == w { w } else { x1 }, if y1 + 1 == h { h } else { y1 });
        if x1 < x0 + MIN_REGION || y1 < y0 + MIN_REGION {
            return [0, 0];
        }
        let r = [x0 as usize, y0 as usize, x1 as usize, y1 as usize];
        let d = self.shift_in(img, r, 1);
        if d != [0, 0] {
            self.move_region(img, d, r);
            let h = img.height as usize;
            let (a, b) = (tile_of(r[1], h), tile_of(r[3] - 1, h));
            self.stale.iter_mut().take(b + 1).skip(a).for_each(|s| *s = true);
        }
        d
    }

    /// Moves the average's values and block counts inside `[x0, y0, x1, y1]` (even corners, or
    /// the frame's edge) `d` pixels where that fits `img` better: per 2 × 2 block, what was at
    /// (x − dx, y − dy) is at (x, y) when it is closer to the frame than what is there (the hand
    /// that moved), else the block stays (the still background around the hand).
    fn move_region(&mut self, img: &RgbImage, [dx, dy]: [i32; 2], [x0, y0, x1, y1]: [usize; 4]) {
        let (w, h) = (img.width as usize, img.height as usize);
        let (bw, bh) = (w.div_ceil(2), h.div_ceil(2));
        // The counts before the move, of the block rows its sources lie in (pixel rows y0 − dy to
        // y1 − 1 − dy, in the frame): from block row `lo` on.
        let src = |y: i64| (y - dy as i64).clamp(0, h as i64 - 1) as usize / 2;
        let (lo, hi) = (src(y0 as i64), (src(y1 as i64 - 1) + 1).min(bh));
        self.moved.clear();
        self.moved.extend_from_slice(&self.count[lo * bw..hi * bw]);
        // The moved values of the whole region first (their sources may lie inside it).
        self.region.clear();
        for y in y0..y1 {
            let sy = (y as i64 - dy as i64).clamp(0, h as i64 - 1) as usize;
            for x in x0..x1 {
                let sx = (x as i64 - dx as i64).clamp(0, w as i64 - 1) as usize;
                let s = (sy * w + sx) * 3;
                self.region.extend_from_slice(&self.avg[s..s + 3]);
            }
        }
        let rw = x1 - x0;
        for by in y0 / 2..y1.div_ceil(2) {
            let ys = source_blocks(by, dy, h);
            for bx in x0 / 2..x1.div_ceil(2) {
                let Some((xs, ys)) = source_blocks(bx, dx, w).zip(ys) else { continue };
                // The block's pixels: the frame against the average there and moved.
                let (mut stay, mut moved) = (0.0f32, 0.0f32);
                for y in 2 * by..(2 * by + 2).min(y1) {
                    for x in 2 * bx..(2 * bx + 2).min(x1) {
                        let (i, k) = ((y * w + x) * 3, ((y - y0) * rw + x - x0) * 3);
                        for ch in 0..3 {
                            let v = img.data[i + ch] as f32;
                            stay += (v - self.avg[i + ch]).abs();
                            moved += (v - self.region[k + ch]).abs();
                        }
                    }
                }
                if moved >= stay {
                    continue;
                }
                for y in 2 * by..(2 * by + 2).min(y1) {
                    let (i, k) = ((y * w + 2 * bx) * 3, ((y - y0) * rw + 2 * bx - x0) * 3);
                    let n = ((2 * bx + 2).min(x1) - 2 * bx) * 3;
                    self.avg[i..i + n].copy_from_slice(&self.region[k..k + n]);
                }
                self.count[by * bw + bx] = least_count(&self.moved, bw, xs, ys.map(|y| y - lo));
            }
        }
    }

    /// Moves the running average (and each block's count) `d` pixels with the scene, so that
    /// what was at (x, y) is at (x + dx, y + dy); what comes in at the edges has no history.
    fn move_average(&mut self, [dx, dy]: [i32; 2], w: usize, h: usize) {
        // The rows in the order that reads each source row before it is written.
        let (adx, ady) = (dx.unsigned_abs() as usize, dy.unsigned_abs() as usize);
        if adx < w && ady < h {
            // Each row's part that stays in the frame: from column sx to column tx.
            let (len, (sx, tx)) = ((w - adx) * 3, if dx > 0 { (0, adx) } else { (adx, 0) });
            for k in 0..h - ady {
                let y = if dy > 0 { h - 1 - k } else { k };
                let sy = (y as i64 - dy as i64) as usize;
                let src = (sy * w + sx) * 3;
                self.avg.copy_within(src..src + len, (y * w + tx) * 3);
            }
        }
        // A block's count is the least of the blocks its pixels came from (none: 0).
        let (bw, bh) = (w.div_ceil(2), h.div_ceil(2));
        self.moved.clear();
        self.moved.extend_from_slice(&self.count);
        for by in 0..bh {
            let ys = source_blocks(by, dy, h);
            for bx in 0..bw {
                let c = match (source_blocks(bx, dx, w), ys) {
                    (Some(xs), Some(ys)) => least_count(&self.moved, bw, xs, ys),
                    _ => 0,
                };
                self.count[by * bw + bx] = c;
            }
        }
    }
}

/// The shift that lines up the box `r` (pixels, inside the frame) of `img` and the average
/// `avg` from their column and row profiles there (the frame's columns, the average's, the
/// frame's rows, the average's): each axis's [`best_shift`], kept when the frames' difference
/// over every `step`-th row of the box is smaller at it than unshifted; else none.
fn checked_shift(
    img: &RgbImage,
    avg: &[f32],
    [fc, ac, fr, ar]: [&[f32]; 4],
    r: [usize; 4],
    step: usize,
) -> [i32; 2] {
    let d = [best_shift(fc, ac), best_shift(fr, ar)];
    if d == [0, 0] || frame_difference(img, avg, d, r, step) >= frame_difference(img, avg, [0, 0], r, step) {
        return [0, 0];
    }
    d
}

/// The 8-bit level of an average value `a` (0–255 by construction: a mean of levels): the
/// whole part of `a + 0.5` computed in f32 — `(a + 0.5) as u8` exactly (below 0 and NaN: 0,
/// above 255: 255), in float and bit operations alone so that the loop that
/// calls it vectorises (a float-to-integer `as` is saturating, and the compiler makes it a
/// branch per value): `m`'s mantissa holds the nearest whole number of `s`, one less where that
/// is above `s`.
#[inline(always)]
fn level(a: f32) -> u8 {
    // 2^23: a float at it has no fraction bits.
    const WHOLE: f32 = 8_388_608.0;
    // `max` and `min`, not `clamp`: a NaN gives 0, as the cast does.
    #[allow(clippy::manual_clamp)]
    let s = (a + 0.5).max(0.0).min(255.5);
    let m = s + WHOLE;
    let above = (m - WHOLE > s) as u32;
    (m.to_bits().wrapping_sub(above) & 0xFF) as u8
}

/// How many tiles an axis of `len` pixels holds: [`TILE`] pixels each, the last shorter, or one
/// pixel longer where a single pixel would be left over (as a region is widened to the frame's
/// edge, [`Average::follow_region`]).
fn tiles_along(len: usize) -> usize {
    let t = TILE as usize;
    if len > t && len % t == 1 {
        len / t
    } else {
        len.div_ceil(t)
    }
}

/// The pixels `[start, end)` of tile `i` along an axis of `len` pixels ([`tiles_along`]: the
/// last one ends at `len`, and a tile that leaves at most one pixel after it is the last).
fn tile_span(i: usize, len: usize) -> (usize, usize) {
    let end = (i + 1) * TILE as usize;
    (i * TILE as usize, if end + 1 >= len { len } else { end })
}

/// The tile ([`tile_span`]) pixel `p` of an axis of `len` pixels lies in.
fn tile_of(p: usize, len: usize) -> usize {
    (p / TILE as usize).min(tiles_along(len).saturating_sub(1))
}

/// The sum of `v`, in eight lanes (so that it vectorises; the frame's sums are whole numbers,
/// exact in any order).
fn lane_sum(v: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let chunks = v.chunks_exact(8);
    let tail: f32 = chunks.remainder().iter().sum();
    for c in chunks {
        lanes.iter_mut().zip(c).for_each(|(l, x)| *l += x);
    }
    lanes.iter().sum::<f32>() + tail
}

/// Block `b` of an axis of `len` pixels holds pixels 2b and 2b + 1 (the last may hold one);
/// moved by `d` they came from pixels 2b − d … — from blocks (2b − d) / 2 and its last pixel's,
/// when all of them were inside (else `None`).
fn source_blocks(b: usize, d: i32, len: usize) -> Option<[usize; 2]> {
    let lo = 2 * b as i64 - d as i64;
    let hi = (2 * b as i64 + 1).min(len as i64 - 1) - d as i64;
    (lo >= 0 && hi < len as i64).then_some([(lo / 2) as usize, (hi / 2) as usize])
}

/// The least of the counts `counts` (a row of `bw` blocks) holds for the source blocks `xs` × `ys`
/// ([`source_blocks`]): a moved block has no more history than the poorest block it came from.
fn least_count(counts: &[u8], bw: usize, xs: [usize; 2], ys: [usize; 2]) -> u8 {
    let m = |x: usize, y: usize| counts[y * bw + x];
    m(xs[0], ys[0]).min(m(xs[1], ys[0])).min(m(xs[0], ys[1])).min(m(xs[1], ys[1]))
}

/// The shift d (±[`MAX_SHIFT`]) for which `frame[i]` best matches `avg[i − d]` (mean absolute
/// difference over the overlap), 0 unless another's is below [`SHIFT_GAIN`] of 0's.
fn best_shift(frame: &[f32], avg: &[f32]) -> i32 {
    let n = frame.len() as i32;
    let cost = |d: i32| {
        let (lo, hi) = (d.max(0), (n + d.min(0)).min(n));
        // At least half the axis (and one sample) must overlap.
        if hi - lo < (n / 2).max(1) {
            return f32::INFINITY;
        }
        let s: f32 = (lo..hi).map(|i| (frame[i as usize] - avg[(i - d) as usize]).abs()).sum();
        s / (hi - lo) as f32
    };
    let still = cost(0);
    let mut best = (0, still * SHIFT_GAIN);
    for d in (-MAX_SHIFT..=MAX_SHIFT).filter(|&d| d != 0) {
        let c = cost(d);
        if c < best.1 {
            best = (d, c);
        }
    }
    best.0
}

/// The mean absolute difference of `img` and the average `avg` moved by `d`, over every
/// `step`-th row of the box `[x0, y0, x1, y1]` (pixels, inside the frame) where the moved
/// average is inside the frame.
fn frame_difference(img: &RgbImage, avg: &[f32], [dx, dy]: [i32; 2], r: [usize; 4], step: usize) -> f32 {
    let (w, h) = (img.width as i64, img.height as i64);
    let [bx0, by0, bx1, by1] = r.map(|v| v as i64);
    let (x0, x1) = ((dx as i64).max(0).max(bx0), (w + (dx as i64).min(0)).min(bx1));
    let (y0, y1) = ((dy as i64).max(0).max(by0), (h + (dy as i64).min(0)).min(by1));
    if x1 <= x0 || y1 <= y0 {
        return f32::INFINITY;
    }
    let (mut s, mut n) = (0.0f32, 0usize);
    for y in (y0..y1).step_by(step.max(1)) {
        let sy = y - dy as i64;
        let f = &img.data[((y * w + x0) * 3) as usize..((y * w + x1) * 3) as usize];
        let a = &avg[((sy * w + x0 - dx as i64) * 3) as usize..((sy * w + x1 - dx as i64) * 3) as usize];
        s += f.iter().zip(a).map(|(&v, &a)| (v as f32 - a).abs()).sum::<f32>();
        n += f.len();
    }
    if n == 0 {
        f32::INFINITY
    } else {
        s / n as f32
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

    #[test]
    fn a_single_pixel_left_over_joins_the_last_tile_as_a_region_would() {
        let spans = |len: usize| (0..tiles_along(len)).map(|i| tile_span(i, len)).collect::<Vec<_>>();
        assert_eq!(spans(64), [(0, 32), (32, 64)]);
        assert_eq!(spans(65), [(0, 32), (32, 65)]);
        assert_eq!(spans(66), [(0, 32), (32, 64), (64, 66)]);
        assert_eq!(spans(33), [(0, 33)]);
        assert_eq!((spans(31), spans(1)), (vec![(0, 31)], vec![(0, 1)]));
        assert_eq!((tile_of(64, 65), tile_of(64, 66), tile_of(0, 1)), (1, 2, 0));
        // The average's bands are these.
        let mut a = Average::default();
        let f = RgbImage { width: 65, height: 65, data: vec![100; 65 * 65 * 3] };
        a.push(&f, 4);
        a.push(&f, 4);
        assert_eq!(a.stale.len(), 2, "two bands of tiles on 65 rows");
    }

    #[test]
    fn a_level_is_the_value_rounded_half_up_as_a_cast_gives_it() {
        let cast = |a: f32| (a + 0.5) as i32 as u8; // what the update did before
        let mut n = 0;
        // Every 1/4096 of a level, and the floats on either side of each whole and half level.
        for i in 0..=256 * 4096 {
            let a = i as f32 / 4096.0 - 0.5;
            let mut near = vec![a];
            if i % 2048 == 0 {
                let (mut up, mut down) = (a, a);
                for _ in 0..4 {
                    up = up.next_up();
                    down = down.next_down();
                    near.extend([up, down]);
                }
            }
            for a in near.into_iter().filter(|a| (0.0..=255.0).contains(a)) {
                assert_eq!(level(a), cast(a), "level of {a}");
                n += 1;
            }
        }
        assert!(n > 1_000_000, "{n} values");
        assert_eq!((level(f32::NAN), level(-3.0), level(300.0)), (0, 0, 255));
    }

    /// Asserts that `p` (a tile's profiles: the frame's columns, the average's, the frame's rows,
    /// the average's) are the sums of `img` and `avg` inside the box `[x0, y0, x1, y1]` (up to
    /// the rounding of their order).
    pub(super) fn same_profiles(img: &RgbImage, avg: &[f32], p: [&[f32]; 4], [x0, y0, x1, y1]: [usize; 4]) {
        let w = img.width as usize;
        let pixel = |y: usize, x: usize| {
            let i = (y * w + x) * 3;
            let v = (img.data[i] as u32 + img.data[i + 1] as u32 + img.data[i + 2] as u32) as f32;
            [v, avg[i] + avg[i + 1] + avg[i + 2]]
        };
        for k in 0..2 {
            let cols: Vec<f32> = (x0..x1).map(|x| (y0..y1).map(|y| pixel(y, x)[k]).sum()).collect();
            let rows: Vec<f32> = (y0..y1).map(|y| (x0..x1).map(|x| pixel(y, x)[k]).sum()).collect();
            for (got, want) in [(p[k], &cols), (p[2 + k], &rows)] {
                assert_eq!(got.len(), want.len());
                for (g, w) in got.iter().zip(want) {
                    assert!(
                        (g - w).abs() <= 0.01 + 1e-5 * w.abs(),
                        "tile {x0},{y0}: profile {g} against {w}"
                    );
                }
            }
        }
    }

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
            assert_eq!(a.shift(), [0, 0], "a still scene is not moved (frame {t})");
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
        // The square's new place is this frame's pixels exactly; where it was, the background
        // (this frame's, or the average's from beside it: no square left there).
        for y in 20..28 {
            for x in 40..48 {
                let i = (y * w + x) * 3;
                assert_eq!(out.data[i..i + 3], moved.data[i..i + 3], "pixel {x},{y}");
            }
            for x in 10..18 {
                let i = (y * w + x) * 3;
                assert!(out.data[i..i + 3].iter().all(|&v| v.abs_diff(100) <= 20), "pixel {x},{y}");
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

    /// A scene's level at (x, y) when moved `off` pixels: a gradient and two objects of their
    /// own levels (edges in both directions), with a fine texture.
    fn scene(x: usize, y: usize, off: [i32; 2]) -> f32 {
        let (sx, sy) = (x as i32 - off[0], y as i32 - off[1]);
        let object = if (10..30).contains(&sx) && (5..20).contains(&sy) {
            80.0
        } else if (35..50).contains(&sx) && (25..45).contains(&sy) {
            -50.0
        } else {
            0.0
        };
        90.0 + 0.6 * (sx + sy) as f32 + object + 6.0 * (sx * 7 + sy * 3).rem_euclid(5) as f32
    }

    /// The textured scene, 64 × 48, moved `off` pixels, with noise (frame `t`'s).
    fn drifted(t: usize, off: [i32; 2]) -> RgbImage {
        let (w, h) = (64usize, 48usize);
        let mut data = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    let i = (y * w + x) * 3 + c;
                    data[i] = (scene(x, y, off) + noise(i, t, 20.0)).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        RgbImage { width: w as u32, height: h as u32, data }
    }

    /// The RMS difference of `out` from the noise-free scene at `off` (8 pixels in from the edges).
    fn residual(out: &RgbImage, off: [i32; 2]) -> f32 {
        let w = 64;
        let mut s = 0.0f32;
        let mut n = 0;
        for y in 8..40 {
            for x in 8..56 {
                for c in 0..3 {
                    s += (out.data[(y * w + x) * 3 + c] as f32 - scene(x, y, off)).powi(2);
                    n += 1;
                }
            }
        }
        (s / n as f32).sqrt()
    }

    #[test]
    fn a_drifting_scene_is_averaged_where_it_has_moved_to() {
        // The camera drifts 1 px right a frame, then 1 left and 2 down, then holds still.
        let path: Vec<[i32; 2]> = (0..6)
            .map(|t| [t, 0])
            .chain((1..4).map(|t| [5 - t, 2 * t]))
            .chain((0..3).map(|_| [2, 6]))
            .collect();
        let mut a = Average::default();
        let mut shifts = Vec::new();
        let mut last = 0.0;
        for (t, &off) in path.iter().enumerate() {
            let out = a.push(&drifted(t, off), 4).clone();
            shifts.push(a.shift());
            if t == 8 {
                // The last frame of the drift.
                last = residual(&out, off);
            }
        }
        // Uniform noise of ±20 levels: σ 11.5 in one frame; averaged over the drift, about 0.4 of
        // it where the scene now is, on the drift's last frame.
        let one = residual(&drifted(100, [2, 6]), [2, 6]);
        assert!(one > 10.0 && last < 0.6 * one, "one frame {one}, averaged {last}");
        let expected: Vec<[i32; 2]> = std::iter::once([0, 0])
            .chain(path.windows(2).map(|p| [p[1][0] - p[0][0], p[1][1] - p[0][1]]))
            .collect();
        assert_eq!(shifts, expected, "the shift the average followed, frame by frame");
        assert!(a.still_share() > 0.8, "{}", a.still_share());
    }

    #[test]
    fn a_small_scene_drifting_in_a_wide_noisy_field_is_followed() {
        // As `distance --still --drift` makes it: the scene 1/5 of a 160 × 120 frame's side, the
        // rest an even fill, noise of ±40 levels everywhere.
        let (w, h) = (160usize, 120usize);
        let frame = |t: usize, off: [i32; 2]| {
            let mut data = vec![0u8; w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let (sx, sy) = (x as i32 - 64 - off[0], y as i32 - 48 - off[1]);
                    let level = if (0..32).contains(&sx) && (0..24).contains(&sy) {
                        scene(sx as usize * 2, sy as usize * 2, [0, 0])
                    } else {
                        100.0
                    };
                    for c in 0..3 {
                        let i = (y * w + x) * 3 + c;
                        data[i] = (level + noise(i, t, 40.0)).round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
            RgbImage { width: w as u32, height: h as u32, data }
        };
        let mut a = Average::default();
        let mut shifts = Vec::new();
        for t in 0..8 {
            a.push(&frame(t, [t as i32, (t / 2) as i32]), 4);
            shifts.push(a.shift());
        }
        assert_eq!(shifts, [[0, 0], [1, 0], [1, 1], [1, 0], [1, 1], [1, 0], [1, 1], [1, 0]]);
    }

    #[test]
    fn moving_the_average_moves_every_pixel_and_keeps_only_the_counts_of_whole_blocks() {
        // Odd sides (the last block column and row hold one pixel), every shift a side of up to
        // 3 and the frame's size: each pixel is where the shift takes it, and a block keeps a
        // count only when every pixel it holds came from inside the frame (the least of theirs).
        for (w, h) in [(5usize, 3usize), (6, 4), (7, 5), (2, 1)] {
            for dx in -3..=3i32 {
                for dy in -3..=3i32 {
                    let (bw, bh) = (w.div_ceil(2), h.div_ceil(2));
                    let mut a = Average {
                        size: (w as u32, h as u32),
                        avg: (0..w * h * 3).map(|i| i as f32).collect(),
                        count: (0..bw * bh).map(|b| 2 + b as u8).collect(),
                        ..Average::default()
                    };
                    let (avg, count) = (a.avg.clone(), a.count.clone());
                    a.move_average([dx, dy], w, h);
                    let inside = |x: i32, y: i32| x >= 0 && y >= 0 && x < w as i32 && y < h as i32;
                    for y in 0..h as i32 {
                        for x in 0..w as i32 {
                            let (sx, sy) = (x - dx, y - dy);
                            if inside(sx, sy) {
                                let (i, j) =
                                    (((y * w as i32 + x) * 3) as usize, ((sy * w as i32 + sx) * 3) as usize);
                                assert_eq!(
                                    a.avg[i..i + 3],
                                    avg[j..j + 3],
                                    "{w}×{h} by ({dx}, {dy}) at ({x}, {y})"
                                );
                            }
                        }
                    }
                    for by in 0..bh {
                        for bx in 0..bw {
                            let pixels: Vec<(i32, i32)> = (2 * by..(2 * by + 2).min(h))
                                .flat_map(|y| {
                                    (2 * bx..(2 * bx + 2).min(w)).map(move |x| (x as i32, y as i32))
                                })
                                .collect();
                            let sources: Vec<(i32, i32)> =
                                pixels.iter().map(|&(x, y)| (x - dx, y - dy)).collect();
                            let want = if sources.iter().all(|&(x, y)| inside(x, y)) {
                                sources
                                    .iter()
                                    .map(|&(x, y)| count[(y as usize / 2) * bw + x as usize / 2])
                                    .min()
                                    .unwrap()
                            } else {
                                0
                            };
                            assert_eq!(
                                a.count[by * bw + bx],
                                want,
                                "{w}×{h} by ({dx}, {dy}), block ({bx}, {by})"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn an_even_noisy_field_is_averaged_whatever_shift_chance_gives() {
        // Nothing in view but the water's noise (±30 levels: σ 17): nothing lines up, a shift
        // may be taken by chance, and the field is averaged all the same.
        let mut a = Average::default();
        let mut out = RgbImage { width: 1, height: 1, data: vec![0; 3] };
        for t in 0..12 {
            let data = (0..160 * 120 * 3).map(|i| (100.0 + noise(i, t, 30.0)).round() as u8).collect();
            out = a.push(&RgbImage { width: 160, height: 120, data }, 4).clone();
            assert!(a.shift().iter().all(|d| d.abs() <= MAX_SHIFT));
        }
        let inner: Vec<f32> = (8..112)
            .flat_map(|y| out.data[(y * 160 + 8) * 3..(y * 160 + 152) * 3].iter().map(|&v| v as f32 - 100.0))
            .collect();
        let rms = (inner.iter().map(|v| v * v).sum::<f32>() / inner.len() as f32).sqrt();
        assert!(rms < 0.5 * 17.3, "{rms}");
    }

    #[test]
    fn a_still_scene_with_a_moving_hand_is_not_shifted() {
        // The scene holds still; a bright square (a hand) moves 2 px a frame across it.
        let mut a = Average::default();
        for t in 0..8 {
            let mut f = drifted(t, [0, 0]);
            for y in 30..38 {
                for x in 4 + 2 * t..12 + 2 * t {
                    f.data[(y * 64 + x) * 3..(y * 64 + x) * 3 + 3].fill(230);
                }
            }
            let out = a.push(&f, 4).clone();
            assert_eq!(a.shift(), [0, 0], "frame {t}");
            if t == 7 {
                // The scene above the square averaged.
                let mut s = 0.0f32;
                for y in 8..24 {
                    for x in 8..56 {
                        s += (out.data[(y * 64 + x) * 3] as f32 - scene(x, y, [0, 0])).powi(2);
                    }
                }
                let rms = (s / (16.0 * 48.0)).sqrt();
                assert!(rms < 6.0, "{rms}");
            }
        }
    }

    /// A 96 × 64 frame `t` with noise of ±30: a textured 16 × 16 "hand" at `at` moved (t, t)
    /// over the scene `background` gives.
    fn hand_over(t: usize, at: (usize, usize), background: impl Fn(usize, usize) -> f32) -> RgbImage {
        let (w, h) = (96usize, 64usize);
        let mut data = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let (hx, hy) = (x as i32 - (at.0 + t) as i32, y as i32 - (at.1 + t) as i32);
                let level = if (0..16).contains(&hx) && (0..16).contains(&hy) {
                    scene(hx as usize * 3, hy as usize * 3, [0, 0]) + 40.0
                } else {
                    background(x, y)
                };
                for c in 0..3 {
                    let i = (y * w + x) * 3 + c;
                    data[i] = (level + noise(i, t, 30.0)).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        RgbImage { width: w as u32, height: h as u32, data }
    }

    /// The RMS error of `out` over the middle 12 × 12 of [`hand_over`]'s hand on frame `t`.
    fn hand_residual(out: &RgbImage, t: usize, at: (usize, usize)) -> f32 {
        let mut s = 0.0f32;
        for hy in 2..14 {
            for hx in 2..14 {
                let (x, y) = (at.0 + t + hx, at.1 + t + hy);
                s += (out.data[(y * 96 + x) * 3] as f32 - scene(hx * 3, hy * 3, [0, 0]) - 40.0).powi(2);
            }
        }
        (s / 144.0).sqrt()
    }

    #[test]
    fn a_hand_moving_in_its_region_is_followed_and_stays_averaged() {
        // A still textured scene; a textured 16 × 16 "hand" moves 1 px right and down a frame. Given
        // where it is expected (its box and 6 px about), the average follows it there and the
        // hand is averaged where it now is; the scene is not shifted.
        let at = (30, 20);
        let (mut followed, mut not) =
            (Average { tiles: false, ..Average::default() }, Average { tiles: false, ..Average::default() });
        let mut tiled = Average::default();
        let (mut a, mut b) = (0.0, 0.0);
        for t in 0..8 {
            let f = hand_over(t, at, |x, y| scene(x % 64, y % 48, [0, 0]));
            let (x0, y0) = (30 + t as u32 - 7, 20 + t as u32 - 7);
            let region = PixelBox { x0, y0, x1: x0 + 30, y1: y0 + 30 };
            a = hand_residual(followed.push_following(&f, 4, &[region]), t, at);
            b = hand_residual(not.push(&f, 4), t, at);
            // With the tiles too: they run after the region moved the average, on profiles
            // made again where it did (checked against direct sums in `follow_tile`).
            tiled.push_following(&f, 4, &[region]);
            assert_eq!(followed.shift(), [0, 0], "frame {t}");
            if t > 0 {
                assert_eq!(followed.region_shifts(), &[[1, 1]], "frame {t}");
                assert_eq!(tiled.region_shifts(), &[[1, 1]], "frame {t}, with the tiles");
            }
        }
        // One frame's noise: ±30 is σ 17.3; with 4 frames followed, about 0.4 of it.
        assert!(a < 0.55 * 17.3, "followed: {a}");
        assert!(b > 0.75 * 17.3, "not followed: {b}");
    }

    #[test]
    fn a_hand_moving_before_a_smooth_background_is_followed_in_its_tile() {
        // No region given (a hand not tracked yet): a textured 16 × 16 hand moving 1 px right and
        // down a frame inside one tile, before a smooth background, is followed there while the
        // scene holds still.
        let background = |x: usize, y: usize| {
            if x < 32 {
                // Stripes across on the left, along on the right: the scene's profiles hold it
                // still on both axes; the hand's tile between is smooth.
                70.0 + 60.0 * ((x / 3) % 2) as f32
            } else if x >= 64 {
                70.0 + 60.0 * ((y / 3) % 2) as f32
            } else {
                80.0 + 0.4 * (x + y) as f32
            }
        };
        let at = (36, 4);
        let (mut tiled, mut not) = (Average::default(), Average { tiles: false, ..Average::default() });
        let (mut a, mut b) = (0.0, 0.0);
        for t in 0..8 {
            let f = hand_over(t, at, background);
            a = hand_residual(tiled.push(&f, 4), t, at);
            b = hand_residual(not.push(&f, 4), t, at);
            assert_eq!(tiled.shift(), [0, 0], "frame {t}: the scene holds still");
        }
        assert!(a < 0.55 * 17.3, "followed in its tile: {a}");
        assert!(b > 0.75 * 17.3, "not followed: {b}");
    }

    #[test]
    fn regions_outside_odd_or_tiny_frames_are_clipped_or_skipped() {
        // Frames of odd sides and smaller than a region, and regions partly or wholly outside,
        // backwards, or at the type's end: each frame is averaged to its own size, no panic, and
        // a region that cannot be followed reports no shift.
        let weird = [
            PixelBox { x0: 0, y0: 0, x1: u32::MAX, y1: u32::MAX },
            PixelBox { x0: 30, y0: 5, x1: 2, y1: 1 },
            PixelBox { x0: u32::MAX - 3, y0: 0, x1: u32::MAX, y1: 9 },
            PixelBox { x0: 5, y0: 3, x1: 40, y1: 20 },
        ];
        for (w, h) in [(1, 1), (3, 2), (9, 9), (33, 17), (8, 8)] {
            let mut a = Average::default();
            for t in 0..4 {
                let data = (0..w * h * 3).map(|i| (100.0 + noise(i, t, 20.0)) as u8).collect();
                let img = RgbImage { width: w as u32, height: h as u32, data };
                let out = a.push_following(&img, 4, &weird).clone();
                assert_eq!((out.width, out.height, out.data.len()), (w as u32, h as u32, w * h * 3));
                if t > 0 {
                    assert_eq!(a.region_shifts().len(), 4, "{w} × {h}");
                    assert_eq!(a.region_shifts()[1], [0, 0], "a backwards box is not followed");
                    assert_eq!(a.region_shifts()[2], [0, 0], "a box past the frame is not followed");
                }
            }
        }
    }

    impl Average {
        fn clone_push(&mut self, img: &RgbImage, frames: u8) -> Vec<u8> {
            self.push(img, frames).data.clone()
        }
    }
}
