//! Statistics for the recognition analysis: Spearman's rank correlation with its p-value, the
//! Student t distribution, and PCA by Jacobi eigen-decomposition.

/// Average ranks (1-based; ties share their mean rank).
pub fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            r[idx[k]] = avg;
        }
        i = j + 1;
    }
    r
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    if sxx == 0.0 || syy == 0.0 {
        f64::NAN
    } else {
        sxy / (sxx * syy).sqrt()
    }
}

/// Spearman's ρ and its two-sided p-value, and how the p-value was computed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Spearman {
    /// ρ (NaN when either side is constant).
    pub rho: f64,
    /// Two-sided p-value.
    pub p: f64,
    /// `exact permutation` (n ≤ 9) or `t approximation`.
    pub method: &'static str,
    /// Number of pairs.
    pub n: usize,
}

/// Spearman's ρ between `x` and `y` with a two-sided p-value: exact (all n! permutations of the
/// y ranks) for n ≤ 9, else the t approximation `t = ρ √((n−2)/(1−ρ²))` with n − 2 degrees of freedom.
pub fn spearman(x: &[f64], y: &[f64]) -> Spearman {
    let n = x.len().min(y.len());
    let (rx, ry) = (ranks(&x[..n]), ranks(&y[..n]));
    let rho = pearson(&rx, &ry);
    if n < 3 || !rho.is_finite() {
        return Spearman { rho, p: f64::NAN, method: "undefined", n };
    }
    if n <= 9 {
        let mut perm = ry.clone();
        let (mut hits, mut total) = (0u64, 0u64);
        permute(&mut perm, 0, &mut |p| {
            total += 1;
            if pearson(&rx, p).abs() >= rho.abs() - 1e-12 {
                hits += 1;
            }
        });
        return Spearman { rho, p: hits as f64 / total as f64, method: "exact permutation", n };
    }
    let df = (n - 2) as f64;
    let t = rho * (df / (1.0 - rho * rho).max(1e-300)).sqrt();
    Spearman { rho, p: t_two_sided_p(t, df), method: "t approximation", n }
}

fn permute(v: &mut [f64], k: usize, f: &mut dyn FnMut(&[f64])) {
    if k == v.len() {
        f(v);
        return;
    }
    for i in k..v.len() {
        v.swap(k, i);
        permute(v, k + 1, f);
        v.swap(k, i);
    }
}

fn ln_gamma(x: f64) -> f64 {
    // Lanczos approximation (g = 7, n = 9).
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction for the regularised incomplete beta function.
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < 1e-300 {
        d = 1e-300;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < 1e-300 { 1e-300 } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < 1e-300 { 1e-300 } else { c };
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < 1e-300 { 1e-300 } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < 1e-300 { 1e-300 } else { c };
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-14 {
            break;
        }
    }
    h
}

/// Regularised incomplete beta function I_x(a, b).
pub fn betai(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let bt = (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        bt * beta_cf(a, b, x) / a
    } else {
        1.0 - bt * beta_cf(b, a, 1.0 - x) / b
    }
}

/// Two-sided p-value of Student's t with `df` degrees of freedom.
pub fn t_two_sided_p(t: f64, df: f64) -> f64 {
    betai(df / 2.0, 0.5, df / (df + t * t))
}

/// Principal components of row vectors: eigenvalues (descending), eigenvectors, and the mean.
#[derive(Clone, Debug)]
pub struct Pca {
    /// Column means.
    pub mean: Vec<f64>,
    /// Eigenvalues of the covariance, descending.
    pub eigenvalues: Vec<f64>,
    /// Eigenvectors (unit length), matching `eigenvalues`.
    pub components: Vec<Vec<f64>>,
}

impl Pca {
    /// Share of the total variance per component.
    pub fn explained(&self) -> Vec<f64> {
        let total: f64 = self.eigenvalues.iter().map(|v| v.max(0.0)).sum();
        self.eigenvalues.iter().map(|v| if total > 0.0 { v.max(0.0) / total } else { 0.0 }).collect()
    }

    /// Projection of `row` on the first `k` components.
    pub fn project(&self, row: &[f64], k: usize) -> Vec<f64> {
        self.components
            .iter()
            .take(k)
            .map(|c| c.iter().zip(row.iter().zip(&self.mean)).map(|(a, (x, m))| a * (x - m)).sum())
            .collect()
    }
}

