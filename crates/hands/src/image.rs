//! The affine crop that turns a rotated region of interest of an [`RgbImage`] into a model input
//! tensor, the way MediaPipe's ImageToTensorCalculator (OpenCV path) does it: `warpPerspective`
//! with bilinear interpolation on the 8-bit image — source coordinates in 1/32 pixel steps, 15-bit
//! fixed-point weights, the result rounded to 8 bits — then scaled to [0, 1]. Images are decoded
//! elsewhere (`diversign-media`); the type is `diversign-core`'s.

pub use diversign_core::image::{PixelBox, RgbImage, MAX_SIDE};

/// How pixels outside the image are filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    /// Zero (palm detection's letterbox).
    Zero,
    /// Nearest edge pixel (the landmark crop).
    Replicate,
}

/// A rotated rectangle in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelRect {
    /// Centre x.
    pub cx: f32,
    /// Centre y.
    pub cy: f32,
    /// Width.
    pub w: f32,
    /// Height.
    pub h: f32,
    /// Rotation in radians (clockwise on screen, y down).
    pub rotation: f32,
}

const TAB: i32 = 32;

/// Bilinear weights for each (fy, fx) in 1/32 steps, in 15-bit fixed point, summing to 32768.
fn weight_table() -> &'static [[i32; 4]; 1024] {
    use std::sync::OnceLock;
    static T: OnceLock<[[i32; 4]; 1024]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [[0i32; 4]; 1024];
        for fy in 0..32 {
            for fx in 0..32 {
                let (x, y) = (fx as f32 / 32.0, fy as f32 / 32.0);
                let w = [(1.0 - y) * (1.0 - x), (1.0 - y) * x, y * (1.0 - x), y * x];
                let mut iw = w.map(|v| (v * 32768.0).round() as i32);
                let diff: i32 = iw.iter().sum::<i32>() - 32768;
                if diff != 0 {
                    let k = if diff < 0 {
                        (0..4).max_by_key(|&k| iw[k]).unwrap_or(0)
                    } else {
                        (0..4).min_by_key(|&k| iw[k]).unwrap_or(0)
                    };
                    iw[k] -= diff;
                }
                t[(fy * 32 + fx) as usize] = iw;
            }
        }
        t
    })
}

/// `v / 255` for every byte value.
fn unit_lut() -> &'static [f32; 256] {
    use std::sync::OnceLock;
    static T: OnceLock<[f32; 256]> = OnceLock::new();
    T.get_or_init(|| std::array::from_fn(|i| i as f32 / 255.0))
}

/// Round half to even (OpenCV's `cvRound`) without a libm call: adding and subtracting 1.5·2⁵²
/// leaves the nearest integer under the default rounding mode. Valid for |v| < 2⁵¹.
#[inline(always)]
fn round_even(v: f64) -> i32 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    ((v + MAGIC) - MAGIC) as i32
}

/// Samples `roi` of `img` into `out` (`out_w × out_h × 3` floats in [0, 1], NHWC), mapping the
/// rectangle's corners onto the tensor's edges. One pass, straight into the tensor; no allocation.
/// Pixels whose four source pixels lie inside the image go eight at a time through AVX2 gathers
/// where the CPU has them (the same integer arithmetic, so the same values bit for bit).
pub fn crop_to_tensor(
    img: &RgbImage,
    roi: &PixelRect,
    out_w: usize,
    out_h: usize,
    border: Border,
    out: &mut [f32],
) {
    crop_impl(img, roi, out_w, out_h, border, out, simd_available());
}

