//! The small-hand search: palm detection on overlapping square windows of the frame at two or
//! more zoom levels, beside MediaPipe's one pass over the whole frame. The palm model sees its
//! input at 192×192, so in a 640×480 frame a hand 20 px wide is 6 px to it, and is lost; in a
//! window a third of the frame's height it is 24 px. Windows' detections are mapped back to the
//! frame and merged with the whole frame's (docs/perception.md "Hands at a distance").
//!
//! Scheduling (in [`crate::tracker`]): the windows run only while fewer hands than `max_hands` are
//! found or tracked; in image mode all of them, in video mode one window per palm pass, round
//! robin (two while nothing is tracked or seen by the whole frame's pass: [`IDLE_WINDOWS`]), the
//! windows around a hand just lost among them ([`Schedule`]); a tracked frame costs nothing more.

use crate::image::PixelRect;
use crate::palm::PalmDetection;
use std::fmt;

/// The palm score threshold in the windows by default (docs/perception.md "Hands at a distance").
pub const MIN_SCORE: f32 = 0.5;
/// The hand presence a hand only the search found needs by default (chosen on the drone photos,
/// the development set of docs/perception.md "Hands at a distance").
pub const MIN_PRESENCE: f32 = 0.8;
/// Image mode's guide by default: windows holding an anchor that scored at least this in the
/// whole frame's pass (0: every window).
pub const GUIDE: f32 = 0.0;
/// Video mode: the windows a palm pass runs by default while no hand is tracked and the whole
/// frame's pass found none. Such a frame then costs three palm passes: with the full models
/// (337 M multiply-adds a palm pass, 331 a landmark pass) 1011 against the 668 of a frame with
/// palm detection and one hand (MediaPipe's image mode), within twice that; three windows would
/// not be.
pub const IDLE_WINDOWS: u32 = 2;
/// The most windows `--search-idle-windows` may ask for.
pub const MAX_IDLE_WINDOWS: u32 = 8;
/// The largest zoom level (a window a quarter of the frame's short side).
pub const MAX_ZOOM: u32 = 4;
/// Neighbouring windows overlap by at least this fraction of their side, so that a hand smaller
/// than that is whole in one of them.
pub const OVERLAP: f32 = 0.25;
/// A window's palm overlapping a palm found already (the whole frame's, or a window's with a
/// higher score) by more than this IoU, or covering more than [`SAME_PALM_COVER`] of the smaller
/// of the two, is that palm.
const SAME_PALM_IOU: f32 = 0.3;
const SAME_PALM_COVER: f32 = 0.5;
/// Two palms whose hand regions overlap by more than this IoU are one hand: the tracker's
/// association threshold (MediaPipe's `AssociationNormRectCalculator`, 0.5).
const SAME_HAND_IOU: f32 = 0.5;
/// A window's palm wider than this fraction of the window is a large palm's part: the whole
/// frame's pass sees a palm that large.
const MAX_IN_WINDOW: f32 = 0.4;

/// Zoom levels of the search: zoom `z` cuts windows `1/z` of the frame's short side. Empty: no
/// search (MediaPipe's graph exactly).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Zooms(u8);

impl Zooms {
    /// No search.
    pub const OFF: Zooms = Zooms(0);

    /// The given levels (each in 2..=[`MAX_ZOOM`]).
    pub fn new(levels: &[u32]) -> Result<Zooms, String> {
        let mut bits = 0u8;
        for &z in levels {
            if !(2..=MAX_ZOOM).contains(&z) {
                return Err(format!(
                    "zoom {z}: each level must be 2 to {MAX_ZOOM} (windows 1/z of the frame)"
                ));
            }
            bits |= 1 << z;
        }
        Ok(Zooms(bits))
    }

    /// Parses `off` or a comma-separated list of levels (`2,3`).
    pub fn parse(s: &str) -> Result<Zooms, String> {
        let s = s.trim();
        if s == "off" || s == "none" {
            return Ok(Zooms::OFF);
        }
        let mut levels = Vec::new();
        for part in s.split(',') {
            let z: u32 = part.trim().parse().map_err(|_| {
                format!("{part:?}: expected zoom levels such as 2,3 (2 to {MAX_ZOOM}), or off")
            })?;
            levels.push(z);
        }
        Zooms::new(&levels)
    }

