//! The gesture-to-command interaction logic (docs/design.md §3): one parameterised state machine.
//!
//! Input is a time-ordered stream of per-frame labels; output is timestamped [`Command`]s and the
//! [`State`] after every event. The machine never reads a clock: time is the events' own timestamps,
//! and deadlines fire on the next event or on an explicit [`Machine::tick`].
//!
//! Rules (all times integer microseconds):
//! - **Hold** has the highest priority: it emits `track_end` if tracking, `hold` if not already
//!   holding, and (re)opens authorisation until `t + T_auth`.
//! - While authorised, the first task gesture becomes its command and consumes the authorisation.
//!   A gesture with confirmation time `T_c > 0` first enters *confirming*; it issues on the first
//!   frame with `t - t0 >= T_c` if every frame since `t0` showed it. Any other output cancels the
//!   confirmation and returns to the authorised state with the same deadline; when that output is
//!   itself a task gesture, it is then handled as the first task gesture of that state (it issues or
//!   starts its own confirmation on the same frame).
//! - **Tracking** is a state. With persistence `T_t` every Tracking frame extends it to `t + T_t`
//!   and it ends (`track_end` stamped with the deadline) when that passes; without persistence it
//!   ends on the first frame that is not Tracking. Hold ends it at once.
//! - A deadline `d` has passed at `t` when `t > d`; deadlines are checked before the event.
//! - `direct`: every onset (label differs from the previous frame's) of any gesture is issued, with
//!   no state.
//! - `formed` (the default of `run`) is `full` with every task gesture required to be formed
//!   before it acts: each is confirmed for at least `T_form` (a confirmation of
//!   `max(confirm_s, T_form)`), and a one-hand gesture that is a hand of a two-hand gesture (the
//!   vocabulary's `pair`) for at least `T_pair`, the time a second hand takes to join. Two rules
//!   change what cancels a confirmation: `REJECT`/`NONE` frames no longer than `T_gap` after the
//!   last frame of the gesture do not (the recognizer blinking is not the diver changing their
//!   mind), and neither do frames of one hand of a two-hand gesture being confirmed, within the
//!   same `T_gap` (one hand of the pair read alone).

use diversign_core::{Command, CommandEvent, GestureId, Label, Timestamp, Vocabulary};
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// The evaluation presets of the one machine (docs/design.md §3 "Conditions").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Condition {
    /// Every onset is issued at once; no authorisation.
    Direct,
    /// Hold authorisation only; no confirmation; Tracking ends on its first non-Tracking frame.
    Hold,
    /// Hold authorisation plus per-gesture confirmation.
    HoldConfirm,
    /// Authorisation, confirmation and Tracking persistence (the paper's deployed logic).
    Full,
    /// `Full`, with every task gesture confirmed for at least `T_form` and a hand of a two-hand
    /// gesture waiting `T_pair` for the second hand (diversign's default).
    Formed,
}

impl Condition {
    /// Every condition: the paper's four in the order of its Table III, then `formed`.
    pub const ALL: [Condition; 5] =
        [Condition::Direct, Condition::Hold, Condition::HoldConfirm, Condition::Full, Condition::Formed];

    /// The condition's name (`direct`, `hold`, `hold_confirm`, `full`).
    pub fn as_str(self) -> &'static str {
        match self {
            Condition::Direct => "direct",
            Condition::Hold => "hold",
            Condition::HoldConfirm => "hold_confirm",
            Condition::Full => "full",
            Condition::Formed => "formed",
        }
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Error for an unknown condition name.
#[derive(Debug, thiserror::Error)]
#[error("unknown condition {0:?} (expected direct, hold, hold_confirm, full or formed)")]
pub struct UnknownCondition(pub String);

impl FromStr for Condition {
    type Err = UnknownCondition;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Condition::ALL.into_iter().find(|c| c.as_str() == s).ok_or_else(|| UnknownCondition(s.to_string()))
    }
}

/// The tunable parameters, before a condition decides which of them are in effect.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Authorisation window `T_auth` in microseconds (default 5 s).
    pub auth_window_us: i64,
    /// Tracking persistence `T_t` in microseconds (default 3 s).
    pub track_persistence_us: i64,
    /// Confirmation time per gesture, indexed by [`GestureId`] (default: from the vocabulary).
    pub confirm_us: Vec<i64>,
    /// `formed` only: the least unbroken recognition of any task gesture, µs (default 0.2 s).
    pub form_us: i64,
    /// `formed` only: how long a hand of a two-hand gesture waits for the second hand, µs
    /// (default 1 s).
    pub pair_wait_us: i64,
    /// `formed` only: the longest run of `REJECT`/`NONE` that does not cancel a confirmation, µs
    /// (default 0.2 s).
    pub gap_us: i64,
}