/// Whether the AVX2 gather path can run on this CPU (checked once).
fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static HAS: OnceLock<bool> = OnceLock::new();
        *HAS.get_or_init(|| std::arch::is_x86_feature_detected!("avx2"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The source image as the gathers see it: pixels, row stride in bytes, size, bilinear weights.
#[derive(Clone, Copy)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))] // only the x86-64 gathers read it
struct Src<'a> {
    data: &'a [u8],
    stride: usize,
    w: i32,
    h: i32,
    table: &'a [[i32; 4]; 1024],
}

/// Eight output pixels from their 1/32-pixel source coordinates `xs`, `ys` (8 each) into `out`
/// (24 floats), when all eight read inside the image (`x0 + 2 < w`, `y0 + 1 < h`, so every 4-byte
/// gather stays in the buffer); returns false, writing nothing, otherwise.
///
/// # Safety
/// The CPU must support AVX2; `data` must be the `w × h` RGB image with rows of `stride` bytes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn gather8_avx2(src: Src, xs: &[i32], ys: &[i32], out: &mut [f32]) -> bool {
    use std::arch::x86_64::*;
    let Src { data, stride, w, h, table } = src;
    if xs.len() < 8 || ys.len() < 8 || out.len() < 24 || data.len() < stride * h.max(0) as usize {
        return false;
    }
    let xi = _mm256_loadu_si256(xs.as_ptr() as *const __m256i);
    let yi = _mm256_loadu_si256(ys.as_ptr() as *const __m256i);
    let (x0, y0) = (_mm256_srai_epi32::<5>(xi), _mm256_srai_epi32::<5>(yi));
    let minus1 = _mm256_set1_epi32(-1);
    let inside = _mm256_and_si256(
        _mm256_and_si256(_mm256_cmpgt_epi32(x0, minus1), _mm256_cmpgt_epi32(y0, minus1)),
        _mm256_and_si256(
            _mm256_cmpgt_epi32(_mm256_set1_epi32(w - 2), x0),
            _mm256_cmpgt_epi32(_mm256_set1_epi32(h - 1), y0),
        ),
    );
    if _mm256_movemask_epi8(inside) != -1 {
        return false;
    }
    let st = _mm256_set1_epi32(stride as i32);
    let idx = _mm256_add_epi32(_mm256_mullo_epi32(y0, st), _mm256_mullo_epi32(x0, _mm256_set1_epi32(3)));
    let three = _mm256_set1_epi32(3);
    let base = data.as_ptr() as *const i32;
    // SAFETY (all gathers): every lane is inside the image as checked above, and the furthest
    // 4-byte read ends 2 bytes before the end of the buffer.
    let p00 = _mm256_i32gather_epi32::<1>(base, idx);
    let p01 = _mm256_i32gather_epi32::<1>(base, _mm256_add_epi32(idx, three));
    let idx1 = _mm256_add_epi32(idx, st);
    let p10 = _mm256_i32gather_epi32::<1>(base, idx1);
    let p11 = _mm256_i32gather_epi32::<1>(base, _mm256_add_epi32(idx1, three));
    let f31 = _mm256_set1_epi32(31);
    let widx = _mm256_slli_epi32::<2>(_mm256_add_epi32(
        _mm256_slli_epi32::<5>(_mm256_and_si256(yi, f31)),
        _mm256_and_si256(xi, f31),
    ));
    let tb = table.as_ptr() as *const i32;
    let one = _mm256_set1_epi32(1);
    let w0 = _mm256_i32gather_epi32::<4>(tb, widx);
    let w1 = _mm256_i32gather_epi32::<4>(tb, _mm256_add_epi32(widx, one));
    let w2 = _mm256_i32gather_epi32::<4>(tb, _mm256_add_epi32(widx, _mm256_set1_epi32(2)));
    let w3 = _mm256_i32gather_epi32::<4>(tb, _mm256_add_epi32(widx, three));
    let (byte, half, s255) = (_mm256_set1_epi32(0xff), _mm256_set1_epi32(1 << 14), _mm256_set1_ps(255.0));
    let mut ch = [[0f32; 8]; 3];
    for (c, dst) in ch.iter_mut().enumerate() {
        let sh = _mm256_set1_epi32(8 * c as i32);
        let v = |p: __m256i| _mm256_and_si256(_mm256_srlv_epi32(p, sh), byte);
        let sum = _mm256_add_epi32(
            _mm256_add_epi32(_mm256_mullo_epi32(v(p00), w0), _mm256_mullo_epi32(v(p01), w1)),
            _mm256_add_epi32(_mm256_mullo_epi32(v(p10), w2), _mm256_mullo_epi32(v(p11), w3)),
        );
        let r = _mm256_and_si256(_mm256_srai_epi32::<15>(_mm256_add_epi32(sum, half)), byte);
        _mm256_storeu_ps(dst.as_mut_ptr(), _mm256_div_ps(_mm256_cvtepi32_ps(r), s255));
    }
    for (k, o) in out.chunks_exact_mut(3).take(8).enumerate() {
        o.copy_from_slice(&[ch[0][k], ch[1][k], ch[2][k]]);
    }
    true
}