    /// Whether the search is off.
    pub fn is_off(self) -> bool {
        self.0 == 0
    }

    /// The levels, smallest first.
    pub fn levels(self) -> impl Iterator<Item = u32> {
        (2..=MAX_ZOOM).filter(move |z| self.0 & (1 << z) != 0)
    }
}

impl fmt::Display for Zooms {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_off() {
            return f.write_str("off");
        }
        let l: Vec<String> = self.levels().map(|z| z.to_string()).collect();
        f.write_str(&l.join(","))
    }
}

/// Starts of `n` windows of `side` along a length `len`, evenly spread from 0 to `len - side`.
fn starts(len: f32, side: f32) -> Vec<f32> {
    if len <= side {
        return vec![0.0];
    }
    let stride = side * (1.0 - OVERLAP);
    let n = ((len - side) / stride).ceil() as usize + 1;
    (0..n).map(|i| i as f32 * (len - side) / (n - 1) as f32).collect()
}

/// Most windows a frame is searched with: a frame of an extreme aspect ratio (thousands of
/// windows at its short side's scale) drops its highest zoom levels, and is not searched at all
/// when even the lowest would exceed this.
pub const MAX_WINDOWS: usize = 64;

/// The search windows of a `w`×`h` frame: squares, zoom level by level, row by row; at most
/// [`MAX_WINDOWS`] (the highest zoom levels dropped first).
pub fn windows(w: u32, h: u32, zooms: Zooms) -> Vec<PixelRect> {
    let mut levels: Vec<u32> = zooms.levels().collect();
    while !levels.is_empty() {
        let out = windows_at(w, h, &levels);
        if out.len() <= MAX_WINDOWS {
            return out;
        }
        levels.pop();
    }
    Vec::new()
}

fn windows_at(w: u32, h: u32, levels: &[u32]) -> Vec<PixelRect> {
    let (wf, hf) = (w as f32, h as f32);
    let mut out = Vec::new();
    for &z in levels {
        let side = wf.min(hf) / z as f32;
        if side < 8.0 {
            continue;
        }
        for y0 in starts(hf, side) {
            for x0 in starts(wf, side) {
                out.push(PixelRect {
                    cx: x0 + side / 2.0,
                    cy: y0 + side / 2.0,
                    w: side,
                    h: side,
                    rotation: 0.0,
                });
            }
        }
    }
    out
}

/// The windows to look in first for a hand just lost at `(x, y)` (pixels): at each zoom level
/// the window whose centre is nearest, the smallest windows first (the hand is seen largest
/// there). With [`OVERLAP`] the point lies within 3/8 of a side of the window's centre, or in
/// the half side along the frame's edge.
pub fn around(windows: &[PixelRect], x: f32, y: f32) -> Vec<usize> {
    let mut best: Vec<(f32, f32, usize)> = Vec::new();
    for (i, win) in windows.iter().enumerate() {
        let d = (win.cx - x).powi(2) + (win.cy - y).powi(2);
        match best.iter_mut().find(|(side, _, _)| (*side - win.w).abs() < 0.5) {
            Some(b) if d < b.1 => *b = (win.w, d, i),
            Some(_) => {}
            None => best.push((win.w, d, i)),
        }
    }
    best.sort_by(|a, b| a.0.total_cmp(&b.0));
    best.into_iter().map(|(_, _, i)| i).collect()
}

/// Video mode: the palm passes after a hand is lost that look around where it was
/// ([`Schedule`]): half a second at 30 frames/s when palm detection runs every frame, as it does
/// while no hand is tracked.
pub const LOST_PASSES: u32 = 16;
/// The most windows [`Schedule`] keeps around lost hands: two hands' at three zoom levels.
pub const MAX_NEAR: usize = 6;

/// Video mode's order of the windows: round robin over all of them, and for [`LOST_PASSES`]
/// palm passes after a hand is lost, the windows around where it was ([`around`]) in turn
/// beside it — one in each pass that runs two or more windows, every other pass otherwise.
/// A hand lost for a moment (noise, a turn, blur) is so looked for where it is likely to be
/// while the rest of the frame is still covered.
#[derive(Clone, Debug, Default)]
pub struct Schedule {
    next: usize,
    near: Vec<usize>,
    near_at: usize,
    near_left: u32,
}

