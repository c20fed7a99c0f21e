//! Separable Gaussian blur of one `f32` plane, edges replicated: the luminance denoiser of the
//! conditioning (and the underwater generator's forward scatter).

/// The normalised taps of a Gaussian of standard deviation `sigma`, radius `ceil(2.5 sigma)`.
pub fn kernel(sigma: f32) -> Vec<f32> {
    let mut k = Vec::new();
    kernel_into(sigma, &mut k);
    k
}

/// [`kernel`] into `k` (its buffer reused).
pub fn kernel_into(sigma: f32, k: &mut Vec<f32>) {
    let r = (2.5 * sigma).ceil().max(1.0) as usize;
    k.clear();
    k.extend((0..=2 * r).map(|i| (-((i as f32 - r as f32).powi(2)) / (2.0 * sigma * sigma)).exp()));
    let s: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
}

/// Blurs `plane` (`w × h`, row-major) in place with a Gaussian of standard deviation `sigma`
/// pixels; `tmp` is scratch space (resized as needed). Does nothing for `sigma` ≤ 0 or an empty
/// plane.
pub fn gaussian(plane: &mut [f32], w: usize, h: usize, sigma: f32, tmp: &mut Vec<f32>) {
    if sigma <= 0.0 {
        return;
    }
    convolve(plane, w, h, &kernel(sigma), tmp);
}

/// Convolves `plane` (`w × h`) in place with the separable kernel `k` (odd length) along both
/// axes, edges replicated; `tmp` is scratch. Does nothing for an empty plane or kernel.
pub fn convolve(plane: &mut [f32], w: usize, h: usize, k: &[f32], tmp: &mut Vec<f32>) {
    if w == 0 || h == 0 || k.is_empty() || plane.len() != w * h {
        return;
    }
    let r = k.len() / 2;
    // Horizontal: each row padded with `r` replicated pixels a side, then one axpy per tap (the
    // inner loops run over contiguous memory and vectorise).
    let mut pad = vec![0.0f32; w + 2 * r];
    tmp.resize(w * h, 0.0);
    for y in 0..h {
        let row = &plane[y * w..(y + 1) * w];
        pad[..r].fill(row[0]);
        pad[r..r + w].copy_from_slice(row);
        pad[r + w..].fill(row[w - 1]);
        let out = &mut tmp[y * w..(y + 1) * w];
        out.fill(0.0);
        for (i, &kw) in k.iter().enumerate() {
            for (o, &p) in out.iter_mut().zip(&pad[i..i + w]) {
                *o += kw * p;
            }
        }
    }
    // Vertical: each output row a weighted sum of the (clamped) rows around it.
    for y in 0..h {
        let out = &mut plane[y * w..(y + 1) * w];
        out.fill(0.0);
        for (i, &kw) in k.iter().enumerate() {
            let src = (y + i).saturating_sub(r).min(h - 1);
            for (o, &p) in out.iter_mut().zip(&tmp[src * w..(src + 1) * w]) {
                *o += kw * p;
            }
        }
    }
}

