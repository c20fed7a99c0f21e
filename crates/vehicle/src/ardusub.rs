//! ArduSub's flight modes as a type: the one table of their names and `custom_mode` numbers, so
//! that a misspelt mode is a compile error, not a mode request that silently never goes out.

use std::fmt;

/// An ArduSub flight mode (the ones ArduSub 4.x has). On the wire, its name (`ALT_HOLD`); the
/// default is ALT_HOLD, where diversign keeps station unless told otherwise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ArduMode {
    /// STABILIZE (0).
    Stabilize,
    /// ACRO (1).
    Acro,
    /// ALT_HOLD (2): holds depth; what diversign keeps station in by default.
    #[default]
    AltHold,
    /// AUTO (3).
    Auto,
    /// GUIDED (4): needs a position estimate.
    Guided,
    /// CIRCLE (7).
    Circle,
    /// SURFACE (9): ascends to the surface.
    Surface,
    /// POSHOLD (16): holds position; needs a position estimate.
    PosHold,
    /// MANUAL (19): the pilot's sticks, nothing held.
    Manual,
}

/// Every mode with its name and `custom_mode` number.
const TABLE: [(ArduMode, &str, u32); 9] = [
    (ArduMode::Stabilize, "STABILIZE", 0),
    (ArduMode::Acro, "ACRO", 1),
    (ArduMode::AltHold, "ALT_HOLD", 2),
    (ArduMode::Auto, "AUTO", 3),
    (ArduMode::Guided, "GUIDED", 4),
    (ArduMode::Circle, "CIRCLE", 7),
    (ArduMode::Surface, "SURFACE", 9),
    (ArduMode::PosHold, "POSHOLD", 16),
    (ArduMode::Manual, "MANUAL", 19),
];

impl ArduMode {
    /// The row of this mode in [`TABLE`].
    fn row(self) -> (ArduMode, &'static str, u32) {
        // Every variant has its row: the table is exhaustive (checked by the tests).
        TABLE.iter().copied().find(|(m, _, _)| *m == self).unwrap_or((self, "UNKNOWN", u32::MAX))
    }

    /// ArduSub's name (`ALT_HOLD`), as ground stations show it.
    pub fn name(self) -> &'static str {
        self.row().1
    }

    /// The `custom_mode` number in HEARTBEAT and DO_SET_MODE.
    pub fn number(self) -> u32 {
        self.row().2
    }

    /// The mode of a `custom_mode` number, if ArduSub has one.
    pub fn from_number(n: u32) -> Option<ArduMode> {
        TABLE.iter().find(|(_, _, k)| *k == n).map(|(m, _, _)| *m)
    }

    /// The mode of an ArduSub name (`ALT_HOLD`), if there is one.
    pub fn parse(name: &str) -> Option<ArduMode> {
        TABLE.iter().find(|(_, n, _)| *n == name).map(|(m, _, _)| *m)
    }

    /// The name of a `custom_mode` number: the mode's, or `MODE_n` for one ArduSub does not have.
    pub fn name_of(n: u32) -> String {
        ArduMode::from_number(n).map_or_else(|| format!("MODE_{n}"), |m| m.name().to_string())
    }
}

impl fmt::Display for ArduMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for ArduMode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for ArduMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<ArduMode, D::Error> {
        let name = String::deserialize(d)?;
        ArduMode::parse(&name).ok_or_else(|| {
            let known: Vec<&str> = TABLE.iter().map(|(_, n, _)| *n).collect();
            serde::de::Error::custom(format!(
                "unknown ArduSub mode {name:?} (expected one of {})",
                known.join(", ")
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mode_has_one_name_and_one_number_both_ways() {
        let all = [
            ArduMode::Stabilize,
            ArduMode::Acro,
            ArduMode::AltHold,
            ArduMode::Auto,
            ArduMode::Guided,
            ArduMode::Circle,
            ArduMode::Surface,
            ArduMode::PosHold,
            ArduMode::Manual,
        ];
        for m in all {
            assert_ne!(m.name(), "UNKNOWN", "{m:?} has no row");
            assert_eq!(ArduMode::from_number(m.number()), Some(m));
            assert_eq!(ArduMode::parse(m.name()), Some(m));
        }
        // ArduSub's own numbers (ArduSub/mode.h).
        assert_eq!(
            (ArduMode::AltHold.number(), ArduMode::Surface.number(), ArduMode::Manual.number()),
            (2, 9, 19)
        );
        assert_eq!(ArduMode::PosHold.to_string(), "POSHOLD");
        assert_eq!(ArduMode::name_of(5), "MODE_5");
        assert_eq!(ArduMode::parse("ALT HOLD"), None);
    }

    #[test]
    fn a_mode_is_its_name_on_the_wire_and_another_name_is_refused() {
        for m in [ArduMode::AltHold, ArduMode::PosHold, ArduMode::Surface] {
            let text = serde_json::to_string(&m).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(text, format!("\"{}\"", m.name()));
            assert_eq!(serde_json::from_str::<ArduMode>(&text).ok(), Some(m));
        }
        let e =
            serde_json::from_str::<ArduMode>("\"HOVER\"").err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            e.starts_with("unknown ArduSub mode \"HOVER\" (expected one of STABILIZE, ACRO, ALT_HOLD"),
            "{e}"
        );
    }
}
