//! The run's events as wire records: the schema itself is `diversign_wire` (re-exported here);
//! this module makes its records of what the pipeline saw — a frame ([`recognition`], with each
//! hand's landmarks, for the recording; [`recognition_boxes`], the boxes only, for the console
//! and Zenoh), the logic's state after it ([`phase`], [`state`]), a command ([`command`]) and the
//! end of the run ([`end`]).

use crate::{CommandEvent, EndEvent, FrameEvent};
use diversign_hands::landmark::HandLandmarks;
use diversign_recognize::Hand;
pub use diversign_wire::*;

/// The box of a hand in pixels `[x0, y0, x1, y1]`, to a tenth of a pixel (landmarks are
/// normalised to the frame).
pub fn hand_box(p: &[[f32; 3]; 21], size: (u32, u32)) -> [f64; 4] {
    round_box(Hand { points: *p }.bbox_px(size.0, size.1))
}

/// What perception reported of a person in view without a hand.
pub fn person(p: &diversign_hands::pose::PersonSeen) -> PersonSample {
    PersonSample { score: round4(p.score), body_px: round1(p.body_px) }
}

/// A hand found in a frame of `size` pixels, with its landmarks.
pub fn hand(h: &HandLandmarks, size: (u32, u32)) -> HandSample {
    HandSample {
        bbox: hand_box(&h.landmarks, size),
        handedness: Some(h.handedness.to_string()),
        handedness_score: Some(h.handedness_score),
        landmarks: Some(h.landmarks.to_vec()),
        world_landmarks: Some(h.world_landmarks.to_vec()),
        presence: Some(h.presence),
        roi: Some(RoiSample {
            x_center: h.roi.x_center,
            y_center: h.roi.y_center,
            width: h.roi.width,
            height: h.roi.height,
            rotation: h.roi.rotation,
        }),
    }
}

/// One processed frame, its hands with their landmarks (the recording's line).
pub fn recognition(f: &FrameEvent) -> Recognition {
    with_hands(f, |h| hand(h, f.size))
}

/// One processed frame, its hands as their boxes only (what the console and Zenoh carry).
pub fn recognition_boxes(f: &FrameEvent) -> Recognition {
    with_hands(f, |h| HandSample::boxed(hand_box(&h.landmarks, f.size)))
}

fn with_hands(f: &FrameEvent, hand: impl Fn(&HandLandmarks) -> HandSample) -> Recognition {
    let d = f.prediction.decision;
    Recognition {
        t: f.t.secs(),
        frame: f.index as u64,
        name: f.name.to_string(),
        label: f.label_name.to_string(),
        candidate: f.candidate.map(str::to_string),
        distance: d.map(|d| round4(d.distance)),
        gate: d.filter(|d| d.gate_ratio > 0.0).map(|d| round4(d.gate())),
        gate_ratio: d.map(|d| round4(d.gate_ratio)),
        margin: d.map(|d| d.margin),
        width: f.size.0,
        height: f.size.1,
        hands: f.hands.iter().map(hand).collect(),
        bbox: f.prediction.bbox.map(round_box),
        timings_ms: TimingsSample { hands: round3(f.timings.hands), recognize: round3(f.timings.recognize) },
        damaged: f.image.and(f.problem).map(str::to_string),
        enhanced: f.enhanced,
        poor: f.prediction.poor.map(|p| p.to_string()),
        person: f.person.as_ref().map(person),
    }
}

/// A command as the pipeline issued it.
pub fn command(c: &CommandEvent) -> CommandRecord {
    CommandRecord {
        t: c.t.secs(),
        command: c.command,
        session: None,
        safety: c.safety.clone(),
        sent: c.sent,
        delivery: Some(c.delivery),
        why: c.why.clone(),
    }
}

/// The logic's state after a frame, with what the operator needs of it.
pub fn phase(f: &FrameEvent) -> Phase {
    Phase {
        state: LogicState::from(&f.state),
        deadline_s: f.state.auth_deadline.or(f.state.tracking_until),
        paused: f.paused,
        paused_why: f.paused_why.map(str::to_string),
    }
}

/// The `states.jsonl` line of a frame.
pub fn state(f: &FrameEvent) -> StateRecord {
    StateRecord::of(
        f.t.secs(),
        LogicState::from(&f.state),
        f.setpoint,
        f.pose,
        &f.vehicle,
        f.paused,
        f.paused_why,
    )
}

/// The end of a run.
pub fn end(e: &EndEvent) -> EndRecord {
    EndRecord {
        t: e.t.secs(),
        reason: e.reason.clone(),
        frames: e.frames,
        setpoint: e.setpoint,
        commands: e.commands,
        heard_by_watch: None,
    }
}
