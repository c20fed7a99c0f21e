//! What a shore-side watcher keeps of one vehicle: the samples it hears turned back into the
//! recording format (`recognitions.jsonl`, `commands.jsonl`, `states.jsonl`, `config.json`,
//! `end.json`), so that `replay` and `report` read a session recorded from the shore; and the
//! compact status line `watch` prints.

use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// One vehicle as the watcher knows it.
#[derive(Default)]
pub struct Vehicle {
    /// Its name (`diversign/NAME/…`).
    pub name: String,
    /// Its liveliness token is there.
    pub up: bool,
    /// Its run said it ended (an `end` sample).
    pub ended: bool,
    /// The run the samples belong to (`run` of its `info`), when known.
    pub run: Option<String>,
    /// Frames heard.
    pub frames: u64,
    /// Commands heard.
    pub commands: u64,
    /// Recognitions of this run went back in time: two runs publish under one name.
    pub interleaved: bool,
    /// Frames heard of the current run, and the first one's number.
    run_frames: u64,
    first_frame: Option<u64>,
    last_t: Option<f64>,
    /// The recording, with `--record`.
    pub recording: Option<diversign_media::Recorder>,
    state: Value,
    vehicle: Value,
    recognition: Value,
    last_command: Option<(f64, String)>,
    recent_t: std::collections::VecDeque<f64>,
}

/// The recording line of a `recognition` sample: `hands` as a list of `{"box": [x0, y0, x1, y1]}`
/// (the recording's list of hands; the landmarks are not published), everything else as heard.
pub fn recognition_line(sample: &Value) -> Value {
    let mut v = sample.clone();
    let boxes: Vec<Value> = sample["hands"]["boxes"]
        .as_array()
        .map(|b| b.iter().map(|b| json!({ "box": b })).collect())
        .unwrap_or_default();
    if let Value::Object(m) = &mut v {
        m.insert("hands".into(), Value::Array(boxes));
    }
    v
}

/// The first free folder for `name` under `root`: `NAME`, then `NAME-2`, `NAME-3`, …
pub fn free_dir(root: &Path, name: &str) -> PathBuf {
    let mut k = 1;
    loop {
        let d = if k == 1 { root.join(name) } else { root.join(format!("{name}-{k}")) };
        if !d.exists() {
            return d;
        }
        k += 1;
    }
}

fn num(v: &Value, k: &str) -> Option<f64> {
    v[k].as_f64()
}

impl Vehicle {
    /// A vehicle heard for the first time.
    pub fn new(name: &str) -> Vehicle {
        Vehicle { name: name.to_string(), ..Vehicle::default() }
    }

    /// Takes in a sample; returns the command it carries, if it is one (`(t, command, safety)`).
    /// Writes it into the recording when there is one.
    pub fn hear(&mut self, topic: &str, v: &Value) -> std::io::Result<Option<(f64, String, Option<String>)>> {
        match topic {
            "recognition" => {
                self.frames += 1;
                self.run_frames += 1;
                if self.first_frame.is_none() {
                    self.first_frame = v["frame"].as_u64();
                }
                if let Some(t) = num(v, "t") {
                    if self.last_t.is_some_and(|l| t < l) {
                        self.interleaved = true;
                    }
                    self.last_t = Some(t);
                    self.recent_t.push_back(t);
                    while self.recent_t.len() > 2 && self.recent_t.front().is_some_and(|f| t - f > 2.0) {
                        self.recent_t.pop_front();
                    }
                }
                self.recognition = v.clone();
                if let Some(r) = &mut self.recording {
                    r.recognition(&recognition_line(v))?;
                }
            }
            "command" => {
                self.commands += 1;
                let t = num(v, "t").unwrap_or(f64::NAN);
                let c = v["command"].as_str().unwrap_or("?").to_string();
                self.last_command = Some((t, c.clone()));
                if let Some(r) = &mut self.recording {
                    r.command(v)?;
                }
                return Ok(Some((t, c, v["safety"].as_str().map(str::to_string))));
            }
            "state" | "vehicle" => {
                if topic == "state" {
                    self.state = v.clone();
                } else {
                    self.vehicle = v.clone();
                }
                let line = self.state_line(num(v, "t"));
                if let Some(r) = &mut self.recording {
                    r.state(&line)?;
                }
            }
            "end" => {
                self.ended = true;
                if let Some(mut r) = self.recording.take() {
                    r.end(&self.end_line(v))?;
                }
            }
            _ => {}
        }
        Ok(None)
    }

    /// A new run begins under this name: its own counts start again.
    pub fn new_run(&mut self) {
        self.ended = false;
        self.interleaved = false;
        self.run_frames = 0;
        self.first_frame = None;
        self.last_t = None;
    }

    /// Frames the run says it had that this watcher did not hear (it joined late, or a link
    /// was down), once the run has ended.
    pub fn missing(&self, end: &Value) -> Option<u64> {
        let total = end["frames"].as_u64()?;
        Some(total.saturating_sub(self.run_frames))
    }

    /// `end.json` of a shore recording: the run's end, with what the watcher heard of it.
    fn end_line(&self, end: &Value) -> Value {
        let mut v = end.clone();
        if let Value::Object(m) = &mut v {
            m.insert(
                "heard_by_watch".into(),
                json!({"frames": self.run_frames, "first_frame": self.first_frame, "missing": self.missing(end)}),
            );
        }
        v
    }

