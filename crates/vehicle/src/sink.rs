//! Command sinks behind one trait: `log` (JSONL to a file or stdout), `sim` (the simulator) and
//! `mavlink:<connection>` (ArduSub). Each holds a [`Pilot`] that turns commands into setpoints.

use crate::mavlink::{MavlinkConfig, MavlinkVehicle, VehicleError};
use crate::pilot::{Pilot, Profile, Setpoint};
use crate::sim::{Diver, SimConfig, Simulator};
use diversign_core::{Command, Timestamp};
use std::io::Write;

/// Where commands go.
pub trait CommandSink: Send {
    /// A command issued at `t`.
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(), VehicleError>;
    /// Time passes to `t` (`dt` seconds since the last update); `error` is the diver's normalised
    /// image error when seen. Returns the setpoint now in force.
    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError>;
    /// One line saying what this sink is and its state.
    fn describe(&self) -> String;
    /// The vehicle's pose `[north m, east m, depth m, heading rad]`, when the sink knows it.
    fn pose(&self) -> Option<[f32; 4]> {
        None
    }
    /// The run ends at `t` (`why`: a signal, the end of the source…): the vehicle holds station
    /// with neutral sticks. Returns that setpoint.
    fn stop(&mut self, t: Timestamp, why: &str) -> Result<Setpoint, VehicleError> {
        let _ = why;
        self.command(t, Command::Hold)?;
        self.update(t, None, 0.0)
    }
}

/// JSONL of commands and setpoint changes.
pub struct LogSink {
    pilot: Pilot,
    out: Box<dyn Write + Send>,
    last: Option<Setpoint>,
}

impl LogSink {
    /// Logs to `out`.
    pub fn new(out: Box<dyn Write + Send>, profile: Profile) -> Self {
        LogSink { pilot: Pilot::new(profile), out, last: None }
    }
}

fn io(e: std::io::Error) -> VehicleError {
    VehicleError::Connect { address: "log".into(), err: e }
}

impl CommandSink for LogSink {
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(), VehicleError> {
        self.pilot.command(t, c);
        let line = serde_json::json!({"t": t.secs(), "command": c.as_str(), "mode": self.pilot.mode()});
        writeln!(self.out, "{line}").and_then(|_| self.out.flush()).map_err(io)
    }

    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError> {
        let sp = self.pilot.setpoint(t, error, dt);
        if self.last != Some(sp) {
            let line = serde_json::json!({"t": t.secs(), "setpoint": sp});
            writeln!(self.out, "{line}").and_then(|_| self.out.flush()).map_err(io)?;
            self.last = Some(sp);
        }
        Ok(sp)
    }

    fn describe(&self) -> String {
        format!("log sink, {:?}", self.pilot.activity())
    }

    fn stop(&mut self, t: Timestamp, why: &str) -> Result<Setpoint, VehicleError> {
        self.pilot.command(t, Command::Hold);
        let sp = self.pilot.setpoint(t, None, 0.0);
        let line = serde_json::json!({"t": t.secs(), "stop": why, "setpoint": sp, "mode": self.pilot.mode()});
        writeln!(self.out, "{line}").and_then(|_| self.out.flush()).map_err(io)?;
        self.last = Some(sp);
        Ok(sp)
    }
}

/// The simulator, driven by the pilot.
pub struct SimSink {
    pilot: Pilot,
    /// The simulated vehicle and diver.
    pub sim: Simulator,
}

impl SimSink {
    /// A simulator sink with the diver 3 m ahead at the vehicle's depth.
    pub fn new(profile: Profile, cfg: SimConfig) -> Self {
        let diver = Diver { x: 3.0, y: 0.0, depth: 5.0, vel: [0.0; 3] };
        SimSink { pilot: Pilot::new(profile), sim: Simulator::new(cfg, 5.0, diver) }
    }
}

impl CommandSink for SimSink {
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(), VehicleError> {
        self.pilot.command(t, c);
        Ok(())
    }

    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError> {
        // The simulator sees its own diver; an external error (from real perception) wins.
        let e = error.or_else(|| self.sim.diver_error());
        let sp = self.pilot.setpoint(t, e, dt);
        self.sim.step(sp, dt);
        Ok(sp)
    }

    fn pose(&self) -> Option<[f32; 4]> {
        let s = self.sim.state;
        Some([s.x, s.y, s.depth, s.yaw])
    }

    fn describe(&self) -> String {
        let s = self.sim.state;
        format!(
            "simulator: depth {:.2} m, ({:.2}, {:.2}) m, heading {:.1}°",
            s.depth,
            s.x,
            s.y,
            s.yaw.to_degrees()
        )
    }
}

/// ArduSub over MAVLink.
pub struct MavlinkSink {
    pilot: Pilot,
    link: MavlinkVehicle,
}

impl CommandSink for MavlinkSink {
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(), VehicleError> {
        self.pilot.command(t, c);
        Ok(())
    }

    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError> {
        let sp = self.pilot.setpoint(t, error, dt);
        self.link.set(sp, self.pilot.mode());
        Ok(sp)
    }

    fn describe(&self) -> String {
        let s = self.link.status();
        format!(
            "mavlink: heard {}, armed {}, mode {:?}, sticks {:?}{}",
            s.heard,
            s.armed,
            s.mode,
            s.last_sticks,
            s.refused.map(|r| format!(" — {r}")).unwrap_or_default()
        )
    }
}

/// Opens a sink from its spec: `log` (stdout), `log:FILE`, `sim`, or `mavlink:CONNECTION`.
pub fn open_sink(spec: &str, profile: Profile) -> Result<Box<dyn CommandSink>, VehicleError> {
    match spec.split_once(':') {
        None if spec == "log" => Ok(Box::new(LogSink::new(Box::new(std::io::stdout()), profile))),
        None if spec == "sim" => Ok(Box::new(SimSink::new(profile, SimConfig::default()))),
        Some(("log", file)) => {
            let f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(file)
                .map_err(|err| VehicleError::Connect { address: spec.to_string(), err })?;
            Ok(Box::new(LogSink::new(Box::new(f), profile)))
        }
        Some(("mavlink", conn)) => Ok(Box::new(MavlinkSink {
            pilot: Pilot::new(profile),
            link: MavlinkVehicle::connect(conn, MavlinkConfig::default())?,
        })),
        _ => {
            let shown: String = spec.chars().take(80).collect();
            let more = if spec.chars().count() > 80 { "…" } else { "" };
            Err(VehicleError::Sink(format!("{shown:?}{more}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinks_open_from_their_specs() {
        let dir = std::env::temp_dir().join(format!("diversign-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("cmds.jsonl");
        let mut log = open_sink(&format!("log:{}", f.display()), Profile::default()).unwrap();
        log.command(Timestamp(0), Command::Descend).unwrap();
        assert!(log.update(Timestamp(100_000), None, 0.1).unwrap().heave < 0.0);
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.lines().next().unwrap().contains(r#""command":"descend""#), "{text}");
        let mut sim = open_sink("sim", Profile::default()).unwrap();
        sim.command(Timestamp(0), Command::Ascend).unwrap();
        for k in 1..40 {
            sim.update(Timestamp(k * 100_000), None, 0.1).unwrap();
        }
        assert!(sim.describe().starts_with("simulator: depth 4."), "{}", sim.describe());
        assert!(open_sink("radio", Profile::default()).is_err());
        assert!(open_sink("mavlink:nonsense", Profile::default()).is_err());
    }
}