impl Schedule {
    /// Starts again from the first window, nothing lost (new windows: another frame size).
    pub fn reset(&mut self) {
        self.next = 0;
        self.found();
    }

    /// A hand was found: no more looking where one was lost.
    pub fn found(&mut self) {
        self.near.clear();
        self.near_at = 0;
        self.near_left = 0;
    }

    /// A hand was lost at `(x, y)` (pixels of the frame `windows` cover). The windows around the
    /// hands lost since the last look ended, at most [`MAX_NEAR`] (the latest).
    pub fn lost(&mut self, windows: &[PixelRect], x: f32, y: f32) {
        if self.near_left == 0 {
            self.found();
        }
        for i in around(windows, x, y) {
            self.near.retain(|&k| k != i);
            if self.near.len() >= MAX_NEAR {
                self.near.remove(0);
            }
            self.near.push(i);
        }
        self.near_left = LOST_PASSES;
    }

    /// This palm pass's `want` windows (at least one, at most `n`, each once) into `picks`.
    pub fn pick(&mut self, n: usize, want: usize, picks: &mut Vec<usize>) {
        picks.clear();
        if n == 0 {
            return;
        }
        let want = want.clamp(1, n);
        if self.near_left > 0 && !self.near.is_empty() {
            self.near_left -= 1;
            if want >= 2 || self.near_left % 2 == 1 {
                picks.push(self.near[self.near_at % self.near.len()] % n);
                self.near_at += 1;
            }
        } else {
            self.found();
        }
        while picks.len() < want {
            let k = self.next % n;
            self.next = (k + 1) % n;
            if !picks.contains(&k) {
                picks.push(k);
            }
        }
    }
}

/// Whether a palm found in window `win` (coordinates normalised to the window) is one to keep:
/// not wider than [`MAX_IN_WINDOW`] of it, and not cut by one of its edges inside the frame (a
/// palm small enough for the search is whole in a neighbouring window, thanks to [`OVERLAP`]).
pub fn whole_in(d: &PalmDetection, win: &PixelRect, w: u32, h: u32) -> bool {
    let (x0, y0) = (win.cx - win.w / 2.0, win.cy - win.h / 2.0);
    let inner_left = x0 > 0.5;
    let inner_top = y0 > 0.5;
    let inner_right = x0 + win.w < w as f32 - 0.5;
    let inner_bottom = y0 + win.h < h as f32 - 0.5;
    d.width <= MAX_IN_WINDOW
        && d.height <= MAX_IN_WINDOW
        && !(inner_left && d.xmin < 0.0)
        && !(inner_top && d.ymin < 0.0)
        && !(inner_right && d.xmin + d.width > 1.0)
        && !(inner_bottom && d.ymin + d.height > 1.0)
}

/// A palm found in window `win` (coordinates normalised to the window) in the `w`×`h` frame's
/// normalised coordinates.
pub fn to_frame(mut d: PalmDetection, win: &PixelRect, w: u32, h: u32) -> PalmDetection {
    let (x0, y0) = (win.cx - win.w / 2.0, win.cy - win.h / 2.0);
    let (wf, hf) = (w as f32, h as f32);
    d.xmin = (x0 + d.xmin * win.w) / wf;
    d.ymin = (y0 + d.ymin * win.h) / hf;
    d.width = d.width * win.w / wf;
    d.height = d.height * win.h / hf;
    for k in &mut d.keypoints {
        k[0] = (x0 + k[0] * win.w) / wf;
        k[1] = (y0 + k[1] * win.h) / hf;
    }
    d
}

/// Whether two boxes `[x_min, y_min, width, height]` are one thing's: IoU above
/// [`SAME_PALM_IOU`], or one covering more than [`SAME_PALM_COVER`] of the smaller.
fn boxes_overlap(a: [f32; 4], b: [f32; 4]) -> bool {
    let ix = ((a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0])).max(0.0);
    let iy = ((a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1])).max(0.0);
    let smaller = (a[2] * a[3]).min(b[2] * b[3]);
    crate::roi::box_iou(a, b) > SAME_PALM_IOU || (smaller > 0.0 && ix * iy / smaller > SAME_PALM_COVER)
}

