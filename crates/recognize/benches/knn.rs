//! KNN speed: one query against 4,900 × 63 references (7 classes × 700, the paper's size; target
//! ≤ 10 µs on one core), the whole per-frame classification, and loading a 4,900-row reference set
//! (target ≤ 20 ms). Rows are the real references of `data/refset/default.csv`, repeated to 4,900.

use divan::Bencher;
use diversign_recognize::features::hand_feature;
use diversign_recognize::knn::Table;
use diversign_recognize::{Calibration, RefSet};
use std::path::PathBuf;

fn main() {
    divan::main();
}

fn default_set() -> RefSet {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/refset/default.csv");
    RefSet::load(&p).expect("bundled reference set (run scripts/build-default-refset)")
}

fn table_4900(r: &RefSet) -> (Table, Vec<[f32; 64]>) {
    let feats: Vec<([f32; 64], u16)> = r
        .samples
        .iter()
        .filter(|s| s.obs.hands.len() == 1)
        .filter_map(|s| {
            let c = r.class_index(s.label.as_deref()?)? as u16;
            Some((hand_feature(&s.obs.hands[0], s.obs.width, s.obs.height).ok()?, c))
        })
        .collect();
    let mut t = Table::new(64);
    for i in 0..4900 {
        let (f, c) = &feats[i % feats.len()];
        t.push(f, *c);
    }
    let queries = feats.iter().step_by(37).map(|(f, _)| *f).collect();
    (t, queries)
}

#[divan::bench]
fn knn_query_4900x63_k5(b: Bencher) {
    let r = default_set();
    let (t, queries) = table_4900(&r);
    let mut scratch = Vec::with_capacity(4900);
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % queries.len();
        divan::black_box(t.nearest(&queries[i], 5, &mut scratch))
    });
}

#[divan::bench]
fn classify_frame_default_set(b: Bencher) {
    let r = default_set();
    let obs: Vec<_> = r.samples.iter().step_by(41).map(|s| s.obs.clone()).collect();
    let cls = r.classifier();
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % obs.len();
        divan::black_box(cls.classify(&obs[i]))
    });
}

#[divan::bench(sample_count = 20)]
fn load_refset_4900_rows(b: Bencher) {
    let r = default_set();
    let mut rows: Vec<_> = r.samples.iter().filter(|s| s.obs.hands.len() == 1).cloned().collect();
    let n = rows.len();
    for i in 0..4900usize.saturating_sub(n) {
        let mut s = rows[i % n].clone();
        s.group = format!("{}#{i}", s.group);
        rows.push(s);
    }
    rows.truncate(4900);
    let big = RefSet::build(rows, &|_| 1, Calibration::default()).expect("build");
    let path = std::env::temp_dir().join("diversign-bench-refset-4900.csv");
    big.save(&path).expect("save");
    b.bench_local(|| divan::black_box(RefSet::load(&path).expect("load").samples.len()));
}