/// Reads one byte per cache line of the image rows and columns the crop will sample (`b`, from
/// [`crop_bounds`]), front to back: after a model run the frame is out of the caches, and a
/// sequential sweep the hardware prefetches is much cheaper than the same lines fetched one miss
/// at a time by the crop's scattered reads.
fn warm_rows(img: &RgbImage, b: PixelBox) {
    let stride = img.width as usize * 3;
    let (cx0, cx1) = (b.x0 as usize, b.x1 as usize);
    let mut acc = 0u8;
    for y in b.y0 as usize..b.y1 as usize {
        if let Some(row) = img.data.get(y * stride + cx0 * 3..y * stride + cx1 * 3) {
            for b in row.iter().step_by(64) {
                acc ^= *b;
            }
        }
    }
    std::hint::black_box(acc);
}

/// The affine map of a crop, in 1/32 pixels: source = (ox, oy) + x · (ax, ay) + y · (bx, by) for
/// output pixel (x, y) — `centre + R · ((x / W − ½)·w, (y / H − ½)·h)`.
fn affine(roi: &PixelRect, out_w: usize, out_h: usize) -> [f64; 6] {
    let (c, s) = (roi.rotation.cos() as f64, roi.rotation.sin() as f64);
    let t = TAB as f64;
    let ax = t * c * roi.w as f64 / out_w as f64;
    let ay = t * s * roi.w as f64 / out_w as f64;
    let bx = -t * s * roi.h as f64 / out_h as f64;
    let by = t * c * roi.h as f64 / out_h as f64;
    let ox = t * (roi.cx as f64 - 0.5 * (c * roi.w as f64 - s * roi.h as f64));
    let oy = t * (roi.cy as f64 - 0.5 * (s * roi.w as f64 + c * roi.h as f64));
    [ax, ay, bx, by, ox, oy]
}

/// The pixels of an `img_w × img_h` image that [`crop_to_tensor`] reads for `roi` into an
/// `out_w × out_h` tensor: the bounding box of the rectangle's corners, widened by the bilinear
/// neighbour and the 1/32-pixel rounding, clamped to the image — a crop beyond an edge reads the
/// edge's pixels, so the box keeps at least one row and column. The whole image when the
/// rectangle is not finite.
pub fn crop_bounds(img_w: u32, img_h: u32, roi: &PixelRect, out_w: usize, out_h: usize) -> PixelBox {
    let whole = PixelBox { x0: 0, y0: 0, x1: img_w, y1: img_h };
    if img_w == 0 || img_h == 0 || out_w == 0 || out_h == 0 {
        return whole;
    }
    let [ax, ay, bx, by, ox, oy] = affine(roi, out_w, out_h);
    let (ow, oh) = (out_w as f64, out_h as f64);
    let corners = [(ox, oy), (ox + ax * ow, oy + ay * ow), (ox + bx * oh, oy + by * oh)];
    let corners = [corners[0], corners[1], corners[2], (ox + ax * ow + bx * oh, oy + ay * ow + by * oh)];
    let t = TAB as f64;
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for (x, y) in corners {
        (x0, y0, x1, y1) = (x0.min(x / t), y0.min(y / t), x1.max(x / t), y1.max(y / t));
    }
    if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
        return whole;
    }
    let (w, h) = (img_w as f64, img_h as f64);
    PixelBox {
        x0: (x0.floor() - 1.0).clamp(0.0, w - 1.0) as u32,
        y0: (y0.floor() - 1.0).clamp(0.0, h - 1.0) as u32,
        x1: (x1.floor() + 2.0).clamp(1.0, w) as u32,
        y1: (y1.floor() + 2.0).clamp(1.0, h) as u32,
    }
}

