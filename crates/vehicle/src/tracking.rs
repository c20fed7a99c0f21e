//! The Tracking controller: keeps the diver (hand box or body point) at the image centre. Yaw from
//! the horizontal pixel error, heave from the vertical one; PI with a dead band and saturation.

use serde::{Deserialize, Serialize};

/// Controller gains and limits (errors are normalised: pixel error / half the image size).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackingGains {
    /// Proportional gain on the horizontal error → yaw.
    pub kp_yaw: f32,
    /// Integral gain on the horizontal error → yaw (per second).
    pub ki_yaw: f32,
    /// Proportional gain on the vertical error → heave.
    pub kp_heave: f32,
    /// Integral gain on the vertical error → heave (per second).
    pub ki_heave: f32,
    /// Errors smaller than this (normalised) are treated as zero.
    pub dead_band: f32,
    /// Output limit per axis.
    pub max_output: f32,
}

impl Default for TrackingGains {
    fn default() -> Self {
        TrackingGains {
            kp_yaw: 0.9,
            ki_yaw: 0.3,
            kp_heave: 0.9,
            ki_heave: 0.3,
            dead_band: 0.03,
            max_output: 0.6,
        }
    }
}

/// PI controller state.
#[derive(Clone, Debug, Default)]
pub struct TrackingController {
    /// Gains.
    pub gains: TrackingGains,
    int_x: f32,
    int_y: f32,
}

impl TrackingController {
    /// A controller with `gains`.
    pub fn new(gains: TrackingGains) -> Self {
        TrackingController { gains, int_x: 0.0, int_y: 0.0 }
    }

    /// Clears the integrators (when tracking starts or the diver is lost).
    pub fn reset(&mut self) {
        self.int_x = 0.0;
        self.int_y = 0.0;
    }

    /// `(yaw, heave)` for the normalised error `(ex, ey)` (diver right of / below centre is
    /// positive) over `dt` seconds. Anti-windup: the integrator stops while the output saturates.
    pub fn update(&mut self, ex: f32, ey: f32, dt: f32) -> (f32, f32) {
        let g = self.gains;
        let db = |e: f32| if e.abs() < g.dead_band { 0.0 } else { e - g.dead_band * e.signum() };
        let (ex, ey) = (db(ex), db(ey));
        let yaw_raw = g.kp_yaw * ex + g.ki_yaw * (self.int_x + ex * dt);
        if yaw_raw.abs() < g.max_output {
            self.int_x += ex * dt;
        }
        // Diver below centre → go down (negative heave).
        let heave_raw = -(g.kp_heave * ey + g.ki_heave * (self.int_y + ey * dt));
        if heave_raw.abs() < g.max_output {
            self.int_y += ey * dt;
        }
        let lim = |v: f32| v.clamp(-g.max_output, g.max_output);
        (lim(g.kp_yaw * ex + g.ki_yaw * self.int_x), lim(-(g.kp_heave * ey + g.ki_heave * self.int_y)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signs_dead_band_and_saturation() {
        let mut c = TrackingController::new(TrackingGains::default());
        assert_eq!(c.update(0.01, -0.02, 0.1), (0.0, 0.0), "inside the dead band");
        let (yaw, heave) = c.update(0.5, 0.5, 0.1);
        assert!(yaw > 0.0, "diver to the right → turn right");
        assert!(heave < 0.0, "diver below → go down");
        let (yaw, _) = c.update(5.0, 0.0, 0.1);
        assert_eq!(yaw, 0.6, "saturated");
        for _ in 0..100 {
            c.update(5.0, 0.0, 0.1);
        }
        // No wind-up: once the error is gone the output is back inside the band quickly.
        let (yaw, _) = c.update(0.0, 0.0, 0.1);
        assert!(yaw.abs() < 0.6, "{yaw}");
    }
}
