//! The Raspberry Pi 4 and Pi 5 ESTIMATE that `bench hands` ends with: each stage of a frame, for
//! each backend a Pi can run and each model choice, from published board figures and this run's
//! own measurements. Nothing here is a measurement on a Pi; `bench hands --report FILE` on the
//! vehicle is how one is made.
//!
//! Method. A model's time is its multiply-accumulates (counted from its file) over the throughput
//! XNNPACK publishes for MobileNets on a Pi 4, times a backend's factor. The other stages (letterbox,
//! crops, decoding the palm model's boxes, tracking) are this run's medians on an x86-64 machine
//! times an assumed per-core factor, so they are only estimated from an x86-64 run.

use super::BenchError;
use diversign_hands::{ModelKind, PerceptionSettings};

/// XNNPACK's published fp32 figures for a Raspberry Pi 4 (BCM2711, four Cortex-A72 threads,
/// 32-bit Raspbian Buster; XNNPACK's README, benchmarked 2020-02-12): model, multiply-accumulates
/// (the MobileNet papers' counts), milliseconds.
const RPI4_XNNPACK: [(&str, f64, f64); 4] = [
    ("MobileNet v1 1.0", 569e6, 75.0),
    ("MobileNet v2 1.0", 300e6, 44.0),
    ("MobileNet v3 Large", 219e6, 41.0),
    ("MobileNet v3 Small", 56e6, 14.0),
];

/// A 64-bit Pi 4 over a 32-bit one with XNNPACK: MobileNet v2 at 46 ms against 41 ms in the
/// README's later table (32-bit is not slower).
const ARM64_OVER_ARM32: f64 = 46.0 / 41.0;

/// A Pi 5 (Cortex-A76, 2.4 GHz) against a Pi 4: Raspberry Pi Ltd's "2–3× the CPU performance".
const PI5_SPEEDUP: Span = Span(2.0, 3.0);

/// int8 time over fp32 time with XNNPACK on a Pi 4 (the README's later table, fully 8-bit
/// MobileNets, 32- and 64-bit). diversign's 8-bit models keep some layers float: optimistic.
const INT8_OVER_FP32: Span = Span(0.31, 0.49);

/// tract's time over LiteRT's for the hand models, measured on x86-64 (docs/performance.md). On
/// 32-bit ARM tract has no depthwise SIMD, so it is probably worse there.
const TRACT_OVER_LITERT: Span = Span(3.0, 3.6);

/// Debian's XNNPACK over the XNNPACK inside LiteRT: 1.6–2.0× measured on x86-64 (cause unknown);
/// from 1.0 in case that is x86's alone.
const DEBIAN_XNNPACK_OVER_LITERT: Span = Span(1.0, 2.0);

/// A Pi 4's core over an x86-64 core for the code outside the models (an ASSUMPTION: a Cortex-A72
/// at 1.5–1.8 GHz, 4-wide NEON, against a desktop or server core at ~3 GHz with AVX2; no
/// published figure).
const PI4_CORE_OVER_X86: Span = Span(4.0, 8.0);

/// A range of values, low to high.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span(pub f64, pub f64);

impl Span {
    /// Both ends times the other's ends.
    fn times(self, k: Span) -> Span {
        Span(self.0 * k.0, self.1 * k.1)
    }

    /// Both ends divided by the other's (the low end by its high end).
    fn over(self, k: Span) -> Span {
        Span(self.0 / k.1, self.1 / k.0)
    }

    /// The sum, end by end.
    fn plus(self, o: Span) -> Span {
        Span(self.0 + o.0, self.1 + o.1)
    }

    /// As `lo–hi` ms.
    fn ms(self) -> String {
        let d = if self.1 < 1.0 {
            2
        } else if self.1 < 10.0 {
            1
        } else {
            0
        };
        format!("{:.d$}–{:.d$}", self.0, self.1)
    }
}

/// A computer and backend the estimate covers.
struct Column {
    /// The header.
    name: &'static str,
    /// A model's milliseconds per million multiply-accumulates.
    ms_per_mmac: Span,
    /// The code outside the models, over this x86-64 machine's time.
    over_here: Span,
}

