//! Recognition speed on one core: one hand classified with the bundled reference set (feature,
//! KNN over the augmented references, gate; target ≤ 20 µs), loading the bundled set (parse the
//! file, regenerate its augmented references; target ≤ 50 ms), the KNN scan alone over the
//! bundled single-hand table, and the paper-sized scan (4,900 × 63, k = 5: the scikit-learn
//! anchor, 0.69 ms) on real wrist-relative landmark coordinates.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use divan::Bencher;
use diversign_recognize::features::hand_feature;
use diversign_recognize::knn::Table;
use diversign_recognize::{Observation, RefSet};
use std::path::PathBuf;

fn main() {
    divan::main();
}

fn default_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/refset/default.csv")
}

fn default_set() -> RefSet {
    RefSet::load(&default_path()).expect("bundled reference set (run scripts/build-default-refset)")
}

/// One-hand observations of the bundled set's own rows, every 41st.
fn one_hand_frames(r: &RefSet) -> Vec<Observation> {
    r.samples
        .iter()
        .step_by(41)
        .map(|s| Observation { width: s.obs.width, height: s.obs.height, hands: s.obs.hands[..1].to_vec() })
        .collect()
}

#[divan::bench]
fn classify_one_hand_default_set(b: Bencher) {
    let r = default_set();
    let obs = one_hand_frames(&r);
    let cls = r.classifier();
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % obs.len();
        divan::black_box(cls.classify(&obs[i]))
    });
}

#[divan::bench]
fn knn_scan_default_single_table_k3(b: Bencher) {
    let r = default_set();
    let t = r.classifier().single_table();
    let queries: Vec<_> = one_hand_frames(&r)
        .iter()
        .filter_map(|o| hand_feature(&o.hands[0], o.width, o.height).ok())
        .collect();
    let mut scratch = Vec::with_capacity(t.len());
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % queries.len();
        divan::black_box(t.nearest(&queries[i], 3, &mut scratch))
    });
}

#[divan::bench]
fn knn_query_4900x63_k5(b: Bencher) {
    let r = default_set();
    let rows: Vec<[f32; 64]> = r
        .samples
        .iter()
        .map(|s| {
            let h = &s.obs.hands[0];
            let mut f = [0f32; 64];
            for (i, p) in h.points.iter().enumerate() {
                for c in 0..3 {
                    f[i * 3 + c] = p[c] - h.points[0][c];
                }
            }
            f
        })
        .collect();
    let mut t = Table::new(64);
    for i in 0..4900 {
        t.push(&rows[i % rows.len()], (i % 7) as u16);
    }
    let queries: Vec<_> = rows.iter().step_by(37).copied().collect();
    let mut scratch = Vec::with_capacity(4900);
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % queries.len();
        divan::black_box(t.nearest(&queries[i], 5, &mut scratch))
    });
}

#[divan::bench(sample_count = 20)]
fn load_default_set(b: Bencher) {
    let path = default_path();
    b.bench_local(|| divan::black_box(RefSet::load(&path).expect("load").classifier().sizes()));
}