/// [`convolve`]'s result on the rectangle `x0..x1 × y0..y1` of `plane` alone, bit for bit the
/// same values (the same taps, summed in the same order), into `out` (`(x1 − x0) × (y1 − y0)`,
/// row-major). It reads `plane` only within `k.len() / 2` pixels of the rectangle (clamped to the
/// plane), so only those need to hold the input; `tmp` (`w × h`) and `pad` (a row) are scratch,
/// resized as needed. The rectangle must lie inside the plane.
#[allow(clippy::too_many_arguments)] // a plane, its size, a kernel and a rectangle
pub fn convolve_region(
    plane: &[f32],
    w: usize,
    h: usize,
    k: &[f32],
    (x0, x1): (usize, usize),
    (y0, y1): (usize, usize),
    (tmp, pad): (&mut Vec<f32>, &mut Vec<f32>),
    out: &mut Vec<f32>,
) {
    out.clear();
    if w == 0 || h == 0 || k.is_empty() || plane.len() != w * h || x1 > w || y1 > h || x0 >= x1 || y0 >= y1 {
        return;
    }
    let r = k.len() / 2;
    tmp.resize(w * h, 0.0);
    let n = x1 - x0;
    // Horizontal, on the rows the vertical pass reads: the row's segment padded with the pixels
    // `r` either side (replicated beyond the plane's edge), then one axpy per tap — per output
    // pixel the same sum in the same order as `convolve`'s.
    pad.resize(n + 2 * r, 0.0);
    let (ry0, ry1) = (y0.saturating_sub(r), (y1 + r).min(h));
    for y in ry0..ry1 {
        let row = &plane[y * w..(y + 1) * w];
        for (j, p) in pad.iter_mut().enumerate() {
            *p = row[(x0 + j).saturating_sub(r).min(w - 1)];
        }
        let o = &mut tmp[y * w + x0..y * w + x1];
        o.fill(0.0);
        for (i, &kw) in k.iter().enumerate() {
            for (o, &p) in o.iter_mut().zip(&pad[i..i + n]) {
                *o += kw * p;
            }
        }
    }
    out.resize(n * (y1 - y0), 0.0);
    for (y, o) in (y0..y1).zip(out.chunks_exact_mut(n)) {
        o.fill(0.0);
        for (i, &kw) in k.iter().enumerate() {
            let src = (y + i).saturating_sub(r).min(h - 1);
            for (o, &p) in o.iter_mut().zip(&tmp[src * w + x0..src * w + x1]) {
                *o += kw * p;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_normalised_and_symmetric() {
        let k = kernel(1.5);
        assert_eq!(k.len(), 2 * 4 + 1);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!((k[0] - k[8]).abs() < 1e-7 && k[4] > k[3]);
    }

    #[test]
    fn blur_keeps_a_constant_and_spreads_an_impulse() {
        let (w, h) = (9, 7);
        let mut flat = vec![0.25f32; w * h];
        let mut tmp = Vec::new();
        gaussian(&mut flat, w, h, 2.0, &mut tmp);
        assert!(flat.iter().all(|v| (v - 0.25).abs() < 1e-6));
        let mut dot = vec![0.0f32; w * h];
        dot[3 * w + 4] = 1.0;
        gaussian(&mut dot, w, h, 1.0, &mut tmp);
        let sum: f32 = dot.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "mass kept inside the image: {sum}");
        assert!(dot[3 * w + 4] < 0.2 && dot[3 * w + 5] > 0.05 && dot[2 * w + 4] > 0.05);
        assert!((dot[3 * w + 3] - dot[3 * w + 5]).abs() < 1e-6, "symmetric");
    }

    #[test]
    fn a_region_is_blurred_bit_for_bit_as_the_whole_plane_from_its_neighbourhood_alone() {
        let (w, h) = (37, 23);
        let plane: Vec<f32> = (0..w * h).map(|i| ((i * 7919) % 251) as f32 * 0.37).collect();
        let k = kernel(1.25);
        let r = k.len() / 2;
        let mut whole = plane.clone();
        let mut tmp = Vec::new();
        convolve(&mut whole, w, h, &k, &mut tmp);
        let mut out = Vec::new();
        // Inside, and against every edge (the replicated border).
        let rects: [((usize, usize), (usize, usize)); 4] =
            [((9, 20), (6, 15)), ((0, 5), (0, 4)), ((30, 37), (18, 23)), ((0, 37), (0, 23))];
        for (xs, ys) in rects {
            // The plane holds garbage beyond the rectangle's neighbourhood: it must not be read.
            let mut masked = vec![f32::NAN; w * h];
            for y in ys.0.saturating_sub(r)..(ys.1 + r).min(h) {
                for x in xs.0.saturating_sub(r)..(xs.1 + r).min(w) {
                    masked[y * w + x] = plane[y * w + x];
                }
            }
            let (mut scratch, mut pad) = (vec![f32::NAN; w * h], vec![f32::NAN; 3]);
            convolve_region(&masked, w, h, &k, xs, ys, (&mut scratch, &mut pad), &mut out);
            assert_eq!(out.len(), (xs.1 - xs.0) * (ys.1 - ys.0));
            for (i, v) in out.iter().enumerate() {
                let (x, y) = (xs.0 + i % (xs.1 - xs.0), ys.0 + i / (xs.1 - xs.0));
                assert_eq!(v.to_bits(), whole[y * w + x].to_bits(), "({x}, {y}) in {xs:?} × {ys:?}");
            }
        }
    }
}