/// [`crop_to_tensor`], with the AVX2 path on or off (`simd`; off is the reference).
fn crop_impl(
    img: &RgbImage,
    roi: &PixelRect,
    out_w: usize,
    out_h: usize,
    border: Border,
    out: &mut [f32],
    simd: bool,
) {
    let [ax, ay, bx, by, ox, oy] = affine(roi, out_w, out_h);
    let t = TAB as f64;
    let (w, h) = (img.width as i32, img.height as i32);
    let stride = img.width as usize * 3;
    let table = weight_table();
    let data = &img.data;
    // Coordinates far outside are clamped so that the integer maths cannot overflow.
    let lim = (16.0 * (w.max(h) as f64 + out_w as f64 + out_h as f64)) * t;
    warm_rows(img, crop_bounds(img.width, img.height, roi, out_w, out_h));
    let px = |x: i32, y: i32, ch: usize| -> i32 {
        match border {
            Border::Zero => {
                if x < 0 || y < 0 || x >= w || y >= h {
                    0
                } else {
                    data[y as usize * stride + x as usize * 3 + ch] as i32
                }
            }
            Border::Replicate => {
                let (x, y) = (x.clamp(0, w - 1), y.clamp(0, h - 1));
                data[y as usize * stride + x as usize * 3 + ch] as i32
            }
        }
    };
    // Weights are non-negative and sum to 2^15, so the rounded value is always 0..=255.
    let lut = unit_lut();
    let finish = |v: i32| lut[(((v + (1 << 14)) >> 15) & 0xff) as usize];
    // Two passes per row: the integer source coordinates of every output pixel (a tight loop the
    // compiler vectorises), then the gathers.
    let mut xs = [0i32; 512];
    let mut ys = [0i32; 512];
    let chunk = out_w.min(512);
    for (yy, row) in out.chunks_exact_mut(out_w * 3).take(out_h).enumerate() {
        let (rx, ry) = (ox + bx * yy as f64, oy + by * yy as f64);
        for start in (0..out_w).step_by(chunk) {
            let n = chunk.min(out_w - start);
            let line = Line { rx, ry, ax, ay, lim };
            if !(simd && coords_simd(line, start, &mut xs[..n], &mut ys[..n])) {
                for k in 0..n {
                    (xs[k], ys[k]) = line.at((start + k) as f64);
                }
            }
            let row = &mut row[start * 3..(start + n) * 3];
            let pixel = |o: &mut [f32], xi: i32, yi: i32| {
                let (x0, y0) = (xi >> 5, yi >> 5);
                let wt = &table[((yi & 31) * 32 + (xi & 31)) as usize];
                if x0 >= 0 && y0 >= 0 && x0 + 1 < w && y0 + 1 < h {
                    let i = y0 as usize * stride + x0 as usize * 3;
                    let (r0, r1) = (&data[i..i + 6], &data[i + stride..i + stride + 6]);
                    for ch in 0..3 {
                        let v = r0[ch] as i32 * wt[0]
                            + r0[ch + 3] as i32 * wt[1]
                            + r1[ch] as i32 * wt[2]
                            + r1[ch + 3] as i32 * wt[3];
                        o[ch] = finish(v);
                    }
                } else if border == Border::Zero && (x0 + 1 < 0 || y0 + 1 < 0 || x0 >= w || y0 >= h) {
                    o.fill(0.0);
                } else {
                    for (ch, o) in o.iter_mut().enumerate() {
                        let v = px(x0, y0, ch) * wt[0]
                            + px(x0 + 1, y0, ch) * wt[1]
                            + px(x0, y0 + 1, ch) * wt[2]
                            + px(x0 + 1, y0 + 1, ch) * wt[3];
                        *o = finish(v);
                    }
                }
            };
            // Groups of eight through the AVX2 gathers; a group they decline (near an edge) and
            // the tail go pixel by pixel.
            let src = Src { data, stride, w, h, table };
            let done = if simd { gather_run(src, &xs[..n], &ys[..n], row) } else { 0 };
            for g in 0..n.div_ceil(8) {
                let (k0, k1) = (g * 8, (g * 8 + 8).min(n));
                let out8 = &mut row[k0 * 3..k1 * 3];
                if done & (1u64 << g) != 0 {
                    continue;
                }
                for ((o, &xi), &yi) in out8.chunks_exact_mut(3).zip(&xs[k0..k1]).zip(&ys[k0..k1]) {
                    pixel(o, xi, yi);
                }
            }
        }
    }
}

