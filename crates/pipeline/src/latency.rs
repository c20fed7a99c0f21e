//! Per-frame stage latencies of a run and the end-of-run table (median and 99th percentile after
//! the first frame, whose model warm-up is shown on its own, and arrival → command against a
//! 30 fps frame period).

use crate::Timings;

/// Stage times of every frame of a run, milliseconds.
#[derive(Clone, Debug, Default)]
pub struct Latency {
    /// Getting each frame from the source.
    pub decode: Vec<f64>,
    /// Hands.
    pub hands: Vec<f64>,
    /// Recognition.
    pub recognize: Vec<f64>,
    /// Logic and vehicle.
    pub logic: Vec<f64>,
    /// Arrival → command.
    pub total: Vec<f64>,
}

fn q(v: &[f64], q: f64) -> f64 {
    diversign_core::stats::quantile(v, q).unwrap_or(0.0)
}

impl Latency {
    /// Adds one frame.
    pub fn push(&mut self, t: &Timings) {
        self.decode.push(t.decode);
        self.hands.push(t.hands);
        self.recognize.push(t.recognize);
        self.logic.push(t.logic);
        self.total.push(t.total);
    }

    /// Arrival → command of every frame after the first (the first carries the models' warm-up).
    pub fn after_first(&self) -> Vec<f64> {
        self.total.get(1..).unwrap_or(&[]).to_vec()
    }

    /// The end-of-run table.
    pub fn report(&self) -> String {
        let first = self.total.first().copied().unwrap_or(0.0);
        let mut o = format!(
            "latency (ms, frames after the first; first frame {first:.1} ms incl. warm-up)\n                   median     p99\n"
        );
        let rest = |v: &Vec<f64>| v.get(1..).unwrap_or(&[]).to_vec();
        for (name, v) in [
            ("decode", &self.decode),
            ("hands", &self.hands),
            ("recognize", &self.recognize),
            ("logic+vehicle", &self.logic),
            ("arrival→command", &self.total),
        ] {
            let r = rest(v);
            o.push_str(&format!("  {name:<15} {:>7.2} {:>7.2}\n", q(&r, 0.5), q(&r, 0.99)));
        }
        let r = rest(&self.total);
        let (m, p) = (q(&r, 0.5), q(&r, 0.99));
        let period = 1000.0 / 30.0;
        o.push_str(&format!(
            "  arrival→command vs a 30 fps frame period ({period:.1} ms): median {:.2}, p99 {:.2} periods ({} frames)",
            m / period,
            p / period,
            self.total.len().saturating_sub(1)
        ));
        o
    }
}
