//! Brute-force nearest-neighbour search over a dense feature table.
//!
//! Rows are kept twice: row-major (for row access) and in blocks of 16 rows stored dimension by
//! dimension (`[dim][16]`), so that one query is compared with 16 rows at once by plain vertical
//! vector arithmetic — no horizontal sums, one sequential memory stream. Each row's squared
//! distance is accumulated over the dimensions in the same order whatever the vector width, so the
//! AVX-512, AVX2 (chosen at run time) and portable paths give bit-identical results.

/// Largest k supported.
pub const K_MAX: usize = 31;
/// Rows per search block.
const BW: usize = 16;

/// A dense table of feature rows with a class index per row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    dim: usize,
    data: Vec<f32>,
    blocks: Vec<f32>,
    classes: Vec<u16>,
}

/// The k nearest rows of one query, nearest first.
#[derive(Clone, Copy, Debug)]
pub struct Neighbours {
    /// Number of valid entries.
    pub len: usize,
    /// Row indices.
    pub rows: [u32; K_MAX],
    /// Squared distances.
    pub dist2: [f32; K_MAX],
}

impl Neighbours {
    fn new() -> Self {
        Neighbours { len: 0, rows: [0; K_MAX], dist2: [f32::INFINITY; K_MAX] }
    }

    /// Inserts a candidate, keeping the `k` nearest in order (ties keep the earlier row).
    #[inline]
    fn offer(&mut self, k: usize, row: u32, d2: f32) {
        if self.len == k && d2 >= self.dist2[k - 1] {
            return;
        }
        let mut i = if self.len < k { self.len } else { k - 1 };
        while i > 0 && self.dist2[i - 1] > d2 {
            self.dist2[i] = self.dist2[i - 1];
            self.rows[i] = self.rows[i - 1];
            i -= 1;
        }
        self.dist2[i] = d2;
        self.rows[i] = row;
        if self.len < k {
            self.len += 1;
        }
    }

    /// The valid `(row, squared distance)` pairs.
    pub fn iter(&self) -> impl Iterator<Item = (u32, f32)> + '_ {
        self.rows[..self.len].iter().copied().zip(self.dist2[..self.len].iter().copied())
    }
}

/// Squared distances from `q` to every row of every block, into `out` (one value per block row).
///
/// Four partial sums (dimensions `d mod 4`) break the add-latency chain; they are combined as
/// `(s0 + s1) + (s2 + s3)`.
#[inline(always)]
fn dists_blocks(blocks: &[f32], dim: usize, q: &[f32], out: &mut [f32]) {
    for (block, o) in blocks.chunks_exact(dim * BW).zip(out.chunks_mut(BW)) {
        let (cols, _) = block.as_chunks::<BW>();
        let mut acc = [[0f32; BW]; 4];
        for (cols4, q4) in cols.chunks_exact(4).zip(q.chunks_exact(4)) {
            for p in 0..4 {
                for j in 0..BW {
                    let x = cols4[p][j] - q4[p];
                    acc[p][j] += x * x;
                }
            }
        }
        let mut sum = [0f32; BW];
        for j in 0..BW {
            sum[j] = (acc[0][j] + acc[1][j]) + (acc[2][j] + acc[3][j]);
        }
        let n = o.len();
        o.copy_from_slice(&sum[..n]);
    }
}

