//! Command sinks behind one trait: `log` (JSONL to a file or stdout), `sim` (the simulator) and
//! `mavlink:<connection>` (ArduSub). Each holds a [`Pilot`] that turns commands into setpoints.

use crate::mavlink::{MavlinkConfig, MavlinkVehicle, VehicleError};
use crate::pilot::{Pilot, Profile, Setpoint};
use crate::sim::{Diver, SimConfig, Simulator};
use diversign_core::{Command, Timestamp};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;

/// Which sink a run drives, parsed once from `--vehicle`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum VehicleSpec {
    /// The simulator.
    Sim,
    /// JSONL of commands and setpoints, to stdout (`None`) or appended to a file.
    Log(Option<PathBuf>),
    /// ArduSub over MAVLink (`udpout:HOST:PORT`, …).
    Mavlink(String),
}

impl std::str::FromStr for VehicleSpec {
    type Err = VehicleError;

    /// `sim`, `log`, `log:FILE` or `mavlink:CONNECTION` (the connection checked here).
    fn from_str(spec: &str) -> Result<VehicleSpec, VehicleError> {
        match spec.split_once(':') {
            None if spec == "sim" => Ok(VehicleSpec::Sim),
            None if spec == "log" => Ok(VehicleSpec::Log(None)),
            Some(("log", file)) if !file.is_empty() => Ok(VehicleSpec::Log(Some(PathBuf::from(file)))),
            Some(("mavlink", conn)) if crate::mavlink::valid_address(conn) => {
                Ok(VehicleSpec::Mavlink(conn.to_string()))
            }
            Some(("mavlink", conn)) => Err(VehicleError::Address(shorten(conn))),
            _ => Err(VehicleError::Sink(format!("{:?}", shorten(spec)))),
        }
    }
}

impl std::fmt::Display for VehicleSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            VehicleSpec::Sim => write!(f, "sim"),
            VehicleSpec::Log(None) => write!(f, "log"),
            VehicleSpec::Log(Some(p)) => write!(f, "log:{}", p.display()),
            VehicleSpec::Mavlink(c) => write!(f, "mavlink:{c}"),
        }
    }
}

fn shorten(s: &str) -> String {
    let shown: String = s.chars().take(80).collect();
    if s.chars().count() > 80 {
        format!("{shown}…")
    } else {
        shown
    }
}

/// What a sink can say about the vehicle, for a console or a publisher.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VehicleStatus {
    /// `sim`, `log` or `mavlink`.
    pub kind: &'static str,
    /// The flight mode diversign asks for (`ALT_HOLD`, `POSHOLD`, `SURFACE`).
    pub mode: &'static str,
    /// MAVLink: the vehicle was heard within the link timeout.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heard: Option<bool>,
    /// MAVLink: it reports itself armed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub armed: Option<bool>,
    /// MAVLink: the mode it reports.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reported_mode: Option<String>,
    /// MAVLink: the last MANUAL_CONTROL sticks sent `[x, y, z, r]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sticks: Option<[i16; 4]>,
    /// MAVLink: battery voltage, V.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub battery_v: Option<f32>,
    /// MAVLink: why motion is refused right now.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
}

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
    /// The vehicle's status (mode asked for, and what a real vehicle reports).
    fn status(&self) -> VehicleStatus;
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

    fn status(&self) -> VehicleStatus {
        VehicleStatus { kind: "log", mode: self.pilot.mode(), ..VehicleStatus::default() }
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

    fn status(&self) -> VehicleStatus {
        VehicleStatus { kind: "sim", mode: self.pilot.mode(), ..VehicleStatus::default() }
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

    fn status(&self) -> VehicleStatus {
        let s = self.link.status();
        VehicleStatus {
            kind: "mavlink",
            mode: self.pilot.mode(),
            heard: Some(s.heard),
            armed: Some(s.armed),
            reported_mode: s.mode.map(crate::mavlink::ardusub_mode_name),
            sticks: Some(s.last_sticks),
            battery_v: s.battery.map(|b| b.0),
            refused: s.refused,
        }
    }
}

/// Opens the sink `spec` names.
pub fn open_sink(spec: &VehicleSpec, profile: Profile) -> Result<Box<dyn CommandSink>, VehicleError> {
    Ok(match spec {
        VehicleSpec::Log(None) => Box::new(LogSink::new(Box::new(std::io::stdout()), profile)),
        VehicleSpec::Sim => Box::new(SimSink::new(profile, SimConfig::default())),
        VehicleSpec::Log(Some(file)) => {
            let f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(file)
                .map_err(|err| VehicleError::Connect { address: spec.to_string(), err })?;
            Box::new(LogSink::new(Box::new(f), profile))
        }
        VehicleSpec::Mavlink(conn) => Box::new(MavlinkSink {
            pilot: Pilot::new(profile),
            link: MavlinkVehicle::connect(conn, MavlinkConfig::default())?,
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinks_open_from_their_specs() {
        let dir = std::env::temp_dir().join(format!("diversign-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("cmds.jsonl");
        let spec = |s: &str| s.parse::<VehicleSpec>().unwrap();
        let mut log = open_sink(&spec(&format!("log:{}", f.display())), Profile::default()).unwrap();
        log.command(Timestamp(0), Command::Descend).unwrap();
        assert!(log.update(Timestamp(100_000), None, 0.1).unwrap().heave < 0.0);
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.lines().next().unwrap().contains(r#""command":"descend""#), "{text}");
        let mut sim = open_sink(&spec("sim"), Profile::default()).unwrap();
        sim.command(Timestamp(0), Command::Ascend).unwrap();
        for k in 1..40 {
            sim.update(Timestamp(k * 100_000), None, 0.1).unwrap();
        }
        assert!(sim.describe().starts_with("simulator: depth 4."), "{}", sim.describe());
        assert_eq!(spec("sim").to_string(), "sim");
        assert_eq!(
            spec("mavlink:udpout:127.0.0.1:14550"),
            VehicleSpec::Mavlink("udpout:127.0.0.1:14550".into())
        );
        for bad in ["radio", "log:", "mavlink:nonsense", ""] {
            assert!(bad.parse::<VehicleSpec>().is_err(), "{bad}");
        }
    }
}
