//! The shore side: a [`Watcher`] hears the vehicles under `diversign/` (one name or all) and
//! hands what it hears to its owner as [`Heard`] events: a vehicle coming and going (its
//! liveliness token) and every sample, read back into its [`Message`] type (the same
//! `diversign_pipeline::wire` types the run published). Zenoh's callbacks only queue (a bounded
//! queue; a full one counts the loss), so a slow owner never back-pressures the link.

use crate::publish::Topic;
use crate::{key, open, Join, ZenohError};
use diversign_pipeline::wire::{CommandRecord, EndRecord, Recognition, StateChange, VehicleSample};
use serde_json::Value;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, TrySendError};
use std::sync::Arc;
use std::time::Duration;
use zenoh::sample::SampleKind;
use zenoh::Wait;

/// Events queued for the owner at most (several seconds of many vehicles at 30 fps).
pub const QUEUE: usize = 100_000;

/// What a watcher hears.
#[derive(Clone, Debug, PartialEq)]
pub enum Heard {
    /// A vehicle's liveliness token appeared (it runs) or is there already.
    Up(String),
    /// It went away (its run ended, or the link to it broke).
    Down(String),
    /// A sample: the vehicle and what it said.
    Sample {
        /// The vehicle.
        name: String,
        /// The message.
        message: Box<Message>,
    },
    /// A sample that is not its topic's message (a vehicle running another version of
    /// diversign, or another program publishing under `diversign/`); it is counted as lost.
    Unreadable {
        /// The vehicle.
        name: String,
        /// The topic.
        topic: Topic,
        /// What did not fit.
        why: String,
    },
}

/// A sample, typed by its topic.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// `…/recognition`: a frame.
    Recognition(Recognition),
    /// `…/state`: the logic's state changed.
    State(StateChange),
    /// `…/command`: a command.
    Command(CommandRecord),
    /// `…/vehicle`: setpoint and status.
    Vehicle(VehicleSample),
    /// `…/end`: the run ended.
    End(EndRecord),
    /// `…/control/result`: the answer to a control (`ok`, and what was done or `error`).
    ControlResult(Value),
}

impl Message {
    /// Reads a payload published on `topic`.
    pub fn parse(topic: Topic, payload: &[u8]) -> Result<Message, serde_json::Error> {
        Ok(match topic {
            Topic::Recognition => Message::Recognition(serde_json::from_slice(payload)?),
            Topic::State => Message::State(serde_json::from_slice(payload)?),
            Topic::Command => Message::Command(serde_json::from_slice(payload)?),
            Topic::Vehicle => Message::Vehicle(serde_json::from_slice(payload)?),
            Topic::End => Message::End(serde_json::from_slice(payload)?),
            Topic::ControlResult => Message::ControlResult(serde_json::from_slice(payload)?),
        })
    }

    /// Its topic.
    pub fn topic(&self) -> Topic {
        match self {
            Message::Recognition(_) => Topic::Recognition,
            Message::State(_) => Topic::State,
            Message::Command(_) => Topic::Command,
            Message::Vehicle(_) => Topic::Vehicle,
            Message::End(_) => Topic::End,
            Message::ControlResult(_) => Topic::ControlResult,
        }
    }
}

/// A running watcher.
pub struct Watcher {
    session: zenoh::Session,
    rx: Receiver<Heard>,
    lost: Arc<AtomicU64>,
    _alive: zenoh::pubsub::Subscriber<()>,
    _data: zenoh::pubsub::Subscriber<()>,
}

/// The vehicle and the topic of a key `diversign/NAME/TOPIC…`.
fn split(key: &str) -> Option<(String, String)> {
    let rest = key.strip_prefix("diversign/")?;
    let (name, topic) = rest.split_once('/')?;
    Some((name.to_string(), topic.to_string()))
}