/// AVX-512 version of [`dists_blocks`]: the same operations in the same order.
///
/// # Safety
/// The CPU must support AVX-512F; `blocks.len()` must be a multiple of `dim * 16`, `dim` a
/// multiple of 4, `q.len() == dim`, and `out.len()` at most the number of block rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn dists_avx512(blocks: &[f32], dim: usize, q: &[f32], out: &mut [f32]) {
    use std::arch::x86_64::*;
    for (block, o) in blocks.chunks_exact(dim * BW).zip(out.chunks_mut(BW)) {
        let base = block.as_ptr();
        let mut a = [_mm512_setzero_ps(); 4];
        for d in (0..dim).step_by(4) {
            for (p, acc) in a.iter_mut().enumerate() {
                // SAFETY: d + p < dim, so the 16 floats at (d + p) * 16 lie inside `block`.
                let col = unsafe { _mm512_loadu_ps(base.add((d + p) * BW)) };
                let x = _mm512_sub_ps(col, _mm512_set1_ps(q[d + p]));
                *acc = _mm512_add_ps(*acc, _mm512_mul_ps(x, x));
            }
        }
        let sum = _mm512_add_ps(_mm512_add_ps(a[0], a[1]), _mm512_add_ps(a[2], a[3]));
        let mut tmp = [0f32; BW];
        // SAFETY: `tmp` holds 16 floats.
        unsafe { _mm512_storeu_ps(tmp.as_mut_ptr(), sum) };
        let n = o.len();
        o.copy_from_slice(&tmp[..n]);
    }
}

/// Stride, in dimensions, between the early-abandon checks of [`nearest_avx512`].
#[cfg(target_arch = "x86_64")]
const CHECK: usize = 16;

/// The k nearest rows with early abandoning: after every 16 dimensions, a block whose 16 partial
/// sums all reach the current k-th best squared distance is skipped. A skipped row's full distance
/// could only be larger, and [`Neighbours::offer`] rejects ties with the k-th, so the result is the
/// same as a full scan; the sums are formed exactly as in [`dists_blocks`].
///
/// # Safety
/// As for [`dists_avx512`], with `n_rows` the number of valid rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn nearest_avx512(blocks: &[f32], dim: usize, q: &[f32], n_rows: usize, k: usize) -> Neighbours {
    use std::arch::x86_64::*;
    let mut n = Neighbours::new();
    for (b, block) in blocks.chunks_exact(dim * BW).enumerate() {
        let base = block.as_ptr();
        let mut a = [_mm512_setzero_ps(); 4];
        let mut skipped = false;
        let mut d = 0;
        while d < dim {
            let end = (d + CHECK).min(dim);
            while d < end {
                for (p, acc) in a.iter_mut().enumerate() {
                    // SAFETY: d + p < dim, so the 16 floats at (d + p) * 16 lie inside `block`.
                    let col = unsafe { _mm512_loadu_ps(base.add((d + p) * BW)) };
                    let x = _mm512_sub_ps(col, _mm512_set1_ps(q[d + p]));
                    *acc = _mm512_add_ps(*acc, _mm512_mul_ps(x, x));
                }
                d += 4;
            }
            if n.len == k && d < dim {
                let part = _mm512_add_ps(_mm512_add_ps(a[0], a[1]), _mm512_add_ps(a[2], a[3]));
                let below = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(part, _mm512_set1_ps(n.dist2[k - 1]));
                if below == 0 {
                    skipped = true;
                    break;
                }
            }
        }
        if skipped {
            continue;
        }
        let sum = _mm512_add_ps(_mm512_add_ps(a[0], a[1]), _mm512_add_ps(a[2], a[3]));
        let start = b * BW;
        let valid = n_rows.saturating_sub(start).min(BW);
        // Only rows nearer than the current k-th can enter: test all 16 at once.
        let mut candidates: u32 = if valid == BW { 0xffff } else { (1u32 << valid) - 1 };
        if n.len == k {
            candidates &= _mm512_cmp_ps_mask::<_CMP_LT_OQ>(sum, _mm512_set1_ps(n.dist2[k - 1])) as u32;
        }
        if candidates == 0 {
            continue;
        }
        let mut tmp = [0f32; BW];
        // SAFETY: `tmp` holds 16 floats.
        unsafe { _mm512_storeu_ps(tmp.as_mut_ptr(), sum) };
        while candidates != 0 {
            let j = candidates.trailing_zeros() as usize;
            candidates &= candidates - 1;
            n.offer(k, (start + j) as u32, tmp[j]);
        }
    }
    n
}

