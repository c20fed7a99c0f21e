//! The colour each label is drawn in, the same in every picture diversign makes: the report's
//! charts, the recordings browser and the live console. Chosen to read on a white page and on
//! the console's dark one, and to keep neighbours in confusion (Surfacing / SurfacingTop, Left /
//! Right) apart.

/// `(label, colour)` for the vocabulary's gestures and the two non-gestures.
pub const LABEL_COLORS: [(&str, &str); 9] = [
    ("Hold", "#e69f00"),
    ("Diving", "#3a8fd9"),
    ("Surfacing", "#009e73"),
    ("SurfacingTop", "#7cb518"),
    ("Left", "#d55e00"),
    ("Right", "#a05195"),
    ("Tracking", "#cc79a7"),
    (crate::REJECT, "#9b5f5f"),
    (crate::NONE, "#6b7f8a"),
];

/// Colour of a label not in [`LABEL_COLORS`] (a custom vocabulary's gesture).
pub const OTHER_COLOR: &str = "#8c8c8c";

/// The colour `label` is drawn in.
pub fn label_color(label: &str) -> &'static str {
    LABEL_COLORS.iter().find(|(l, _)| *l == label).map_or(OTHER_COLOR, |(_, c)| c)
}

/// The table as a JSON object (`{"Hold": "#e69f00", …}`), for the pages' scripts.
pub fn label_colors_json() -> String {
    let body: Vec<String> = LABEL_COLORS.iter().map(|(l, c)| format!("\"{l}\":\"{c}\"")).collect();
    format!("{{{}}}", body.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_label_has_its_own_colour() {
        let mut seen: Vec<&str> = LABEL_COLORS.iter().map(|(_, c)| *c).collect();
        seen.push(OTHER_COLOR);
        let n = seen.len();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), n, "two labels share a colour");
        assert_eq!(label_color("Hold"), "#e69f00");
        assert_eq!(label_color("Wave"), OTHER_COLOR);
        let v: std::collections::BTreeMap<String, String> =
            serde_json::from_str(&label_colors_json()).expect("valid JSON");
        assert_eq!(v.len(), LABEL_COLORS.len());
    }
}