/// The columns: the Pi 4 on the standard 32-bit BlueOS and on a 64-bit one, and the Pi 5.
fn columns() -> Vec<Column> {
    let rates = RPI4_XNNPACK.iter().map(|(_, macs, ms)| ms / (macs / 1e6));
    let (lo, hi) = rates.fold((f64::INFINITY, 0.0f64), |(lo, hi), r| (lo.min(r), hi.max(r)));
    let pi4 = Span(lo, hi);
    let pi4_64 = pi4.times(Span(ARM64_OVER_ARM32, ARM64_OVER_ARM32));
    let pi5 = pi4_64.over(PI5_SPEEDUP);
    let pi5_core = PI4_CORE_OVER_X86.over(PI5_SPEEDUP);
    let col = |name, ms_per_mmac, over_here| Column { name, ms_per_mmac, over_here };
    vec![
        col("Pi 4, 32-bit: XNNPACK", pi4.times(DEBIAN_XNNPACK_OVER_LITERT), PI4_CORE_OVER_X86),
        col("Pi 4, 32-bit: tract", pi4.times(TRACT_OVER_LITERT), PI4_CORE_OVER_X86),
        col("Pi 4, 64-bit: LiteRT", pi4_64, PI4_CORE_OVER_X86),
        col("Pi 4, 64-bit: LiteRT int8", pi4_64.times(INT8_OVER_FP32), PI4_CORE_OVER_X86),
        col("Pi 5: LiteRT", pi5, pi5_core),
        col("Pi 5: XNNPACK", pi5.times(DEBIAN_XNNPACK_OVER_LITERT), pi5_core),
    ]
}

/// This run's medians of the stages outside the models on this machine, ms: palm letterbox and
/// palm decode + NMS (image mode), landmark crop and post + tracking (tracking one hand).
#[derive(Clone, Copy, Debug, Default)]
pub struct Outside {
    /// The palm model's letterboxed input.
    pub letterbox: f64,
    /// The palm model's boxes decoded, non-maximum suppression.
    pub palm_decode: f64,
    /// The landmark model's crop.
    pub crop: f64,
    /// Landmarks projected back, tracking.
    pub post: f64,
}

/// The estimate's tables for one model choice: `macs` (palm, landmark model, millions), `outside`
/// (this x86-64 machine's medians; `None` when the run was not on x86-64), `idle` the small-hand
/// search's windows a frame with nothing in view (`--search-idle-windows`; 0: the search off).
pub fn table(model: &str, macs: (f64, f64), outside: Option<Outside>, idle: u32) -> String {
    let cols = columns();
    let mut o = format!("\n{model} models, ms per frame (ESTIMATE), 4 model threads:\n\n| stage | MMAC |");
    for c in &cols {
        o.push_str(&format!(" {} |", c.name));
    }
    o.push_str("\n|---|---|");
    o.push_str(&"---|".repeat(cols.len()));
    let model_ms = |c: &Column, m: f64| c.ms_per_mmac.times(Span(m, m));
    let here = |c: &Column, v: f64| c.over_here.times(Span(v, v));
    let o_ = outside.unwrap_or_default();
    let stages: [(&str, Option<f64>, Option<f64>); 6] = [
        ("palm letterbox", None, Some(o_.letterbox)),
        ("palm model", Some(macs.0), None),
        ("palm decode + NMS", None, Some(o_.palm_decode)),
        ("landmark crop", None, Some(o_.crop)),
        ("landmark model", Some(macs.1), None),
        ("post + tracking", None, Some(o_.post)),
    ];
    let cell = |c: &Column, (_, m, x): (&str, Option<f64>, Option<f64>)| match (m, x, outside) {
        (Some(m), _, _) => Some(model_ms(c, m)),
        (None, Some(x), Some(_)) => Some(here(c, x)),
        _ => None,
    };
    for s in stages {
        o.push_str(&format!("\n| {} | {} |", s.0, s.1.map_or("–".into(), |m| format!("{m:.0}"))));
        for c in &cols {
            o.push_str(&format!(" {} |", cell(c, s).map_or("–".into(), Span::ms)));
        }
    }
    // A tracked frame: the landmark crop, model and post; a frame with palm detection: all six;
    // a frame with no hand in video mode: the whole frame's palm pass and the small-hand search's
    // windows while nothing is tracked (the same three stages again for each).
    let idle = idle as usize;
    let no_hand: Vec<usize> = [0, 1, 2].repeat(1 + idle);
    let no_hand_name = match idle {
        0 => "a frame with no hand (palm pass)".to_string(),
        1 => "a frame with no hand (palm pass + 1 search window)".to_string(),
        n => format!("a frame with no hand (palm pass + {n} search windows)"),
    };
    for (name, which, mmac) in [
        ("a tracked frame", &[3, 4, 5][..], macs.1),
        ("a frame with palm detection", &[0, 1, 2, 3, 4, 5][..], macs.0 + macs.1),
        (no_hand_name.as_str(), &no_hand[..], (1 + idle) as f64 * macs.0),
    ] {
        o.push_str(&format!("\n| **{name}** | {mmac:.0} |"));
        for c in &cols {
            let sum = which.iter().filter_map(|&k| cell(c, stages[k])).fold(Span(0.0, 0.0), Span::plus);
            o.push_str(&format!(" {} ({:.0}–{:.0} frames/s) |", sum.ms(), 1e3 / sum.1, 1e3 / sum.0));
        }
    }
    o.push('\n');
    o
}