/// AVX2 version of [`dists_blocks`]: the same operations in the same order.
///
/// # Safety
/// The CPU must support AVX2; same layout conditions as [`dists_avx512`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dists_avx2(blocks: &[f32], dim: usize, q: &[f32], out: &mut [f32]) {
    use std::arch::x86_64::*;
    for (block, o) in blocks.chunks_exact(dim * BW).zip(out.chunks_mut(BW)) {
        let base = block.as_ptr();
        let mut lo = [_mm256_setzero_ps(); 4];
        let mut hi = [_mm256_setzero_ps(); 4];
        for d in (0..dim).step_by(4) {
            for p in 0..4 {
                let qv = _mm256_set1_ps(q[d + p]);
                // SAFETY: d + p < dim, so the 16 floats at (d + p) * 16 lie inside `block`.
                let (c0, c1) = unsafe {
                    (_mm256_loadu_ps(base.add((d + p) * BW)), _mm256_loadu_ps(base.add((d + p) * BW + 8)))
                };
                let x0 = _mm256_sub_ps(c0, qv);
                let x1 = _mm256_sub_ps(c1, qv);
                lo[p] = _mm256_add_ps(lo[p], _mm256_mul_ps(x0, x0));
                hi[p] = _mm256_add_ps(hi[p], _mm256_mul_ps(x1, x1));
            }
        }
        let s0 = _mm256_add_ps(_mm256_add_ps(lo[0], lo[1]), _mm256_add_ps(lo[2], lo[3]));
        let s1 = _mm256_add_ps(_mm256_add_ps(hi[0], hi[1]), _mm256_add_ps(hi[2], hi[3]));
        let mut tmp = [0f32; BW];
        // SAFETY: `tmp` holds 16 floats.
        unsafe {
            _mm256_storeu_ps(tmp.as_mut_ptr(), s0);
            _mm256_storeu_ps(tmp.as_mut_ptr().add(8), s1);
        }
        let n = o.len();
        o.copy_from_slice(&tmp[..n]);
    }
}

impl Table {
    /// An empty table whose rows have `dim` values (rounded up to a multiple of 8).
    pub fn new(dim: usize) -> Self {
        Table { dim: dim.div_ceil(8) * 8, data: Vec::new(), blocks: Vec::new(), classes: Vec::new() }
    }

    /// Appends a row (shorter rows are zero-padded).
    pub fn push(&mut self, row: &[f32], class: u16) {
        let start = self.data.len();
        self.data.extend_from_slice(&row[..row.len().min(self.dim)]);
        self.data.resize(start + self.dim, 0.0);
        let i = self.classes.len();
        if i.is_multiple_of(BW) {
            self.blocks.resize(self.blocks.len() + self.dim * BW, 0.0);
        }
        let base = (i / BW) * self.dim * BW + i % BW;
        for d in 0..self.dim {
            self.blocks[base + d * BW] = self.data[start + d];
        }
        self.classes.push(class);
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.classes.len()
    }

    /// True if there are no rows.
    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// Stored row length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Class of a row.
    pub fn class(&self, row: usize) -> u16 {
        self.classes[row]
    }

    /// All row classes.
    pub fn classes(&self) -> &[u16] {
        &self.classes
    }

    /// A row's values.
    pub fn row(&self, row: usize) -> &[f32] {
        &self.data[row * self.dim..(row + 1) * self.dim]
    }

