//! How a reference set's k and gates are calibrated: the choices (a fixed or cross-validated k,
//! the gate quantile, and which rows may not vouch for each other). The classifier calibrates by
//! them and the reference set records them; both take them from here.

/// Default gate quantile.
pub const DEFAULT_QUANTILE: f64 = 0.98;

/// Which rows may not vouch for each other when the gates are calibrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrateBy {
    /// Leave one group (sequence, photo) out: tight gates, for a set that holds the diver's own
    /// references only.
    Group,
    /// Leave one session (person, recording) out where a class has several sessions (else one
    /// group, with the gates borrowed from the classes that have): gates that reflect how far a
    /// diver the set has never seen lies from its references. The default.
    Session,
}

impl CalibrateBy {
    /// The name used in files and flags.
    pub fn as_str(self) -> &'static str {
        match self {
            CalibrateBy::Group => "group",
            CalibrateBy::Session => "session",
        }
    }

    /// Parses `group` or `session`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "group" => Some(CalibrateBy::Group),
            "session" => Some(CalibrateBy::Session),
            _ => None,
        }
    }
}

/// Calibration choices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Fixed k, or `None` for the cross-validated choice.
    pub k: Option<usize>,
    /// Gate quantile in [0, 1].
    pub quantile: f64,
    /// Unit of the leave-out in the gate calibration.
    pub by: CalibrateBy,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration { k: None, quantile: DEFAULT_QUANTILE, by: CalibrateBy::Session }
    }
}