/// One output row's source coordinates, in 1/32 pixels: `(rx + ax·x, ry + ay·x)` for output
/// column x, clamped to ±`lim`.
#[derive(Clone, Copy)]
struct Line {
    rx: f64,
    ry: f64,
    ax: f64,
    ay: f64,
    lim: f64,
}

impl Line {
    /// Integer source coordinates of output column `xx`, rounded half to even.
    #[inline(always)]
    fn at(&self, xx: f64) -> (i32, i32) {
        (
            round_even((self.rx + self.ax * xx).clamp(-self.lim, self.lim)),
            round_even((self.ry + self.ay * xx).clamp(-self.lim, self.lim)),
        )
    }
}

/// The source coordinates of one run of output pixels, four at a time with AVX2 (the same f64
/// operations in the same order as the scalar loop, no fused multiply-add, so the same integers);
/// false when the CPU lacks AVX2 and nothing was written.
fn coords_simd(line: Line, start: usize, xs: &mut [i32], ys: &mut [i32]) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if simd_available() {
            // SAFETY: AVX2 is present (checked above).
            unsafe { coords_avx2(line, start, xs, ys) };
            return true;
        }
    }
    let _ = (line, start, xs, ys);
    false
}

/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn coords_avx2(line: Line, start: usize, xs: &mut [i32], ys: &mut [i32]) {
    use std::arch::x86_64::*;
    let Line { rx, ry, ax, ay, lim } = line;
    let n = xs.len().min(ys.len());
    let magic = _mm256_set1_pd(6_755_399_441_055_744.0);
    let (hi, lo) = (_mm256_set1_pd(lim), _mm256_set1_pd(-lim));
    let (vrx, vry, vax, vay) =
        (_mm256_set1_pd(rx), _mm256_set1_pd(ry), _mm256_set1_pd(ax), _mm256_set1_pd(ay));
    let round = |v: __m256d| {
        let c = _mm256_max_pd(_mm256_min_pd(v, hi), lo);
        _mm256_cvtpd_epi32(_mm256_sub_pd(_mm256_add_pd(c, magic), magic))
    };
    let mut k = 0;
    while k + 4 <= n {
        let b = (start + k) as f64;
        let xx = _mm256_set_pd(b + 3.0, b + 2.0, b + 1.0, b);
        let x = round(_mm256_add_pd(vrx, _mm256_mul_pd(vax, xx)));
        let y = round(_mm256_add_pd(vry, _mm256_mul_pd(vay, xx)));
        _mm_storeu_si128(xs.as_mut_ptr().add(k) as *mut __m128i, x);
        _mm_storeu_si128(ys.as_mut_ptr().add(k) as *mut __m128i, y);
        k += 4;
    }
    for k in k..n {
        (xs[k], ys[k]) = line.at((start + k) as f64);
    }
}

