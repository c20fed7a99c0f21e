//! The hot path allocates nothing: a counting global allocator watches `process_into` while a
//! real hand is tracked through real video frames, and while palm detection finds no hand in a
//! real frame. LiteRT backend (its C++ side does not use Rust's allocator; what is counted is
//! ours: crops, tensors, decoding, tracking). Needs the models and LiteRT (`diversign models fetch`).
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use diversign_hands::image::RgbImage;
use diversign_hands::tracker::Options;
use diversign_hands::{models, BackendKind, ModelKind};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static WATCHING: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHING.with(|w| w.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if WATCHING.with(|w| w.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made on this thread while `f` runs.
fn count<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    WATCHING.with(|w| w.set(true));
    let r = f();
    WATCHING.with(|w| w.set(false));
    (r, ALLOCATIONS.load(Ordering::Relaxed) - before)
}

fn fixtures() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

#[test]
fn tracking_and_empty_frames_allocate_nothing() {
    let mdir = models::default_dir();
    models::verify(&mdir).unwrap_or_else(|e| panic!("{e}"));
    let dir = fixtures().join("landmarker_test_video");
    let frames: Vec<RgbImage> =
        (0..30).map(|i| diversign_media::image::open(&dir.join(format!("{i:04}.jpg"))).unwrap()).collect();
    let opts = Options { max_hands: 1, threads: 2, ..Options::default() };
    let mut t = diversign_hands::open(&mdir, ModelKind::Full, BackendKind::LiteRt, opts).unwrap();
    // Pinned as `diversign` runs it: holding the graph thread on its CPU allocates nothing either.
    let cpus = diversign_hands::affinity::allowed_cpus().unwrap();
    match t.pin_threads().unwrap() {
        // Two threads per model: LiteRT starts one worker per model, each found and pinned.
        Some(p) => assert_eq!((p.workers.len(), cpus.len() >= 2), (2, true), "{p:?}"),
        None => assert_eq!(cpus.len(), 1, "with two CPUs the two workers are pinned"),
    }
    let mut hands = Vec::new();
    // The first frames detect the palm and size the buffers; from then on the hand is tracked.
    t.process_into(&frames[0], &mut hands).unwrap();
    t.process_into(&frames[1], &mut hands).unwrap();
    for (i, f) in frames.iter().enumerate().skip(2) {
        let (r, n) = count(|| t.process_into(f, &mut hands));
        r.unwrap();
        assert_eq!(hands.len(), 1, "frame {i}");
        assert!(!t.times.palm_ran, "frame {i} is tracked");
        assert_eq!(n, 0, "frame {i}: {n} allocations while tracking");
    }
    // A real frame without a hand: palm detection runs every frame and finds nothing.
    let empty = diversign_media::image::open(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/demo/hand-free.jpg"),
    )
    .unwrap();
    t.reset();
    t.process_into(&empty, &mut hands).unwrap();
    for i in 0..5 {
        let (r, n) = count(|| t.process_into(&empty, &mut hands));
        r.unwrap();
        assert!(hands.is_empty() && t.times.palm_ran, "frame {i}");
        assert_eq!(n, 0, "empty frame {i}: {n} allocations");
    }
    // The small-hand search on it (two windows a frame with nothing in view, round robin), 32
    // frames three times, each two whole cycles of its 32 windows: they are cut once for the frame
    // size; a window whose palm the landmark model then rejects allocates that palm's few small
    // buffers, the same in every cycle once the first has sized the kept buffers: nothing grows.
    t.set_search(diversign_hands::search::Zooms::parse("2,3").unwrap());
    t.process_into(&empty, &mut hands).unwrap();
    let mut cycles = [0usize; 3];
    for cycle in &mut cycles {
        for i in 0..32 {
            let (r, n) = count(|| t.process_into(&empty, &mut hands));
            r.unwrap();
            assert!(hands.is_empty() && t.times.search_windows == 2, "frame {i}");
            assert!(n <= 64, "a searching empty frame allocated {n} times");
            *cycle += n;
        }
    }
    assert_eq!(cycles[1], cycles[2], "allocations per cycle of windows: {cycles:?}");
}
