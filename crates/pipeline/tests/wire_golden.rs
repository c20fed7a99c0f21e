//! The wire schema against golden files (issue 36, item 9): one JSONL file per message type under
//! `tests/golden/`, each line what a run writes today. A renamed, dropped or added field, a
//! changed rounding or a changed order fails here, and so does a golden line that no longer reads
//! back as itself. After a deliberate change of the schema, `DIVERSIGN_BLESS=1 cargo test -p
//! diversign-pipeline --test wire_golden` writes the files anew (and the change is reviewed in
//! the diff, with the readers of older recordings in mind).
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_interact::PhaseName;
use diversign_pipeline::wire::*;
use diversign_vehicle::control::Control;
use diversign_vehicle::{Setpoint, VehicleStatus};
use serde::{de::DeserializeOwned, Serialize};
use std::path::PathBuf;

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name)
}

/// `values` serialized, one line each, are the golden file `name`, and every golden line reads
/// back into the type and serializes to itself.
fn check<T: Serialize + DeserializeOwned>(name: &str, values: &[T]) {
    let ours: Vec<String> = values.iter().map(|v| serde_json::to_string(v).unwrap()).collect();
    let path = golden(name);
    if std::env::var_os("DIVERSIGN_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, ours.join("\n") + "\n").unwrap();
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), values.len(), "{name}: lines");
    for (k, (line, mine)) in lines.iter().zip(&ours).enumerate() {
        assert_eq!(line, mine, "{name} line {}: the schema changed", k + 1);
        let back: T = serde_json::from_str(line).unwrap_or_else(|e| panic!("{name} line {}: {e}", k + 1));
        assert_eq!(&serde_json::to_string(&back).unwrap(), line, "{name} line {}: does not read back", k + 1);
    }
}

fn hand() -> HandSample {
    HandSample {
        bbox: round_box([101.04, 52.96, 180.55, 170.0]),
        handedness: Some("Left".into()),
        handedness_score: Some(0.9731),
        landmarks: Some(vec![[0.25, 0.5, -0.0125]; 21]),
        world_landmarks: Some(vec![[0.0125, -0.025, 0.003]; 21]),
        presence: Some(0.9917),
        roi: Some(RoiSample { x_center: 0.5, y_center: 0.4, width: 0.3, height: 0.3, rotation: -0.1 }),
    }
}

#[test]
fn recognitions_are_the_golden_lines() {
    let full = Recognition {
        t: 1.25,
        frame: 7,
        name: "frame 7".into(),
        label: "REJECT".into(),
        candidate: Some("Hold".into()),
        distance: Some(round4(0.812_345_7)),
        gate: Some(round4(0.7)),
        gate_ratio: Some(round4(1.160_449)),
        margin: Some(2),
        width: 640,
        height: 480,
        hands: vec![hand()],
        bbox: Some(round_box([101.04, 52.96, 180.55, 170.0])),
        timings_ms: TimingsSample { hands: round3(12.345_678), recognize: round3(0.250_49) },
        damaged: None,
        enhanced: true,
        poor: Some("landmarks unsure (handedness 0.81)".into()),
        person: None,
    };
    let boxes =
        Recognition { hands: vec![HandSample::boxed(round_box([1.04, 2.0, 30.15, 40.0]))], ..full.clone() };
    let empty = Recognition {
        t: 2.0,
        frame: 8,
        name: "frame 8".into(),
        label: "NONE".into(),
        damaged: Some("a JPEG cut short".into()),
        ..Recognition::default()
    };
    // No hand found, a diver in view (the person detector's score and body size).
    let person = Recognition {
        t: 2.5,
        frame: 9,
        name: "frame 9".into(),
        label: "NONE".into(),
        width: 1280,
        height: 720,
        person: Some(PersonSample { score: round4(0.838_884_4), body_px: 2566.9 }),
        ..Recognition::default()
    };
    check("recognition.jsonl", &[full, boxes, empty, person]);
}

#[test]
fn commands_states_ends_and_marks_are_the_golden_lines() {
    let sent = CommandRecord {
        t: 2.0,
        command: diversign_core::Command::Descend,
        session: None,
        safety: None,
        sent: true,
        delivery: Some(diversign_vehicle::sink::Delivery::Sent),
        why: None,
    };
    let withheld = CommandRecord {
        t: 14.9,
        command: diversign_core::Command::Hold,
        safety: Some("stopped by SIGINT".into()),
        sent: false,
        delivery: Some(diversign_vehicle::sink::Delivery::Withheld),
        why: Some("control: pilot — the pilot's joystick (255/240)".into()),
        ..sent.clone()
    };
    check("command.jsonl", &[sent, withheld]);
    let phase = Phase {
        state: LogicState {
            phase: PhaseName::Confirming,
            holding: true,
            auth_deadline: Some(6.0),
            confirming: Some("Surfacing".into()),
            confirming_since: Some(1.5),
            tracking_until: None,
        },
        deadline_s: Some(6.0),
        paused: false,
        paused_why: None,
    };
    let vehicle = VehicleSample {
        t: 1.6,
        setpoint: Setpoint { heave: -0.5, ..Setpoint::default() },
        pose: None,
        status: VehicleStatus {
            kind: diversign_vehicle::SinkKind::Mavlink,
            mode: diversign_vehicle::ArduMode::AltHold,
            control: Control::Diver,
            armed: Some(true),
            heard: Some(true),
            depth_m: Some(3.2),
            ..VehicleStatus::default()
        },
    };
    check("state.jsonl", &[StateRecord::heard(1.6, &phase, &vehicle)]);
    check("state-change.jsonl", &[StateChange { t: 1.6, phase }]);
    check(
        "end.jsonl",
        &[EndRecord {
            t: 9.0,
            reason: EndReason::EndOfSource,
            frames: 90,
            setpoint: Setpoint::default(),
            commands: 3,
            heard_by_watch: None,
        }],
    );
    check("mark.jsonl", &[MarkRecord { t: 1.0, mark: "buddy in view".into() }]);
}

#[test]
fn the_roundings_are_the_schema_s() {
    // Four decimals for distances and ratios, a microsecond for stage times, a tenth of a pixel
    // for boxes.
    assert_eq!(round4(0.812_345_7), 0.8123);
    assert_eq!(round4(1.160_449), 1.1604);
    assert_eq!(round4(0.333_36), 0.3334);
    assert_eq!(round3(12.345_678), 12.346);
    assert_eq!(round_box([101.04, 52.96, 180.55, 170.0]), [101.0, 53.0, 180.6, 170.0]);
}

#[test]
fn lines_of_older_recordings_still_read() {
    // A command line from before `sent` and `delivery` existed: it was sent.
    let c: CommandRecord = serde_json::from_str(r#"{"t":1,"command":"hold","session":null}"#).unwrap();
    assert!(c.sent && c.delivery.is_none());
    // A recognition line with only the fields every version wrote.
    let r: Recognition = serde_json::from_str(r#"{"t":0.5,"frame":0,"label":"NONE"}"#).unwrap();
    assert_eq!((r.hands.len(), r.candidate, r.enhanced), (0, None, false));
}