/// Default `T_form`: transitional shapes (a fist opening, a thumb turning) are recognised as a
/// task gesture for one frame at a time on the recorded streams (docs/design.md §3).
pub const DEFAULT_FORM_US: i64 = 200_000;
/// Default `T_pair`: the recorded second hand joined 0.7 s after the first; 1 s leaves a margin.
pub const DEFAULT_PAIR_WAIT_US: i64 = 1_000_000;
/// Default `T_gap`: two frames at the recorded streams' 10 fps.
pub const DEFAULT_GAP_US: i64 = 200_000;

/// Changes to the defaults as a user gives them: seconds, and confirmations as
/// `GESTURE=SECONDS`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// `T_auth`.
    pub auth_window: Option<f64>,
    /// `T_t`.
    pub track_persistence: Option<f64>,
    /// `T_form`.
    pub form: Option<f64>,
    /// `T_pair`.
    pub pair_wait: Option<f64>,
    /// Confirmation times of single gestures, `GESTURE=SECONDS`.
    pub confirm: Vec<String>,
}

/// `v` seconds (≥ 0) of the flag `flag` in microseconds.
fn override_us(flag: &str, v: f64) -> Result<i64, InteractError> {
    if v.is_nan() || v < 0.0 {
        return Err(InteractError::Setting(format!("{flag} must be a number of seconds >= 0, got {v}")));
    }
    diversign_core::secs_to_micros(v).map_err(|e| InteractError::Setting(format!("{flag}: {e}")))
}

impl Settings {
    /// The defaults of `vocab` with `o` applied; a value out of range or a confirmation of no
    /// gesture is an error naming its flag.
    pub fn with_overrides(vocab: &Vocabulary, o: &Overrides) -> Result<Settings, InteractError> {
        let mut s = Settings::from_vocabulary(vocab);
        let fields = [
            ("--auth-window", o.auth_window, &mut s.auth_window_us),
            ("--track-persistence", o.track_persistence, &mut s.track_persistence_us),
            ("--form", o.form, &mut s.form_us),
            ("--pair-wait", o.pair_wait, &mut s.pair_wait_us),
        ];
        for (flag, v, field) in fields {
            if let Some(v) = v {
                *field = override_us(flag, v)?;
            }
        }
        for c in &o.confirm {
            let bad = |m: String| InteractError::Setting(format!("--confirm {c:?}: {m}"));
            let (g, v) = c.split_once('=').ok_or_else(|| bad("expected GESTURE=SECONDS".into()))?;
            let id =
                vocab.id(g.trim()).ok_or_else(|| bad(format!("no gesture named {g:?} in the vocabulary")))?;
            let v: f64 = v.trim().parse().map_err(|e| bad(format!("{v:?} is not a number: {e}")))?;
            s.confirm_us[id.0 as usize] = override_us("--confirm", v)?;
        }
        Ok(s)
    }

    /// Defaults of docs/design.md §3, with confirmation times taken from the vocabulary.
    pub fn from_vocabulary(vocab: &Vocabulary) -> Self {
        Settings {
            auth_window_us: 5_000_000,
            track_persistence_us: 3_000_000,
            confirm_us: vocab.gestures().iter().map(|g| g.confirm_us).collect(),
            form_us: DEFAULT_FORM_US,
            pair_wait_us: DEFAULT_PAIR_WAIT_US,
            gap_us: DEFAULT_GAP_US,
        }
    }