    /// Squared distances from `q` (length [`Table::dim`]) to every row, into `out` (length ≥ len).
    pub fn distances(&self, q: &[f32], out: &mut [f32]) {
        assert_eq!(q.len(), self.dim, "query length");
        let out = &mut out[..self.len()];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                return unsafe { dists_avx512(&self.blocks, self.dim, q, out) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { dists_avx2(&self.blocks, self.dim, q, out) };
            }
        }
        dists_blocks(&self.blocks, self.dim, q, out)
    }

    /// The `k` nearest rows to `q`, using `scratch` (resized as needed) for the distances.
    pub fn nearest(&self, q: &[f32], k: usize, scratch: &mut Vec<f32>) -> Neighbours {
        let k = k.clamp(1, K_MAX);
        assert_eq!(q.len(), self.dim, "query length");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F is supported; the blocks hold `len` rows of `dim` (a multiple of 8).
            return unsafe { nearest_avx512(&self.blocks, self.dim, q, self.len(), k) };
        }
        scratch.resize(self.len(), 0.0);
        self.distances(q, scratch);
        let mut n = Neighbours::new();
        for (i, &d) in scratch.iter().enumerate() {
            n.offer(k, i as u32, d);
        }
        n
    }

    /// Like [`Table::nearest`] over precomputed distances, skipping rows where `skip` is true.
    pub fn nearest_from(dists: &[f32], k: usize, mut skip: impl FnMut(usize) -> bool) -> Neighbours {
        let k = k.clamp(1, K_MAX);
        let mut n = Neighbours::new();
        for (i, &d) in dists.iter().enumerate() {
            if !skip(i) {
                n.offer(k, i as u32, d);
            }
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_matches_a_naive_sort() {
        let mut t = Table::new(10);
        assert_eq!(t.dim(), 16);
        let mut x: u32 = 7;
        let mut rnd = || {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (x >> 8) as f32 / (1 << 24) as f32
        };
        let rows: Vec<Vec<f32>> = (0..200).map(|_| (0..10).map(|_| rnd()).collect()).collect();
        for (i, r) in rows.iter().enumerate() {
            t.push(r, (i % 3) as u16);
        }
        let q: Vec<f32> = (0..16).map(|i| if i < 10 { 0.5 } else { 0.0 }).collect();
        let mut scratch = Vec::new();
        let n = t.nearest(&q, 5, &mut scratch);
        let mut naive: Vec<(f32, usize)> = rows
            .iter()
            .enumerate()
            .map(|(i, r)| (r.iter().map(|v| (v - 0.5) * (v - 0.5)).sum::<f32>(), i))
            .collect();
        naive.sort_by(|a, b| a.0.total_cmp(&b.0));
        let got: Vec<usize> = n.iter().map(|(r, _)| r as usize).collect();
        let want: Vec<usize> = naive[..5].iter().map(|x| x.1).collect();
        assert_eq!(got, want);
        for ((_, d), (w, _)) in n.iter().zip(&naive) {
            assert!((d - w).abs() < 1e-5);
        }
        // SIMD and portable paths agree bit for bit.
        let mut a = vec![0.0; 200];
        let mut b = vec![0.0; 200];
        t.distances(&q, &mut a);
        dists_blocks(&t.blocks, t.dim, &q, &mut b);
        assert_eq!(a, b);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut c = vec![0.0; 200];
            // SAFETY: AVX2 checked; the table's layout satisfies the conditions.
            unsafe { dists_avx2(&t.blocks, t.dim, &q, &mut c) };
            assert_eq!(b, c);
        }
    }

    #[test]
    fn early_abandon_gives_the_full_scan_result() {
        let mut t = Table::new(64);
        let mut x: u32 = 99;
        let mut rnd = || {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (x >> 8) as f32 / (1 << 24) as f32
        };
        for i in 0..1000 {
            let r: Vec<f32> = (0..63).map(|_| rnd()).collect();
            t.push(&r, (i % 7) as u16);
        }
        for qi in [0usize, 17, 500, 999] {
            let q = t.row(qi).to_vec();
            let mut d = vec![0.0; 1000];
            t.distances(&q, &mut d);
            for k in [1, 5, 31] {
                let full = Table::nearest_from(&d, k, |_| false);
                let fast = t.nearest(&q, k, &mut Vec::new());
                assert_eq!(fast.len, full.len);
                assert_eq!(fast.rows[..fast.len], full.rows[..full.len]);
                assert_eq!(fast.dist2[..fast.len], full.dist2[..full.len]);
            }
        }
    }

    #[test]
    fn k_larger_than_table() {
        let mut t = Table::new(8);
        t.push(&[1.0; 8], 0);
        t.push(&[2.0; 8], 1);
        let n = t.nearest(&[0.0; 8], 5, &mut Vec::new());
        assert_eq!(n.len, 2);
        assert_eq!(n.rows[0], 0);
    }
}
