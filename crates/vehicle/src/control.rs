//! Who may move the vehicle: the diver (through diversign) or the pilot at the surface. A pure
//! state machine, fed with what the link hears and the operator does, times given in seconds on
//! one clock by the caller (nothing here reads a clock), so that every rule is tested alone.
//!
//! The rules (docs/design.md §6 "Sharing control with the pilot"):
//! - diversign moves the vehicle only in [`Control::Diver`], entered only by an explicit action
//!   ([`Authority::take`]: a console or Cockpit button, a Zenoh control, `run --take-control`);
//! - it is refused while another ground station's MANUAL_CONTROL was heard within
//!   [`JOYSTICK_QUIET_S`] (a joystick is forwarding: two streams would fight);
//! - the pilot wins at once ([`Control::Pilot`]): another station's MANUAL_CONTROL, a mode change
//!   diversign did not ask for, or a disarm ends diversign's control, and only a new explicit
//!   action gives it back;
//! - [`Authority::release`] (pause, the end of a run) leaves [`Control::Released`]; the pilot's
//!   station going silent for [`PILOT_SILENT_S`] does too, so that ArduSub's own GCS failsafe can
//!   act (diversign's stream would otherwise keep it fed).

use serde::{Deserialize, Serialize};

/// Another station's MANUAL_CONTROL heard this recently refuses [`Authority::take`], seconds.
pub const JOYSTICK_QUIET_S: f64 = 1.0;
/// The pilot's ground station silent this long (after it was heard) releases control, seconds
/// (ArduSub's FS_GCS_TIMEOUT is 5 s: diversign lets go before it would fire).
pub const PILOT_SILENT_S: f64 = 3.0;

/// Who has control.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    /// diversign commands the vehicle from the diver's gestures.
    Diver,
    /// The pilot took over; diversign is silent until given control again.
    Pilot,
    /// Nobody gave diversign control (the start), or it was released; it is silent.
    #[default]
    Released,
}

impl Control {
    /// `diver`, `pilot` or `released`.
    pub fn as_str(self) -> &'static str {
        match self {
            Control::Diver => "diver",
            Control::Pilot => "pilot",
            Control::Released => "released",
        }
    }
}

/// What the link should do after a change of control.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Handover {
    /// Nothing changed.
    None,
    /// diversign let go by itself: send neutral once, then nothing.
    NeutralThenSilence,
    /// The pilot took over: send nothing at all (a neutral would fight the pilot's input).
    Silence,
    /// diversign has control now: ask for its mode and start streaming.
    Taken,
}

/// The control state and why it is what it is.
#[derive(Clone, Debug, Default)]
pub struct Authority {
    state: Control,
    why: String,
    since: f64,
    other_manual: Option<(f64, u8, u8)>,
    mode: Option<u32>,
    armed: Option<bool>,
    /// The modes diversign asked for that the vehicle has not shown yet, oldest first (a SURFACE
    /// asked and an ALT_HOLD asked before the next heartbeat are both diversign's).
    asked: Vec<u32>,
    pilot_heartbeat: Option<f64>,
}

impl Authority {
    /// Released, at time `now`.
    pub fn new(now: f64) -> Authority {
        Authority {
            why: "not given control yet (console, Cockpit action or run --take-control)".into(),
            since: now,
            ..Authority::default()
        }
    }

    /// Who has control.
    pub fn state(&self) -> Control {
        self.state
    }

    /// Why (the last change's reason).
    pub fn why(&self) -> &str {
        &self.why
    }

    /// When the state last changed.
    pub fn since(&self) -> f64 {
        self.since
    }

    /// The last other station's MANUAL_CONTROL: when, and its system and component id.
    pub fn other_manual(&self) -> Option<(f64, u8, u8)> {
        self.other_manual
    }

    fn set(&mut self, now: f64, state: Control, why: String) {
        self.state = state;
        self.why = why;
        self.since = now;
    }