    /// The parameters `condition` puts in effect (the one statement of the conditions' rules):
    /// Direct needs no authorisation, only HoldConfirm, Full and Formed confirm, only Full and
    /// Formed persist Tracking, and Formed raises every task gesture's confirmation to `T_form`
    /// and a two-hand gesture's parts' to `T_pair`. `vocab` gives the confirmation time of a
    /// gesture these settings do not list.
    pub fn effective(&self, vocab: &Vocabulary, condition: Condition) -> Effective {
        let confirm = matches!(condition, Condition::HoldConfirm | Condition::Full | Condition::Formed);
        let formed = condition == Condition::Formed;
        let is_part = |name: &str| vocab.gestures().iter().any(|p| p.parts.iter().any(|n| n == name));
        let id = |name: &str| vocab.id(name).map(|g| g.0);
        Effective {
            gap_us: if formed { self.gap_us.max(0) } else { 0 },
            parts: vocab
                .gestures()
                .iter()
                .map(|g| if formed { g.parts.iter().filter_map(|n| id(n)).collect() } else { Vec::new() })
                .collect(),
            authorise: condition != Condition::Direct,
            auth_window_us: self.auth_window_us.max(0),
            track_persistence_us: matches!(condition, Condition::Full | Condition::Formed)
                .then_some(self.track_persistence_us.max(0)),
            confirm_us: vocab
                .gestures()
                .iter()
                .enumerate()
                .map(|(i, g)| {
                    if !confirm {
                        return 0;
                    }
                    let own = self.confirm_us.get(i).copied().unwrap_or(g.confirm_us).max(0);
                    if !formed || g.command == Command::Hold {
                        return own;
                    }
                    let pair = if is_part(&g.name) { self.pair_wait_us.max(0) } else { 0 };
                    own.max(self.form_us.max(0)).max(pair)
                })
                .collect(),
        }
    }
}

/// The parameters in effect under one condition.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Effective {
    /// A Hold must authorise task commands.
    pub authorise: bool,
    /// Authorisation window, µs.
    pub auth_window_us: i64,
    /// Tracking persistence, µs, when Tracking persists.
    pub track_persistence_us: Option<i64>,
    /// Confirmation time per gesture, µs (0: none).
    pub confirm_us: Vec<i64>,
    /// Longest run of `REJECT`/`NONE` that leaves a confirmation standing, µs (0: any cancels).
    pub gap_us: i64,
    /// Per gesture, the ids of the one-hand gestures its hands show, when their frames are gaps in
    /// its confirmation (`formed`); empty otherwise.
    pub parts: Vec<Vec<u16>>,
}

/// Error from feeding the machine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InteractError {
    /// An event's time is earlier than the previous one's.
    #[error("time went backwards: {t} after {last}")]
    TimeWentBackwards {
        /// The offending time.
        t: Timestamp,
        /// The latest time seen before.
        last: Timestamp,
    },
    /// A label names a gesture the machine's vocabulary does not have.
    #[error("gesture id {0} is not in the vocabulary")]
    UnknownGesture(u16),
    /// A setting out of range (the message names its flag).
    #[error("{0}")]
    Setting(String),
}

/// Where the machine is between events.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Not authorised: task gestures do nothing.
    Idle,
    /// A Hold opened authorisation until `deadline`.
    Authorised {
        /// Last instant at which a task gesture is still accepted.
        deadline: Timestamp,
    },
    /// A task gesture with a confirmation time is being confirmed.
    Confirming {
        /// The gesture being confirmed.
        gesture: GestureId,
        /// Its first recognition.
        since: Timestamp,
        /// The authorisation deadline it must complete by.
        deadline: Timestamp,
        /// Its latest recognition (a gap after it may be tolerated).
        seen: Timestamp,
    },
    /// Tracking is active.
    Tracking {
        /// When it ends without a further Tracking frame (`None` without persistence).
        until: Option<Timestamp>,
    },
}

/// A phase by name, as every message and display names it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhaseName {
    /// Waiting for Hold.
    #[default]
    Idle,
    /// Hold seen: a task command may follow until the deadline.
    Authorised,
    /// A task gesture is being confirmed.
    Confirming,
    /// Following the diver.
    Tracking,
}

impl PhaseName {
    /// `idle`, `authorised`, `confirming`, `tracking`.
    pub fn as_str(self) -> &'static str {
        match self {
            PhaseName::Idle => "idle",
            PhaseName::Authorised => "authorised",
            PhaseName::Confirming => "confirming",
            PhaseName::Tracking => "tracking",
        }
    }
}

impl std::fmt::Display for PhaseName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The machine's state, exposed after every event for live display and logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct State {
    /// The current phase.
    pub phase: Phase,
    /// True between a `hold` and the next task command.
    pub holding: bool,
}

impl State {
    /// The phase's name.
    pub fn phase_name(&self) -> PhaseName {
        match self.phase {
            Phase::Idle => PhaseName::Idle,
            Phase::Authorised { .. } => PhaseName::Authorised,
            Phase::Confirming { .. } => PhaseName::Confirming,
            Phase::Tracking { .. } => PhaseName::Tracking,
        }
    }