/// The estimate `bench hands` prints: every model choice (where its files are present), with
/// the method and sources; `outside` as [`table`] takes it, `measured` (palm, landmark model ms
/// in this run) for this machine's own throughput beside it.
pub fn pi_estimate(
    p: &PerceptionSettings,
    outside: Option<Outside>,
    measured: Option<(f64, f64)>,
) -> Result<String, BenchError> {
    let dir = p.models_dir();
    let count = |name: &str| -> Result<f64, BenchError> {
        let model = diversign_hands::models::load(&dir, name)?;
        Ok(diversign_hands::tflite::op_counts(&model)?.total() as f64 / 1e6)
    };
    let mut o = format!(
        "\nESTIMATE for a Raspberry Pi 4 and a Pi 5 (not measured: nothing here ran on a Pi). Method: a model's multiply-accumulates, counted from its file, at the throughput XNNPACK publishes for four MobileNets on a Pi 4 (fp32, four Cortex-A72 threads, 32-bit Raspbian, 2020: {}); 64-bit at {ARM64_OVER_ARM32:.2}× the 32-bit time (its later table: MobileNet v2 46 ms against 41); LiteRT's XNNPACK as published, Debian's XNNPACK at {}× that (1.6–2.0× measured on x86-64), tract at {}× (measured on x86-64; probably worse on 32-bit ARM), 8-bit models at {}× (fully 8-bit MobileNets; ours keep some float layers); a Pi 5 at 1/{}–1/{} of a Pi 4 (Raspberry Pi Ltd's CPU claim). The stages outside the models: ",
        RPI4_XNNPACK.iter().map(|(n, m, ms)| format!("{n} {:.0} MMAC {ms:.0} ms", m / 1e6)).collect::<Vec<_>>().join(", "),
        span_x(DEBIAN_XNNPACK_OVER_LITERT),
        span_x(TRACT_OVER_LITERT),
        span_x(INT8_OVER_FP32),
        PI5_SPEEDUP.0,
        PI5_SPEEDUP.1,
    );
    o.push_str(&if outside.is_some() {
        format!(
            "this run's medians times {}× on a Pi 4 (an ASSUMPTION for a Cortex-A72 core against this x86-64 one) and that over the Pi 5's 2–3×. Frame decoding is not included.\n",
            span_x(PI4_CORE_OVER_X86)
        )
    } else {
        "not estimated (this run is not on x86-64: on a Pi, the measured tables above are the real figures).\n"
            .to_string()
    });
    let mut chosen = None;
    for (kind, name) in
        [(ModelKind::Full, "Full"), (ModelKind::LiteLandmarks, "Lite-landmarks"), (ModelKind::Lite, "Lite")]
    {
        let (palm, landmark) = diversign_hands::model_files(kind);
        match (count(palm), count(landmark)) {
            (Ok(pm), Ok(lm)) => {
                let idle = if p.search.is_off() { 0 } else { p.search_idle_windows };
                o.push_str(&table(name, (pm, lm), outside, idle));
                if kind == p.model {
                    chosen = Some((pm, lm));
                }
            }
            (Err(e), _) | (_, Err(e)) => o.push_str(&format!("\n({name} models not estimated: {e})\n")),
        }
    }
    if let (Some((pmac, lmac)), Some((pm, lm))) = (chosen, measured.filter(|(pm, lm)| *pm > 0.0 && *lm > 0.0))
    {
        o.push_str(&format!(
            "\nThis machine, same count, this run: palm model {pm:.2} ms ({:.1} GMAC/s), landmark model {lm:.2} ms ({:.1} GMAC/s).\n",
            pmac / pm,
            lmac / lm
        ));
    }
    Ok(o)
}