    /// The operator gives the diver control. Refused (with why) while another station's joystick
    /// is forwarding.
    pub fn take(&mut self, now: f64) -> Result<Handover, String> {
        if let Some((t, sys, comp)) = self.other_manual.filter(|(t, ..)| now - t < JOYSTICK_QUIET_S) {
            return Err(format!(
                "another ground station ({sys}/{comp}) sent MANUAL_CONTROL {:.1} s ago: its joystick is \
                 forwarding, and two streams would fight; disconnect the joystick (or turn off its \
                 forwarding in Cockpit) before giving the diver control",
                (now - t).max(0.0)
            ));
        }
        if let Some(t) = self.pilot_heartbeat.filter(|t| now - t > PILOT_SILENT_S) {
            return Err(format!(
                "the pilot's ground station has been silent for {:.1} s: diversign does not take a \
                 vehicle whose pilot cannot take it back",
                now - t
            ));
        }
        if self.state == Control::Diver {
            return Ok(Handover::None);
        }
        self.set(now, Control::Diver, "given control by the operator".into());
        Ok(Handover::Taken)
    }

    /// diversign lets go (pause, the end of the run): neutral once, then silence.
    pub fn release(&mut self, now: f64, why: &str) -> Handover {
        if self.state != Control::Diver {
            return Handover::None;
        }
        self.set(now, Control::Released, why.to_string());
        Handover::NeutralThenSilence
    }

    /// MANUAL_CONTROL for the vehicle from another station (system `sys`, component `comp`).
    pub fn heard_manual_control(&mut self, now: f64, sys: u8, comp: u8) -> Handover {
        self.other_manual = Some((now, sys, comp));
        if self.state != Control::Diver {
            return Handover::None;
        }
        self.set(
            now,
            Control::Pilot,
            format!("the pilot's joystick took over (MANUAL_CONTROL from {sys}/{comp})"),
        );
        Handover::Silence
    }

    /// A mode diversign asks for (so that the change it causes is not taken for the pilot's).
    pub fn asking(&mut self, mode: Option<u32>) {
        let Some(m) = mode else { return };
        if self.state != Control::Diver {
            // Not in control: nothing is sent, so only the latest counts once control is given.
            self.asked.clear();
        }
        self.asked.retain(|a| *a != m);
        self.asked.push(m);
        if self.asked.len() > 4 {
            self.asked.remove(0);
        }
    }

    /// A mode request that was refused or never answered: the vehicle will not show it as
    /// diversign's doing.
    pub fn forget(&mut self, mode: u32) {
        self.asked.retain(|a| *a != mode);
    }

    /// The vehicle's heartbeat: its mode (`name` for messages) and armed state.
    pub fn heard_vehicle(&mut self, now: f64, mode: u32, name: &str, armed: bool) -> Handover {
        let changed = self.mode.is_some_and(|m| m != mode);
        let disarmed = self.armed == Some(true) && !armed;
        self.mode = Some(mode);
        self.armed = Some(armed);
        // The modes asked before the one shown are settled.
        let ours = match self.asked.iter().position(|a| *a == mode) {
            Some(i) => {
                self.asked.drain(..i);
                true
            }
            None => false,
        };
        if self.state != Control::Diver {
            return Handover::None;
        }
        if disarmed {
            // A disarm while diversign had control is the pilot's (or a failsafe's) doing;
            // diversign never arms, and does not take the vehicle back when it is re-armed. (A
            // vehicle disarmed when control was given is waited for: nothing moves until armed.)
            self.set(now, Control::Pilot, "the vehicle was disarmed (by the pilot or a failsafe)".into());
            return Handover::Silence;
        }
        if changed && !ours {
            self.set(now, Control::Pilot, format!("the pilot changed the mode to {name}"));
            return Handover::Silence;
        }
        Handover::None
    }

    /// A heartbeat from another ground station (the pilot's).
    pub fn heard_pilot_station(&mut self, now: f64) {
        self.pilot_heartbeat = Some(now);
    }