/// The full groups of eight pixels of a run (≤ 512 pixels) through [`gather8_avx2`] when the CPU
/// has AVX2; returns a bit per group, set when the group was written.
fn gather_run(src: Src, xs: &[i32], ys: &[i32], out: &mut [f32]) -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        if simd_available() {
            // SAFETY: AVX2 is present; `data` is the `w × h` image with rows of `stride` bytes.
            return unsafe { gather_run_avx2(src, xs, ys, out) };
        }
    }
    let _ = (src, xs, ys, out);
    0
}

/// # Safety
/// As [`gather8_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gather_run_avx2(src: Src, xs: &[i32], ys: &[i32], out: &mut [f32]) -> u64 {
    let n = xs.len().min(ys.len()).min(out.len() / 3).min(512);
    let mut done = 0u64;
    for g in 0..n / 8 {
        let k = g * 8;
        // SAFETY: as this function's contract.
        if unsafe { gather8_avx2(src, &xs[k..k + 8], &ys[k..k + 8], &mut out[k * 3..k * 3 + 24]) } {
            done |= 1 << g;
        }
    }
    done
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> RgbImage {
        let mut d = Vec::new();
        for y in 0..h {
            for x in 0..w {
                d.extend_from_slice(&[(x % 256) as u8, (y % 256) as u8, 128]);
            }
        }
        RgbImage::new(w, h, d).unwrap()
    }

    #[test]
    fn simd_crop_equals_the_scalar_crop_bit_for_bit() {
        if !simd_available() {
            return; // nothing to compare on this CPU
        }
        // Pseudo-random pixels (an LCG), so every channel and weight combination is exercised.
        let mut state = 12345u32;
        let mut rnd = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            state >> 8
        };
        for (iw, ih) in [(97u32, 61u32), (640, 480), (9, 9)] {
            let data: Vec<u8> = (0..iw * ih * 3).map(|_| rnd() as u8).collect();
            let img = RgbImage::new(iw, ih, data).unwrap();
            let mut checked = 0;
            for case in 0..60 {
                let mut r = |n: u32| (rnd() % n) as f32;
                let roi = PixelRect {
                    cx: r(iw + 40) - 20.0 + r(100) / 100.0,
                    cy: r(ih + 40) - 20.0 + r(100) / 100.0,
                    w: 4.0 + r(iw * 2),
                    h: 4.0 + r(ih * 2),
                    rotation: (r(6284) / 1000.0) - std::f32::consts::PI,
                };
                let border = if case % 2 == 0 { Border::Zero } else { Border::Replicate };
                let (ow, oh) = if case % 3 == 0 { (192, 192) } else { (224, 224) };
                let mut a = vec![0.0; ow * oh * 3];
                let mut b = vec![0.0; ow * oh * 3];
                crop_impl(&img, &roi, ow, oh, border, &mut a, true);
                crop_impl(&img, &roi, ow, oh, border, &mut b, false);
                let same = a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{iw}×{ih} case {case}: {roi:?} {border:?}");
                checked += a.iter().filter(|v| **v != 0.0).count();
            }
            assert!(checked > 0);
        }
    }

    #[test]
    fn a_crop_reads_no_pixel_outside_its_bounds() {
        // Every pixel outside `crop_bounds` replaced: the crop must not change, with either border,
        // with and without the gathers, rotated, small and large, inside, across and beyond the
        // edges.
        let mut state = 777u32;
        let mut rnd = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            state >> 8
        };
        let (iw, ih) = (160u32, 120u32);
        let data: Vec<u8> = (0..iw * ih * 3).map(|_| rnd() as u8).collect();
        let img = RgbImage::new(iw, ih, data).unwrap();
        let mut smaller = 0;
        for case in 0..200 {
            let mut r = |n: u32| (rnd() % n) as f32;
            let roi = PixelRect {
                cx: r(iw + 100) - 50.0 + r(100) / 100.0,
                cy: r(ih + 100) - 50.0 + r(100) / 100.0,
                w: 2.0 + r(iw),
                h: 2.0 + r(ih),
                rotation: (r(6284) / 1000.0) - std::f32::consts::PI,
            };
            let border = if case % 2 == 0 { Border::Zero } else { Border::Replicate };
            let (ow, oh) = if case % 3 == 0 { (192, 192) } else { (224, 224) };
            let b = crop_bounds(iw, ih, &roi, ow, oh);
            assert!(b.x0 < b.x1 && b.y0 < b.y1 && b.x1 <= iw && b.y1 <= ih, "{b:?}");
            if (b.x1 - b.x0) * (b.y1 - b.y0) < iw * ih {
                smaller += 1;
            }
            let mut other = img.clone();
            for y in 0..ih {
                for x in 0..iw {
                    if !(b.x0..b.x1).contains(&x) || !(b.y0..b.y1).contains(&y) {
                        let i = ((y * iw + x) * 3) as usize;
                        other.data[i..i + 3].copy_from_slice(&[rnd() as u8, 7, 250]);
                    }
                }
            }
            for simd in [false, simd_available()] {
                let mut a = vec![0.0; ow * oh * 3];
                let mut o = vec![0.0; ow * oh * 3];
                crop_impl(&img, &roi, ow, oh, border, &mut a, simd);
                crop_impl(&other, &roi, ow, oh, border, &mut o, simd);
                assert!(a == o, "case {case}: {roi:?} {border:?} reads outside {b:?}");
            }
        }
        assert!(smaller > 100, "most crops read part of the image: {smaller}");
    }

    #[test]
    fn identity_crop_reproduces_pixels() {
        let img = gradient(64, 48);
        let roi = PixelRect { cx: 32.0, cy: 24.0, w: 64.0, h: 48.0, rotation: 0.0 };
        let mut out = vec![0.0; 64 * 48 * 3];
        crop_to_tensor(&img, &roi, 64, 48, Border::Zero, &mut out);
        for (a, b) in out.iter().zip(&img.data) {
            assert_eq!((a * 255.0).round() as u8, *b);
        }
    }

    #[test]
    fn half_turn_flips_the_image() {
        let img = gradient(64, 48);
        let roi = PixelRect { cx: 31.5, cy: 23.5, w: 64.0, h: 48.0, rotation: std::f32::consts::PI };
        let mut out = vec![0.0; 64 * 48 * 3];
        crop_to_tensor(&img, &roi, 64, 48, Border::Replicate, &mut out);
        // Output (0, 0) samples the source's bottom-right pixel.
        assert_eq!((out[0] * 255.0).round() as u8, 63);
        assert_eq!((out[1] * 255.0).round() as u8, 47);
    }

    #[test]
    fn letterbox_is_zero_outside() {
        let img = gradient(64, 32);
        // A square ROI taller than the image: rows above and below are zero.
        let roi = PixelRect { cx: 32.0, cy: 16.0, w: 64.0, h: 64.0, rotation: 0.0 };
        let mut out = vec![1.0; 32 * 32 * 3];
        crop_to_tensor(&img, &roi, 32, 32, Border::Zero, &mut out);
        assert!(out[..32 * 3 * 4].iter().all(|&v| v == 0.0), "top rows are letterbox");
        assert!(out[32 * 3 * 16 + 2] > 0.4, "the middle is image");
    }

    #[test]
    fn rounding_is_half_to_even() {
        assert_eq!(round_even(2.5), 2);
        assert_eq!(round_even(3.5), 4);
        assert_eq!(round_even(-2.5), -2);
        assert_eq!(round_even(-2.6), -3);
        assert_eq!(round_even(7.49), 7);
    }

    #[test]
    fn far_outside_rois_do_not_overflow() {
        let img = gradient(8, 8);
        let roi = PixelRect { cx: 1e9, cy: -1e9, w: 1e9, h: 1e9, rotation: 0.3 };
        let mut out = vec![1.0; 4 * 4 * 3];
        crop_to_tensor(&img, &roi, 4, 4, Border::Zero, &mut out);
        assert!(out.iter().all(|&v| v == 0.0));
        crop_to_tensor(&img, &roi, 4, 4, Border::Replicate, &mut out);
        assert!(out.iter().all(|v| v.is_finite()));
    }
}