/// A span of factors as `lo–hi`.
fn span_x(s: Span) -> String {
    format!("{}–{}", s.0, s.1)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test
    use super::*;

    /// The cells of the row that starts with `| {name} |`, after the name.
    fn row<'a>(t: &'a str, name: &str) -> Vec<&'a str> {
        let l = t.lines().find(|l| l.starts_with(&format!("| {name} |"))).unwrap_or_else(|| panic!("{t}"));
        l.split('|').map(str::trim).filter(|c| !c.is_empty()).skip(1).collect()
    }

    /// `lo–hi` at the start of a cell.
    fn span(cell: &str) -> (f64, f64) {
        let s = cell.split(' ').next().unwrap();
        let (a, b) = s.split_once('–').unwrap();
        (a.parse().unwrap(), b.parse().unwrap())
    }

    #[test]
    fn a_model_costs_its_macs_at_the_published_throughput() {
        let t = table(
            "Full",
            (337.0, 331.0),
            Some(Outside { letterbox: 0.5, palm_decode: 0.2, crop: 0.3, post: 0.1 }),
            2,
        );
        // Pi 4, 32-bit, LiteRT-equal XNNPACK: 331 MMAC at 4.0–7.6 GMAC/s (v3 Small 56/14, v1 569/75).
        let lm = row(&t, "landmark model");
        assert_eq!(lm[0], "331");
        let (lo, hi) = span(lm[1]);
        assert!((lo - 331.0 / 7.5867).abs() < 0.6 && (hi - 331.0 / 4.0 * 2.0).abs() < 0.6, "{lm:?}");
        // tract's column is the same count at 3.0–3.6× LiteRT's published time.
        let (tlo, thi) = span(lm[2]);
        assert!((tlo - 331.0 / 7.5867 * 3.0).abs() < 1.0 && (thi - 331.0 / 4.0 * 3.6).abs() < 1.0, "{lm:?}");
        // The Pi 5 is 2–3× faster than the 64-bit Pi 4 in every cell.
        let (p4lo, p4hi) = span(lm[3]);
        let (p5lo, p5hi) = span(lm[5]);
        assert!((p5lo - p4lo / 3.0).abs() < 0.6 && (p5hi - p4hi / 2.0).abs() < 0.6, "{lm:?}");
        // The code outside the models is this machine's time times 4–8 on a Pi 4.
        let crop = row(&t, "landmark crop");
        assert_eq!((crop[0], span(crop[1])), ("–", (1.2, 2.4)), "{crop:?}");
    }

    #[test]
    fn the_frames_add_up_their_stages() {
        let t = table(
            "Lite",
            (283.0, 146.0),
            Some(Outside { letterbox: 1.0, palm_decode: 0.5, crop: 0.4, post: 0.2 }),
            2,
        );
        let stages = [
            "palm letterbox",
            "palm model",
            "palm decode + NMS",
            "landmark crop",
            "landmark model",
            "post + tracking",
        ];
        for col in 1..=6 {
            let sum = |names: &[&str]| {
                names.iter().map(|n| span(row(&t, n)[col])).fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
            };
            let (tlo, thi) = span(row(&t, "**a tracked frame**")[col]);
            let (slo, shi) = sum(&stages[3..]);
            // Cells are rounded to 0.1 or 1 ms each.
            assert!((tlo - slo).abs() <= 1.5 && (thi - shi).abs() <= 1.5, "column {col}: {t}");
            let (plo, phi) = span(row(&t, "**a frame with palm detection**")[col]);
            let (alo, ahi) = sum(&stages);
            assert!((plo - alo).abs() <= 3.0 && (phi - ahi).abs() <= 3.0, "column {col}: {t}");
            assert!(plo > tlo && phi > thi, "column {col}: {t}");
        }
        assert_eq!(row(&t, "**a frame with palm detection**")[0], "429");
        // With no hand in view, video mode runs the palm model three times a frame (the whole
        // frame and the search's two windows).
        let no_hand = "**a frame with no hand (palm pass + 2 search windows)**";
        assert_eq!(row(&t, no_hand)[0], "849");
        let (nlo, _) = span(row(&t, no_hand)[1]);
        let (plo, _) = span(row(&t, "palm model")[1]);
        assert!((nlo - 3.0 * (plo + 1.0 * 4.0 + 0.5 * 4.0)).abs() <= 3.0, "{t}");
        // The run's own --search-idle-windows (and the search off: the palm pass alone).
        let one = table("Lite", (283.0, 146.0), None, 1);
        assert_eq!(row(&one, "**a frame with no hand (palm pass + 1 search window)**")[0], "566");
        let off = table("Lite", (283.0, 146.0), None, 0);
        assert_eq!(row(&off, "**a frame with no hand (palm pass)**")[0], "283");
    }

    #[test]
    fn without_an_x86_run_only_the_models_are_estimated() {
        let t = table("Full", (337.0, 331.0), None, 2);
        assert!(row(&t, "palm letterbox")[1..].iter().all(|c| *c == "–"), "{t}");
        assert_eq!(row(&t, "palm letterbox").len(), 7, "{t}");
        // The frame's total is then the models' alone.
        let (lo, _) = span(row(&t, "**a tracked frame**")[3]);
        let (mlo, _) = span(row(&t, "landmark model")[3]);
        assert!((lo - mlo).abs() < 0.2, "{t}");
    }
}