    /// A `states.jsonl` line from the latest state and vehicle samples.
    fn state_line(&self, t: Option<f64>) -> Value {
        let mut state = Map::new();
        if let Value::Object(m) = &self.state {
            for (k, v) in m {
                if k != "t" {
                    state.insert(k.clone(), v.clone());
                }
            }
        }
        json!({
            "t": t,
            "state": state,
            "setpoint": self.vehicle["setpoint"],
            "pose": self.vehicle["pose"],
        })
    }

    /// Frames a second over the last two seconds of the run's clock.
    pub fn fps(&self) -> Option<f64> {
        let (a, b) = (self.recent_t.front()?, self.recent_t.back()?);
        (b > a).then(|| (self.recent_t.len() - 1) as f64 / (b - a))
    }

    /// The compact status line.
    pub fn status(&self) -> String {
        let r = &self.recognition;
        let st = &self.state;
        let mut s = format!("{}: ", self.name);
        s += match (self.up, self.ended) {
            (_, true) => "ended",
            (true, _) => "up",
            (false, _) => "gone",
        };
        if let Some(t) = num(r, "t") {
            s += &format!(", t {t:.1} s");
        }
        if let Some(p) = st["phase"].as_str() {
            s += &format!(", {p}");
            if let Some(d) = num(st, "deadline_s") {
                s += &format!(" until {d:.1} s");
            }
            if st["paused"].as_bool() == Some(true) {
                s += " (paused)";
            }
        }
        if let Some(l) = r["label"].as_str() {
            s += &format!(", {l}");
            match (num(r, "distance"), num(r, "gate")) {
                (Some(d), Some(g)) => s += &format!(" {d:.2}/{g:.2}"),
                (Some(d), None) => s += &format!(" {d:.2}"),
                _ => {}
            }
        }
        if let Some(n) = r["hands"]["count"].as_u64() {
            s += &format!(", {n} hand{}", if n == 1 { "" } else { "s" });
        }
        if let Some(f) = self.fps() {
            s += &format!(", {f:.1} fps");
        }
        let vs = &self.vehicle["status"];
        if let Some(m) = vs["reported_mode"].as_str().or(vs["mode"].as_str()) {
            s += &format!(", {m}");
            if vs["armed"].as_bool() == Some(true) {
                s += " armed";
            }
        }
        match &self.last_command {
            Some((t, c)) => s += &format!(", last {c} at {t:.1} s"),
            None => s += ", no command yet",
        }
        let plural = |n: u64| if n == 1 { "" } else { "s" };
        s += &format!(
            " ({} frame{}, {} command{} heard)",
            self.frames,
            plural(self.frames),
            self.commands,
            plural(self.commands)
        );
        if let Some(r) = &self.recording {
            s += &format!(" → {}", r.dir().display());
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recognitions_keep_their_boxes_as_a_list_of_hands() {
        let s = json!({"t": 1.0, "label": "Hold", "hands": {"count": 1, "boxes": [[1.0, 2.0, 3.0, 4.0]]}});
        let l = recognition_line(&s);
        assert_eq!(l["hands"], json!([{"box": [1.0, 2.0, 3.0, 4.0]}]));
        assert_eq!(l["label"], "Hold");
    }

    #[test]
    fn a_vehicle_records_what_it_hears_and_says_so() {
        let root = std::env::temp_dir().join(format!("diversign-shore-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dir = free_dir(&root, "rov");
        assert_eq!(dir, root.join("rov"));
        let mut v = Vehicle::new("rov");
        v.up = true;
        v.recording = Some(
            diversign_media::Recorder::create(&dir, &json!({"name": "rov"}))
                .unwrap_or_else(|e| panic!("{e}")),
        );
        assert_eq!(free_dir(&root, "rov"), root.join("rov-2"));
        for (i, l) in ["Hold", "Hold", "Surfacing"].iter().enumerate() {
            let s = json!({"t": i as f64 / 10.0, "label": l, "distance": 0.3, "gate": 0.7, "hands": {"count": 1, "boxes": [[0, 0, 9, 9]]}});
            assert!(v.hear("recognition", &s).unwrap_or_else(|e| panic!("{e}")).is_none());
        }
        v.hear("state", &json!({"t": 0.1, "phase": "Authorised", "deadline_s": 5.1}))
            .unwrap_or_else(|e| panic!("{e}"));
        let c = v.hear("command", &json!({"t": 0.2, "command": "Surfacing", "sent": true}));
        assert_eq!(c.unwrap_or_else(|e| panic!("{e}")), Some((0.2, "Surfacing".to_string(), None)));
        let line = v.status();
        assert!(
            line.contains("Authorised until 5.1 s") && line.contains("last Surfacing at 0.2 s"),
            "{line}"
        );
        assert!(line.contains("10.0 fps"), "{line}");
        v.hear("end", &json!({"t": 0.3, "reason": "end of source"})).unwrap_or_else(|e| panic!("{e}"));
        assert!(v.ended && v.recording.is_none());
        let rec = std::fs::read_to_string(dir.join("recognitions.jsonl")).unwrap_or_default();
        assert_eq!(rec.lines().count(), 3);
        let states = std::fs::read_to_string(dir.join("states.jsonl")).unwrap_or_default();
        assert!(states.contains("\"phase\":\"Authorised\""), "{states}");
        assert!(dir.join("end.json").is_file() && dir.join("commands.jsonl").is_file());
        let _ = std::fs::remove_dir_all(&root);
    }
}