/// Whether two palms (frame coordinates) are one: their boxes overlap ([`boxes_overlap`]), or
/// the hand regions the landmark model would crop from them do (IoU above [`SAME_HAND_IOU`]: the
/// tracker would make them one hand, the later one winning, so a window's side view of a palm
/// found already would take that palm's region and lose its hand).
fn same(a: &PalmDetection, b: &PalmDetection, w: u32, h: u32) -> bool {
    let bx = |d: &PalmDetection| [d.xmin, d.ymin, d.width, d.height];
    boxes_overlap(bx(a), bx(b)) || a.to_roi(w, h).iou(&b.to_roi(w, h)) > SAME_HAND_IOU
}

/// Whether two hands' landmarks (image-normalised) are one hand: their boxes overlap as two
/// palms' do ([`boxes_overlap`]). Two palms of one hand seen from different windows can give two
/// landmark sets of it (a fist at 48 px: one of the two inside the other).
pub fn same_hand(a: &[[f32; 3]; 21], b: &[[f32; 3]; 21]) -> bool {
    let bounds = |l: &[[f32; 3]; 21]| {
        let m = l.iter().fold([f32::MAX, f32::MAX, f32::MIN, f32::MIN], |m, p| {
            [m[0].min(p[0]), m[1].min(p[1]), m[2].max(p[0]), m[3].max(p[1])]
        });
        [m[0], m[1], m[2] - m[0], m[3] - m[1]]
    };
    boxes_overlap(bounds(a), bounds(b))
}

/// A window's surer view of a palm found already: the landmark model tries it only when the palm
/// as found gives no hand ([`merge`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alternate {
    /// Index of the palm found already in `found`.
    pub of: usize,
    /// The window's view of it (frame coordinates).
    pub palm: PalmDetection,
}