    /// Time passes: the pilot's station silent too long releases control.
    pub fn tick(&mut self, now: f64) -> Handover {
        match self.pilot_heartbeat {
            Some(t) if self.state == Control::Diver && now - t > PILOT_SILENT_S => {
                self.set(
                    now,
                    Control::Released,
                    format!(
                        "the pilot's ground station has been silent for {:.1} s: released so that \
                         ArduSub's GCS failsafe can act",
                        now - t
                    ),
                );
                Handover::NeutralThenSilence
            }
            _ => Handover::None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_is_taken_only_explicitly_and_the_pilot_always_wins() {
        let mut a = Authority::new(0.0);
        assert_eq!(a.state(), Control::Released);
        assert_eq!(a.heard_vehicle(0.5, 19, "MANUAL", true), Handover::None);
        assert_eq!(a.take(1.0), Ok(Handover::Taken));
        assert_eq!(a.take(1.1), Ok(Handover::None));
        a.asking(Some(2));
        // Our own mode change is not the pilot's.
        assert_eq!(a.heard_vehicle(1.5, 2, "ALT_HOLD", true), Handover::None);
        assert_eq!(a.state(), Control::Diver);
        // The pilot's is.
        assert_eq!(a.heard_vehicle(2.0, 19, "MANUAL", true), Handover::Silence);
        assert_eq!(a.state(), Control::Pilot);
        assert!(a.why().contains("MANUAL"), "{}", a.why());
        // Back to the diver, then a joystick.
        assert_eq!(a.take(3.0), Ok(Handover::Taken));
        assert_eq!(a.heard_manual_control(3.5, 255, 240), Handover::Silence);
        assert!(a.why().contains("255/240"), "{}", a.why());
        // While it streams, control cannot be given; once quiet, it can.
        let e = a.take(4.0).unwrap_err();
        assert!(e.contains("255/240") && e.contains("joystick"), "{e}");
        assert_eq!(a.take(3.5 + JOYSTICK_QUIET_S + 0.01), Ok(Handover::Taken));
        // A disarm ends it; re-arming does not give it back.
        assert_eq!(a.heard_vehicle(6.0, 19, "MANUAL", false), Handover::Silence);
        assert_eq!(a.heard_vehicle(7.0, 19, "MANUAL", true), Handover::None);
        assert_eq!(a.state(), Control::Pilot);
    }

    #[test]
    fn every_mode_asked_is_diversigns_until_shown_and_a_disarmed_vehicle_is_waited_for() {
        let mut a = Authority::new(0.0);
        // Given control while disarmed: kept (nothing moves until the pilot arms).
        a.heard_vehicle(0.1, 19, "MANUAL", false);
        a.take(0.5).unwrap();
        assert_eq!(a.heard_vehicle(1.0, 19, "MANUAL", false), Handover::None);
        assert_eq!(a.heard_vehicle(2.0, 19, "MANUAL", true), Handover::None);
        assert_eq!(a.state(), Control::Diver);
        // SURFACE, then ALT_HOLD asked before the next heartbeat: both are diversign's.
        a.asking(Some(9));
        a.asking(Some(2));
        assert_eq!(a.heard_vehicle(3.0, 9, "SURFACE", true), Handover::None);
        assert_eq!(a.heard_vehicle(4.0, 2, "ALT_HOLD", true), Handover::None);
        assert_eq!(a.state(), Control::Diver);
        // SURFACE is settled now: shown again, it is the pilot's.
        assert_eq!(a.heard_vehicle(5.0, 9, "SURFACE", true), Handover::Silence);
        // A refused request is forgotten: the pilot choosing that mode later is seen.
        a.take(6.0).unwrap();
        a.asking(Some(4));
        a.forget(4);
        assert_eq!(a.heard_vehicle(7.0, 4, "GUIDED", true), Handover::Silence);
        // A pilot whose station went silent could not take the vehicle back: not taken.
        a.heard_pilot_station(8.0);
        assert!(a.take(8.0 + PILOT_SILENT_S + 0.5).unwrap_err().contains("silent"));
    }

    #[test]
    fn release_sends_neutral_once_and_a_silent_pilot_station_releases() {
        let mut a = Authority::new(0.0);
        assert_eq!(a.release(0.1, "paused"), Handover::None, "nothing to release");
        a.take(1.0).unwrap();
        assert_eq!(a.release(2.0, "gesture control paused"), Handover::NeutralThenSilence);
        assert_eq!((a.state(), a.why()), (Control::Released, "gesture control paused"));
        a.take(3.0).unwrap();
        // No pilot station ever heard: nothing to watch.
        assert_eq!(a.tick(100.0), Handover::None);
        a.heard_pilot_station(100.0);
        assert_eq!(a.tick(100.0 + PILOT_SILENT_S), Handover::None);
        assert_eq!(a.tick(100.0 + PILOT_SILENT_S + 0.1), Handover::NeutralThenSilence);
        assert!(a.why().contains("GCS failsafe"), "{}", a.why());
    }
}