impl Watcher {
    /// Joins and listens to `pattern` (a vehicle name, or `*` for every vehicle).
    pub fn start(join: &Join, pattern: &str) -> Result<Watcher, ZenohError> {
        if pattern != "*" {
            crate::check_name(pattern)
                .map_err(|_| ZenohError::Pattern(pattern.chars().take(80).collect()))?;
        }
        let session = open(join)?;
        let (tx, rx) = sync_channel(QUEUE);
        let lost = Arc::new(AtomicU64::new(0));
        let (t1, l1) = (tx.clone(), Arc::clone(&lost));
        let alive = session
            .liveliness()
            .declare_subscriber(key(pattern, "alive"))
            .history(true)
            .callback(move |s| {
                let Some((name, _)) = split(s.key_expr().as_str()) else { return };
                let ev = if s.kind() == SampleKind::Put { Heard::Up(name) } else { Heard::Down(name) };
                if let Err(TrySendError::Full(_)) = t1.try_send(ev) {
                    l1.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(ZenohError::z)?;
        let l2 = Arc::clone(&lost);
        let data = session
            .declare_subscriber(format!("diversign/{pattern}/**"))
            .callback(move |s| {
                let Some((name, topic)) = split(s.key_expr().as_str()) else { return };
                // `alive`, `control` and `info` are not samples of a run.
                let Ok(topic) = topic.parse::<Topic>() else { return };
                let heard = match Message::parse(topic, &s.payload().to_bytes()) {
                    Ok(message) => Heard::Sample { name, message: Box::new(message) },
                    Err(e) => {
                        l2.fetch_add(1, Ordering::Relaxed);
                        Heard::Unreadable { name, topic, why: e.to_string() }
                    }
                };
                if let Err(TrySendError::Full(_)) = tx.try_send(heard) {
                    l2.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(ZenohError::z)?;
        Ok(Watcher { session, rx, lost, _alive: alive, _data: data })
    }

    /// The next event, waiting at most `d`.
    pub fn next(&self, d: Duration) -> Option<Heard> {
        self.rx.recv_timeout(d).ok()
    }

    /// Samples lost (the queue was full, or the payload was not its topic's message).
    pub fn lost(&self) -> u64 {
        self.lost.load(Ordering::Relaxed)
    }

    /// What a vehicle says it runs (`diversign/NAME/info`), asked now (at most `timeout`).
    pub fn info(&self, name: &str, timeout: Duration) -> Option<Value> {
        let replies = self.session.get(key(name, "info")).timeout(timeout).wait().ok()?;
        let reply = replies.recv().ok()?;
        let sample = reply.result().ok()?;
        serde_json::from_slice(&sample.payload().to_bytes()).ok()
    }

    /// Publishes a control to a vehicle (`diversign/NAME/control`).
    pub fn control(&self, name: &str, body: &Value) -> Result<(), ZenohError> {
        self.session
            .put(key(name, "control"), body.to_string())
            .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
            .wait()
            .map_err(ZenohError::z)
    }

    /// Routers and peers linked now.
    pub fn linked(&self) -> usize {
        crate::linked(&self.session)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_split_into_vehicle_and_topic() {
        assert_eq!(split("diversign/rov/command"), Some(("rov".into(), "command".into())));
        assert_eq!(split("diversign/rov/control/result"), Some(("rov".into(), "control/result".into())));
        assert_eq!(split("other/rov/command"), None);
    }

    #[test]
    fn samples_are_read_as_their_topics_message() {
        let m =
            Message::parse(Topic::Command, br#"{"t":1.5,"command":"ascend","session":null,"sent":false}"#);
        match m {
            Ok(Message::Command(c)) => assert_eq!((c.t, c.command.as_str(), c.sent), (1.5, "ascend", false)),
            other => panic!("{other:?}"),
        }
        let r = Message::parse(
            Topic::Recognition,
            br#"{"t":0.1,"frame":3,"label":"Hold","hands":[{"box":[1,2,3,4]}]}"#,
        );
        assert!(
            matches!(&r, Ok(Message::Recognition(r)) if r.frame == 3 && r.hands[0].bbox == [1.0, 2.0, 3.0, 4.0]),
            "{r:?}"
        );
        assert_eq!(r.map(|m| m.topic()).ok(), Some(Topic::Recognition));
        // A command without its time is not a command.
        assert!(Message::parse(Topic::Command, br#"{"command":"ascend"}"#).is_err());
    }
}