/// Adds the windows' palms (`extra`, frame coordinates of a `w`×`h` frame) to the palms found
/// already (`found`, first, in their places and untouched): best score first, each one that is
/// not a palm already there ([`same`]). A window's view of a found palm that matches it box for
/// box (IoU above [`SAME_PALM_IOU`]) and scores higher is returned as that palm's [`Alternate`]:
/// where the whole frame's palm gives a hand it is MediaPipe's hand exactly, and only where it
/// gives none is the window's view tried (docs/perception.md "The merge").
pub fn merge(
    found: &mut Vec<PalmDetection>,
    mut extra: Vec<PalmDetection>,
    w: u32,
    h: u32,
) -> Vec<Alternate> {
    extra.sort_by(|a, b| b.score.total_cmp(&a.score));
    let whole = found.len();
    let mut alternates: Vec<Alternate> = Vec::new();
    for d in extra {
        if let Some(k) = found.iter().position(|f| same(f, &d, w, h)) {
            let first = alternates.iter().all(|a| a.of != k);
            if k < whole && first && d.score > found[k].score && found[k].iou(&d) > SAME_PALM_IOU {
                alternates.push(Alternate { of: k, palm: d });
            }
            continue;
        }
        found.push(d);
    }
    alternates
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zooms_parse_or_say_why() {
        assert_eq!(Zooms::parse("2,3").unwrap().levels().collect::<Vec<_>>(), [2, 3]);
        assert_eq!(Zooms::parse(" 3, 2 ").unwrap().to_string(), "2,3");
        assert!(Zooms::parse("off").unwrap().is_off());
        let e = Zooms::parse("5").unwrap_err();
        assert!(e.contains("2 to 4"), "{e}");
        let e = Zooms::parse("2,x").unwrap_err();
        assert!(e.contains("\"x\"") && e.contains("off"), "{e}");
        assert!(Zooms::parse("1").is_err() && Zooms::parse("").is_err());
    }

    #[test]
    fn a_lost_hand_is_looked_for_first_in_the_windows_centred_nearest_it() {
        let w = windows(640, 480, Zooms::parse("2,3").unwrap());
        for (x, y) in [(0.0, 0.0), (639.0, 479.0), (320.0, 240.0), (100.0, 400.0), (451.0, 77.0)] {
            let first = around(&w, x, y);
            let sides: Vec<f32> = first.iter().map(|&i| w[i].w).collect();
            assert_eq!(sides, [160.0, 240.0], "one window a level, the smallest first, at {x},{y}");
            for &i in &first {
                let r = w[i];
                // No window of the level is centred nearer.
                let d = |q: &PixelRect| (q.cx - x).hypot(q.cy - y);
                assert!(w.iter().filter(|q| q.w == r.w).all(|q| d(q) >= d(&r)), "{x},{y}");
                let (dx, dy) = ((r.cx - x).abs(), (r.cy - y).abs());
                let inner = |d: f32, c: f32, len: f32| {
                    d <= 0.375 * r.w + 1e-3 || c - r.w / 2.0 < 0.5 || c + r.w / 2.0 > len - 0.5
                };
                assert!(dx <= r.w / 2.0 && dy <= r.h / 2.0, "{x},{y} in window {i}");
                assert!(inner(dx, r.cx, 640.0) && inner(dy, r.cy, 480.0), "{x},{y} well inside {i}");
            }
        }
        assert!(around(&[], 10.0, 10.0).is_empty());
    }

    #[test]
    fn the_schedule_covers_every_window_and_looks_where_a_hand_was_lost() {
        let w = windows(640, 480, Zooms::parse("2,3").unwrap());
        let n = w.len();
        let mut s = Schedule::default();
        let mut picks = Vec::new();
        // Round robin: one window a pass covers the frame in n passes, two in n / 2.
        for want in [1, 2] {
            s.reset();
            let mut seen = vec![0; n];
            for _ in 0..n / want {
                s.pick(n, want, &mut picks);
                assert_eq!(picks.len(), want);
                picks.iter().for_each(|&i| seen[i] += 1);
            }
            assert!(seen.iter().all(|&c| c == 1), "{want} a pass: {seen:?}");
        }
        // A hand lost at (600, 40): the windows around it in turn beside the round robin.
        let near = around(&w, 600.0, 40.0);
        assert_eq!(near.len(), 2);
        s.reset();
        s.lost(&w, 600.0, 40.0);
        let mut rest = Vec::new();
        for pass in 0..LOST_PASSES as usize {
            s.pick(n, 2, &mut picks);
            assert_eq!(picks[0], near[pass % 2], "pass {pass}");
            rest.push(picks[1]);
        }
        // The round robin goes on, passing over a window the pass runs already.
        let mut k = 0;
        let mut want_rest = Vec::new();
        for pass in 0..LOST_PASSES as usize {
            k += usize::from(k == near[pass % 2]);
            want_rest.push(k);
            k += 1;
        }
        assert_eq!(rest, want_rest);
        assert!(near.contains(&3) && !rest.contains(&3), "{near:?} {rest:?}");
        s.pick(n, 2, &mut picks);
        assert_eq!(picks, [k, k + 1], "after {LOST_PASSES} passes the round robin alone");
        // One window a pass: the lost hand's windows every other pass, the first at once.
        s.reset();
        s.lost(&w, 600.0, 40.0);
        let mut one = Vec::new();
        for _ in 0..6 {
            s.pick(n, 1, &mut picks);
            one.extend_from_slice(&picks);
        }
        assert_eq!(one, [near[0], 0, near[1], 1, near[0], 2]);
        // A hand found ends it; losses while looking add their windows, at most MAX_NEAR.
        s.found();
        s.pick(n, 2, &mut picks);
        assert_eq!(picks, [3, 4], "the round robin alone, where it was");
        s.reset();
        for (x, y) in [(600.0, 40.0), (20.0, 460.0), (320.0, 240.0), (100.0, 100.0)] {
            s.lost(&w, x, y);
        }
        let mut firsts = Vec::new();
        for _ in 0..MAX_NEAR + 1 {
            s.pick(n, 2, &mut picks);
            firsts.push(picks[0]);
        }
        let latest: Vec<usize> = [(20.0, 460.0), (320.0, 240.0), (100.0, 100.0)]
            .iter()
            .flat_map(|&(x, y)| around(&w, x, y))
            .collect();
        assert_eq!(firsts[..MAX_NEAR], latest[..], "the latest three losses' windows, in turn");
        assert_eq!(firsts[MAX_NEAR], latest[0]);
        // Never more windows than there are, each once.
        s.reset();
        s.lost(&w[..1], 10.0, 10.0);
        s.pick(1, 5, &mut picks);
        assert_eq!(picks, [0]);
        s.pick(0, 2, &mut picks);
        assert!(picks.is_empty());
    }

    #[test]
    fn windows_cover_the_frame_with_overlap() {
        let w = windows(640, 480, Zooms::parse("2,3").unwrap());
        // Zoom 2: 240 px windows, 4 × 3; zoom 3: 160 px, 5 × 4.
        assert_eq!(w.len(), 12 + 20);
        for z in [240.0f32, 160.0] {
            let level: Vec<&PixelRect> = w.iter().filter(|r| r.w == z).collect();
            // Every pixel of the frame lies in a window of each level, and a hand a quarter of
            // the window wide lies whole in one.
            for (x, y) in [(0.0, 0.0), (639.0, 479.0), (320.0, 240.0), (100.0, 400.0)] {
                let hand = z * OVERLAP;
                let whole = level.iter().any(|r| {
                    let (x0, y0) = (r.cx - r.w / 2.0, r.cy - r.h / 2.0);
                    let (hx, hy) = (
                        (x - hand / 2.0).clamp(0.0, 640.0 - hand),
                        (y - hand / 2.0).clamp(0.0, 480.0 - hand),
                    );
                    hx >= x0 - 1e-3
                        && hy >= y0 - 1e-3
                        && hx + hand <= x0 + r.w + 1e-3
                        && hy + hand <= y0 + r.h + 1e-3
                });
                assert!(whole, "zoom {z}: a {hand} px hand at {x},{y}");
            }
            assert!(level.iter().all(|r| r.cx - r.w / 2.0 >= 0.0 && r.cx + r.w / 2.0 <= 640.0 + 1e-3));
        }
        assert!(windows(640, 480, Zooms::OFF).is_empty());
        // Extreme aspect ratios: bounded, the highest zooms dropped first, then nothing.
        assert_eq!(
            windows(1000, 300, Zooms::parse("2,3").unwrap()).len(),
            27,
            "zoom 2 only: 9 × 3 (with 3: 79)"
        );
        assert!(windows(4000, 100, Zooms::parse("2,3").unwrap()).is_empty());
        assert!(windows(1, 1, Zooms::parse("2,3").unwrap()).is_empty(), "windows under 8 px");
    }

    fn palm(x: f32, y: f32, s: f32, score: f32) -> PalmDetection {
        PalmDetection { score, xmin: x, ymin: y, width: s, height: s, keypoints: [[x, y]; 7] }
    }

    #[test]
    fn a_window_palm_maps_to_the_frame_and_merges_without_duplicates() {
        let win = PixelRect { cx: 400.0, cy: 300.0, w: 160.0, h: 160.0, rotation: 0.0 };
        let d = to_frame(palm(0.5, 0.25, 0.1, 0.9), &win, 640, 480);
        // Window origin (320, 220): x = 320 + 80 = 400 px, y = 220 + 40 = 260 px, 16 px wide.
        assert!((d.xmin * 640.0 - 400.0).abs() < 1e-3 && (d.ymin * 480.0 - 260.0).abs() < 1e-3);
        assert!((d.width * 640.0 - 16.0).abs() < 1e-3 && (d.height * 480.0 - 16.0).abs() < 1e-3);
        assert!((d.keypoints[3][0] * 640.0 - 400.0).abs() < 1e-3);
        let mut found = vec![palm(0.1, 0.1, 0.2, 0.6)];
        // Two windows saw the same small palm, and one saw the big one again, surer.
        let alt = merge(
            &mut found,
            vec![palm(0.6, 0.6, 0.05, 0.7), palm(0.602, 0.6, 0.05, 0.8), palm(0.11, 0.1, 0.2, 0.99)],
            640,
            480,
        );
        assert_eq!(found.len(), 2, "{found:?}");
        assert_eq!(found[0], palm(0.1, 0.1, 0.2, 0.6), "the whole frame's palm stays as found");
        assert_eq!(
            alt,
            vec![Alternate { of: 0, palm: palm(0.11, 0.1, 0.2, 0.99) }],
            "its surer view is a second try"
        );
        assert_eq!(found[1].score, 0.8, "the best of the duplicates");
        // A weaker view of a found palm is nothing, not even an alternate.
        let mut again = found.clone();
        assert!(merge(&mut again, vec![palm(0.1, 0.1, 0.2, 0.5)], 640, 480).is_empty());
        assert_eq!(again, found);
        // A small box inside a found one (a window saw part of that hand) is that hand, and is
        // not an alternate however sure.
        assert!(merge(&mut again, vec![palm(0.15, 0.15, 0.05, 0.999)], 640, 480).is_empty());
        assert_eq!(again, found);
        // Of two surer views, the surest is the alternate; a window palm is never another's.
        let mut one = vec![palm(0.5, 0.5, 0.2, 0.6)];
        let alt = merge(&mut one, vec![palm(0.58, 0.5, 0.2, 0.8), palm(0.42, 0.5, 0.2, 0.9)], 640, 480);
        assert_eq!(one.len(), 1, "{one:?}");
        assert_eq!(alt.iter().map(|a| (a.of, a.palm.xmin)).collect::<Vec<_>>(), vec![(0, 0.42)]);
    }

    #[test]
    fn a_palm_beside_a_found_one_whose_hand_region_is_that_hand_is_that_hand() {
        // A held-out clip's case: the whole frame's palm and a window's palm side by side, boxes
        // hardly overlapping, but the hand regions (2.6 times the palm) mostly the same. Kept, it
        // would take the found palm's region in association, and its hand with it.
        let whole = PalmDetection {
            score: 0.51,
            xmin: 0.465,
            ymin: 0.600,
            width: 0.040,
            height: 0.071,
            keypoints: [
                [0.48, 0.64],
                [0.47, 0.61],
                [0.46, 0.61],
                [0.46, 0.62],
                [0.49, 0.62],
                [0.47, 0.63],
                [0.47, 0.64],
            ],
        };
        let beside = PalmDetection { score: 0.79, xmin: 0.441, ..whole };
        assert!(whole.iou(&beside) < SAME_PALM_IOU, "the boxes alone are not one palm");
        assert!(whole.to_roi(1280, 720).iou(&beside.to_roi(1280, 720)) > SAME_HAND_IOU);
        let mut found = vec![whole];
        let alt = merge(&mut found, vec![beside], 1280, 720);
        assert_eq!((found.len(), alt.len()), (1, 0), "one hand, the whole frame's");
        // A palm well away is another hand.
        let far = PalmDetection { xmin: 0.2, ..beside };
        merge(&mut found, vec![far], 1280, 720);
        assert_eq!(found.len(), 2);
    }

    #[test]
    fn palms_cut_by_an_inner_window_edge_or_too_large_are_dropped() {
        // A window in the middle of the frame: every edge is inside the frame.
        let mid = PixelRect { cx: 320.0, cy: 240.0, w: 160.0, h: 160.0, rotation: 0.0 };
        assert!(whole_in(&palm(0.4, 0.4, 0.2, 0.9), &mid, 640, 480));
        assert!(!whole_in(&palm(-0.05, 0.4, 0.2, 0.9), &mid, 640, 480), "cut by the left edge");
        assert!(!whole_in(&palm(0.3, 0.9, 0.2, 0.9), &mid, 640, 480), "cut by the bottom edge");
        assert!(!whole_in(&palm(0.2, 0.2, 0.5, 0.9), &mid, 640, 480), "larger than the search looks for");
        // At the frame's corner, the frame's own edges cut nothing a neighbour would see whole.
        let corner = PixelRect { cx: 80.0, cy: 80.0, w: 160.0, h: 160.0, rotation: 0.0 };
        assert!(whole_in(&palm(-0.05, -0.02, 0.2, 0.9), &corner, 640, 480));
    }
}