    /// A serialisable view, with times in seconds and gestures named by `vocab`.
    pub fn view<'a>(&self, vocab: &'a Vocabulary) -> StateView<'a> {
        let (deadline, confirming, since, until) = match self.phase {
            Phase::Idle => (None, None, None, None),
            Phase::Authorised { deadline } => (Some(deadline.secs()), None, None, None),
            Phase::Confirming { gesture, since, deadline, .. } => {
                (Some(deadline.secs()), Some(vocab.get(gesture).name.as_str()), Some(since.secs()), None)
            }
            Phase::Tracking { until } => (None, None, None, until.map(Timestamp::secs)),
        };
        StateView {
            phase: self.phase_name(),
            holding: self.holding,
            auth_deadline: deadline,
            confirming,
            confirming_since: since,
            tracking_until: until,
        }
    }
}

/// JSON shape of a [`State`].
#[derive(Clone, Debug, Serialize)]
pub struct StateView<'a> {
    /// Phase name.
    pub phase: PhaseName,
    /// Holding station.
    pub holding: bool,
    /// Authorisation deadline in seconds, when authorised or confirming.
    pub auth_deadline: Option<f64>,
    /// Gesture being confirmed.
    pub confirming: Option<&'a str>,
    /// First recognition of the gesture being confirmed, seconds.
    pub confirming_since: Option<f64>,
    /// Tracking deadline in seconds, when tracking with persistence.
    pub tracking_until: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Hold,
    Track,
    OneShot,
}

#[derive(Clone, Debug)]
struct Rule {
    role: Role,
    command: Command,
    confirm_us: i64,
    parts: Vec<u16>,
}

/// The interaction state machine.
#[derive(Clone, Debug)]
pub struct Machine {
    rules: Vec<Rule>,
    authorise: bool,
    auth_window_us: i64,
    track_persistence_us: Option<i64>,
    gap_us: i64,
    phase: Phase,
    holding: bool,
    prev: Label,
    last_t: Option<Timestamp>,
}

impl Machine {
    /// A fresh machine for `vocab` under `condition` with `settings`.
    ///
    /// The condition decides what is in effect: `direct` disables authorisation, `hold` zeroes
    /// confirmation and persistence, `hold_confirm` zeroes persistence, `full` keeps everything.
    pub fn new(vocab: &Vocabulary, settings: &Settings, condition: Condition) -> Self {
        let e = settings.effective(vocab, condition);
        let rules = vocab
            .gestures()
            .iter()
            .zip(&e.confirm_us)
            .zip(e.parts)
            .map(|((g, confirm_us), parts)| Rule {
                role: match g.command {
                    Command::Hold => Role::Hold,
                    Command::Track => Role::Track,
                    _ => Role::OneShot,
                },
                command: g.command,
                confirm_us: *confirm_us,
                parts,
            })
            .collect();
        Machine {
            rules,
            authorise: e.authorise,
            auth_window_us: e.auth_window_us,
            track_persistence_us: e.track_persistence_us,
            gap_us: e.gap_us,
            phase: Phase::Idle,
            holding: false,
            prev: Label::None,
            last_t: None,
        }
    }

    /// The state after the last event.
    pub fn state(&self) -> State {
        State { phase: self.phase, holding: self.holding }
    }

    /// When the gesture being confirmed is confirmed if it holds (its first recognition plus its
    /// confirmation time under this machine's condition); `None` when nothing is being confirmed.
    pub fn confirms_at(&self) -> Option<Timestamp> {
        match self.phase {
            Phase::Confirming { gesture, since, .. } => {
                Some(since.plus(self.rules[gesture.0 as usize].confirm_us))
            }
            _ => None,
        }
    }