/// PCA of `rows` (all the same length) by cyclic Jacobi rotations of the covariance matrix.
#[allow(clippy::needless_range_loop)] // matrix code reads best with indices
pub fn pca(rows: &[Vec<f64>]) -> Pca {
    let d = rows.first().map_or(0, |r| r.len());
    let n = rows.len().max(1) as f64;
    let mut mean = vec![0.0; d];
    for r in rows {
        for (m, v) in mean.iter_mut().zip(r) {
            *m += v / n;
        }
    }
    let mut a = vec![vec![0.0; d]; d];
    for r in rows {
        for i in 0..d {
            let xi = r[i] - mean[i];
            for j in i..d {
                a[i][j] += xi * (r[j] - mean[j]);
            }
        }
    }
    let denom = (rows.len().max(2) - 1) as f64;
    for i in 0..d {
        for j in i..d {
            a[i][j] /= denom;
            a[j][i] = a[i][j];
        }
    }
    let mut v = vec![vec![0.0; d]; d];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..d)
            .flat_map(|i| (0..d).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off < 1e-22 {
            break;
        }
        for p in 0..d {
            for q in p + 1..d {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..d {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..d {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let (vkp, vkq) = (row[p], row[q]);
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&x, &y| a[y][y].total_cmp(&a[x][x]));
    Pca {
        mean,
        eigenvalues: order.iter().map(|&i| a[i][i]).collect(),
        components: order.iter().map(|&i| (0..d).map(|k| v[k][i]).collect()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_average_ties() {
        assert_eq!(ranks(&[10.0, 20.0, 20.0, 5.0]), [2.0, 3.5, 3.5, 1.0]);
    }

    #[test]
    fn spearman_known_values() {
        // Monotone: ρ = 1; exact two-sided p over 5! = 120 orderings is 2/120.
        let s = spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 4.0, 9.0, 16.0, 30.0]);
        assert!((s.rho - 1.0).abs() < 1e-12);
        assert!((s.p - 2.0 / 120.0).abs() < 1e-12);
        assert_eq!(s.method, "exact permutation");
        // d² = (0,0,1,1,0,...) example: x = 1..5, y ranks 1,2,4,3,5 → ρ = 1 − 6·2/(5·24) = 0.9.
        let s = spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[1.0, 2.0, 4.0, 3.0, 5.0]);
        assert!((s.rho - 0.9).abs() < 1e-12);
        // Orderings with |ρ| ≥ 0.9: the identity, the one adjacent swap of 3–4 type… counted: 10/120.
        assert!((s.p - 10.0 / 120.0).abs() < 1e-12, "{}", s.p);
    }

    #[test]
    fn t_distribution_matches_tables() {
        // Two-sided 5 % critical values: t(10) = 2.228, t(30) = 2.042; 1 %: t(10) = 3.169.
        assert!((t_two_sided_p(2.228, 10.0) - 0.05).abs() < 5e-4);
        assert!((t_two_sided_p(2.042, 30.0) - 0.05).abs() < 5e-4);
        assert!((t_two_sided_p(3.169, 10.0) - 0.01).abs() < 1e-4);
        assert!((t_two_sided_p(0.0, 5.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn pca_finds_the_known_direction() {
        // Points along (1, 2) with a small orthogonal wiggle.
        let rows: Vec<Vec<f64>> = (0..50)
            .map(|i| {
                let t = i as f64 - 25.0;
                let w = if i % 2 == 0 { 0.1 } else { -0.1 };
                vec![t + 2.0 * w, 2.0 * t - w]
            })
            .collect();
        let p = pca(&rows);
        let c = &p.components[0];
        let dir = [1.0 / 5f64.sqrt(), 2.0 / 5f64.sqrt()];
        assert!((c[0] * dir[0] + c[1] * dir[1]).abs() > 0.9999, "{c:?}");
        assert!(p.explained()[0] > 0.999);
        assert!((p.explained().iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(
            p.project(&p.mean.clone(), 2).iter().all(|v| v.abs() < 1e-12),
            "the mean projects to the origin"
        );
    }
}