    /// Applies one frame's label at time `t`, appending any commands to `out`.
    #[inline]
    pub fn step(
        &mut self,
        t: Timestamp,
        label: Label,
        out: &mut Vec<CommandEvent>,
    ) -> Result<(), InteractError> {
        self.advance(t)?;
        if let Label::Gesture(g) = label {
            if g.0 as usize >= self.rules.len() {
                return Err(InteractError::UnknownGesture(g.0));
            }
        }
        if !self.authorise {
            if let Label::Gesture(g) = label {
                if self.prev != label {
                    out.push(CommandEvent { t, command: self.rules[g.0 as usize].command });
                }
            }
            self.prev = label;
            return Ok(());
        }
        self.expire(t, out);
        match label {
            Label::Gesture(g) => {
                let rule = &self.rules[g.0 as usize];
                if rule.role == Role::Hold {
                    let command = rule.command;
                    if matches!(self.phase, Phase::Tracking { .. }) {
                        out.push(CommandEvent { t, command: Command::TrackEnd });
                    }
                    if !self.holding {
                        out.push(CommandEvent { t, command });
                        self.holding = true;
                    }
                    self.phase = Phase::Authorised { deadline: t.plus(self.auth_window_us) };
                } else {
                    self.task(t, g, out);
                }
            }
            Label::Reject | Label::None => match self.phase {
                // A gap longer than T_gap (any, without one) cancels the confirmation.
                Phase::Confirming { deadline, seen, .. } if t.0 - seen.0 > self.gap_us => {
                    self.phase = Phase::Authorised { deadline }
                }
                Phase::Tracking { until: None } => self.end_tracking(t, out),
                _ => {}
            },
        }
        self.prev = label;
        Ok(())
    }

    /// Lets time pass to `t` with no frame: fires any deadline that has passed.
    pub fn tick(&mut self, t: Timestamp, out: &mut Vec<CommandEvent>) -> Result<(), InteractError> {
        self.advance(t)?;
        if self.authorise {
            self.expire(t, out);
        }
        Ok(())
    }

    fn advance(&mut self, t: Timestamp) -> Result<(), InteractError> {
        if let Some(last) = self.last_t {
            if t < last {
                return Err(InteractError::TimeWentBackwards { t, last });
            }
        }
        self.last_t = Some(t);
        Ok(())
    }

    fn expire(&mut self, t: Timestamp, out: &mut Vec<CommandEvent>) {
        match self.phase {
            Phase::Authorised { deadline } | Phase::Confirming { deadline, .. } if t > deadline => {
                self.phase = Phase::Idle;
            }
            Phase::Tracking { until: Some(d) } if t > d => self.end_tracking(d, out),
            _ => {}
        }
    }

    fn end_tracking(&mut self, t: Timestamp, out: &mut Vec<CommandEvent>) {
        out.push(CommandEvent { t, command: Command::TrackEnd });
        self.phase = Phase::Idle;
    }

    fn task(&mut self, t: Timestamp, g: GestureId, out: &mut Vec<CommandEvent>) {
        match self.phase {
            Phase::Idle => {}
            Phase::Authorised { deadline } => self.begin(t, g, deadline, out),
            Phase::Confirming { gesture, since, deadline, seen } => {
                if gesture == g {
                    self.phase = Phase::Confirming { gesture, since, deadline, seen: t };
                    if t.0 - since.0 >= self.rules[g.0 as usize].confirm_us {
                        self.issue(t, g, out);
                    }
                } else if self.rules[gesture.0 as usize].parts.contains(&g.0) && t.0 - seen.0 <= self.gap_us {
                    // One hand of the pair being confirmed, read alone: a gap, as REJECT is.
                } else {
                    // Cancelled; back to authorised with the same deadline, and this frame is the
                    // first task gesture of that state.
                    self.begin(t, g, deadline, out);
                }
            }
            Phase::Tracking { until } => {
                if self.rules[g.0 as usize].role == Role::Track {
                    if until.is_some() {
                        self.phase = Phase::Tracking { until: self.track_persistence_us.map(|p| t.plus(p)) };
                    }
                } else if until.is_none() {
                    self.end_tracking(t, out);
                }
            }
        }
    }

    fn begin(&mut self, t: Timestamp, g: GestureId, deadline: Timestamp, out: &mut Vec<CommandEvent>) {
        if self.rules[g.0 as usize].confirm_us > 0 {
            self.phase = Phase::Confirming { gesture: g, since: t, deadline, seen: t };
        } else {
            self.issue(t, g, out);
        }
    }

    fn issue(&mut self, t: Timestamp, g: GestureId, out: &mut Vec<CommandEvent>) {
        let rule = &self.rules[g.0 as usize];
        out.push(CommandEvent { t, command: rule.command });
        self.holding = false;
        self.phase = if rule.role == Role::Track {
            Phase::Tracking { until: self.track_persistence_us.map(|p| t.plus(p)) }
        } else {
            Phase::Idle
        };
    }
}

#[cfg(test)]
mod tests;
