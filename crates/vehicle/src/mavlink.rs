//! MAVLink to ArduSub (BlueROV2-class vehicles), acting as a ground station.
//!
//! - Reads the vehicle's HEARTBEAT (armed flag, mode, link liveness) and SYS_STATUS (battery).
//! - Heartbeat as a GCS (system 255 / component 190 by default) at 1 Hz, always.
//! - MANUAL_CONTROL streamed at a steady rate (20 Hz default) while the vehicle is heard from:
//!   x = surge, y = sway, r = yaw in [-1000, 1000], **z = heave in [0, 1000] with 500 neutral**;
//!   every output clamped and rate-limited. Neutral when idle.
//! - Motion is refused (neutral sticks, and [`MavlinkStatus::refused`] says why) while the vehicle
//!   reports itself disarmed; diversign never arms it.
//! - Lost link (no vehicle HEARTBEAT for `link_timeout_s`): neutral, then no more commanding, until
//!   the vehicle is heard again.
//! - Modes by COMMAND_LONG `MAV_CMD_DO_SET_MODE` with ArduSub's custom mode numbers (ALT_HOLD 2, SURFACE 9, …), only while
//!   armed and only when the vehicle's reported mode differs.

use crate::pilot::Setpoint;
use ::mavlink::dialects::ardupilotmega::{self as apm, MavMessage};
use ::mavlink::{MavConnection, MavHeader, MavlinkVersion};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Errors of the MAVLink link.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// The connection string is malformed.
    #[error("bad MAVLink connection {0:?}: expected udpin:HOST:PORT, udpout:HOST:PORT, udpbcast:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT or serial:DEVICE:BAUD")]
    Address(String),
    /// The vehicle sink spec names no known sink.
    #[error("unknown vehicle {0}: expected sim, log, log:FILE or mavlink:CONNECTION")]
    Sink(String),
    /// The connection could not be opened.
    #[error("MAVLink connection {address:?}: {err}")]
    Connect {
        /// The connection string.
        address: String,
        /// What failed.
        err: std::io::Error,
    },
}

/// ArduSub flight-mode numbers (`custom_mode`).
pub fn ardusub_mode(name: &str) -> Option<u32> {
    Some(match name {
        "STABILIZE" => 0,
        "ACRO" => 1,
        "ALT_HOLD" => 2,
        "AUTO" => 3,
        "GUIDED" => 4,
        "CIRCLE" => 7,
        "SURFACE" => 9,
        "POSHOLD" => 16,
        "MANUAL" => 19,
        _ => return None,
    })
}

/// The name of an ArduSub flight-mode number (`MODE_n` for one not listed).
pub fn ardusub_mode_name(n: u32) -> String {
    const NAMES: [&str; 9] =
        ["STABILIZE", "ACRO", "ALT_HOLD", "AUTO", "GUIDED", "CIRCLE", "SURFACE", "POSHOLD", "MANUAL"];
    NAMES.iter().find(|m| ardusub_mode(m) == Some(n)).map_or_else(|| format!("MODE_{n}"), |m| m.to_string())
}

/// Link settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MavlinkConfig {
    /// Our system id (ArduSub obeys manual control from its GCS id, 255 by default).
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
    /// The vehicle's system id.
    pub target_system: u8,
    /// MANUAL_CONTROL rate, Hz.
    pub control_hz: f64,
    /// Our heartbeat rate, Hz.
    pub heartbeat_hz: f64,
    /// Vehicle considered lost after this long without its HEARTBEAT, s.
    pub link_timeout_s: f64,
    /// Largest change of one stick per MANUAL_CONTROL message.
    pub max_step: i16,
    /// Stick magnitude at setpoint 1 (≤ 1000).
    pub stick_limit: i16,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        MavlinkConfig {
            system_id: 255,
            component_id: 190,
            target_system: 1,
            control_hz: 20.0,
            heartbeat_hz: 1.0,
            link_timeout_s: 1.5,
            max_step: 150,
            stick_limit: 1000,
        }
    }
}

/// What the link knows and does.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MavlinkStatus {
    /// The vehicle was heard within the link timeout.
    pub heard: bool,
    /// It reports itself armed.
    pub armed: bool,
    /// Its reported custom mode.
    pub mode: Option<u32>,
    /// MANUAL_CONTROL messages sent.
    pub manual_sent: u64,
    /// Heartbeats sent.
    pub heartbeats_sent: u64,
    /// Bytes that did not parse as MAVLink.
    pub rx_errors: u64,
    /// Why motion is refused right now, if it is.
    pub refused: Option<String>,
    /// The last sticks sent `[x, y, z, r]`.
    pub last_sticks: [i16; 4],
    /// Battery voltage (V) and remaining charge (%) from the vehicle's SYS_STATUS, when sent.
    pub battery: Option<(f32, i8)>,
}

#[derive(Default)]
struct Shared {
    setpoint: Setpoint,
    mode: Option<u32>,
    last_heard: Option<Instant>,
    status: MavlinkStatus,
}

/// A running MAVLink link to one vehicle.
pub struct MavlinkVehicle {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    sender: Option<JoinHandle<()>>,
}

pub(crate) fn valid_address(a: &str) -> bool {
    let Some((kind, rest)) = a.split_once(':') else { return false };
    match kind {
        "udpin" | "udpout" | "udpbcast" | "tcpin" | "tcpout" => {
            rest.rsplit_once(':').is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok())
        }
        "serial" => rest.rsplit_once(':').is_some_and(|(d, b)| !d.is_empty() && b.parse::<u32>().is_ok()),
        _ => false,
    }
}

/// Setpoint → sticks `[x, y, z, r]` (z: 0..1000, 500 neutral), clamped.
pub fn sticks(sp: Setpoint, limit: i16) -> [i16; 4] {
    let sp = sp.clamped();
    let l = limit.clamp(0, 1000) as f32;
    let s = |v: f32| (v * l).round().clamp(-1000.0, 1000.0) as i16;
    [s(sp.surge), s(sp.sway), (500.0 + sp.heave * l / 2.0).round().clamp(0.0, 1000.0) as i16, s(sp.yaw)]
}

/// The neutral sticks.
pub const NEUTRAL: [i16; 4] = [0, 0, 500, 0];

fn toward(cur: [i16; 4], want: [i16; 4], step: i16) -> [i16; 4] {
    let mut o = cur;
    for i in 0..4 {
        let d = (want[i] as i32 - cur[i] as i32).clamp(-(step as i32), step as i32);
        o[i] = (cur[i] as i32 + d) as i16;
    }
    o
}

impl MavlinkVehicle {
    /// Opens `address` and starts the heartbeat/control and receive threads.
    pub fn connect(address: &str, cfg: MavlinkConfig) -> Result<Self, VehicleError> {
        if !valid_address(address) {
            return Err(VehicleError::Address(address.to_string()));
        }
        let mut conn = ::mavlink::connect::<MavMessage>(address)
            .map_err(|err| VehicleError::Connect { address: address.to_string(), err })?;
        conn.set_protocol_version(MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        let conn = Arc::new(conn);
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        {
            // Receiver: blocks on the link; detached (it ends with the process or the link).
            let (conn, shared, stop) = (conn.clone(), shared.clone(), stop.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    match conn.recv() {
                        Ok((h, MavMessage::HEARTBEAT(hb)))
                            if h.system_id == cfg.target_system as u32
                                && hb.mavtype != apm::MavType::MAV_TYPE_GCS =>
                        {
                            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
                            s.last_heard = Some(Instant::now());
                            s.status.armed =
                                hb.base_mode.contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                            s.status.mode = Some(hb.custom_mode);
                        }
                        Ok((h, MavMessage::SYS_STATUS(ss))) if h.system_id == cfg.target_system as u32 => {
                            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
                            s.status.battery =
                                Some((ss.voltage_battery as f32 / 1000.0, ss.battery_remaining));
                        }
                        Ok(_) => {}
                        Err(_) => {
                            shared.lock().unwrap_or_else(|e| e.into_inner()).status.rx_errors += 1;
                            std::thread::sleep(Duration::from_millis(2));
                        }
                    }
                }
            });
        }
        let sender = {
            let (shared, stop) = (shared.clone(), stop.clone());
            std::thread::spawn(move || send_loop(conn.as_ref(), &shared, &stop, cfg))
        };
        Ok(MavlinkVehicle { shared, stop, sender: Some(sender) })
    }

    /// Sets what the vehicle should do: a setpoint and an ArduSub mode name (`ALT_HOLD`, `SURFACE`).
    pub fn set(&self, setpoint: Setpoint, mode: &str) {
        let mut s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        s.setpoint = setpoint.clamped();
        s.mode = ardusub_mode(mode);
    }

    /// The link's status.
    pub fn status(&self) -> MavlinkStatus {
        self.shared.lock().unwrap_or_else(|e| e.into_inner()).status.clone()
    }
}

impl Drop for MavlinkVehicle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.sender.take() {
            let _ = h.join();
        }
    }
}

fn header(cfg: &MavlinkConfig, seq: &mut u8) -> MavHeader {
    *seq = seq.wrapping_add(1);
    MavHeader { system_id: cfg.system_id as u32, component_id: cfg.component_id, sequence: *seq }
}

fn send_loop(
    conn: &(dyn MavConnection<MavMessage> + Send + Sync),
    shared: &Mutex<Shared>,
    stop: &AtomicBool,
    cfg: MavlinkConfig,
) {
    let period = Duration::from_secs_f64(1.0 / cfg.control_hz.clamp(1.0, 100.0));
    let hb_period = Duration::from_secs_f64(1.0 / cfg.heartbeat_hz.clamp(0.2, 10.0));
    let mut seq = 0u8;
    let mut last_hb: Option<Instant> = None;
    let mut last_mode_req: Option<Instant> = None;
    let mut sticks_now = NEUTRAL;
    let mut was_heard = false;
    loop {
        let tick = Instant::now();
        if last_hb.is_none_or(|t| tick.duration_since(t) >= hb_period) {
            let hb = MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: apm::MavType::MAV_TYPE_GCS,
                autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: apm::MavModeFlag::empty(),
                system_status: apm::MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            });
            if conn.send(&header(&cfg, &mut seq), &hb).is_ok() {
                shared.lock().unwrap_or_else(|e| e.into_inner()).status.heartbeats_sent += 1;
            }
            last_hb = Some(tick);
        }
        let (setpoint, mode, heard, armed, vmode) = {
            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
            let heard =
                s.last_heard.is_some_and(|t| tick.duration_since(t).as_secs_f64() <= cfg.link_timeout_s);
            s.status.heard = heard;
            (s.setpoint, s.mode, heard, s.status.armed, s.status.mode)
        };
        let stopping = stop.load(Ordering::Relaxed);
        let (refused, send) = if !heard {
            // Lost link: one last neutral, then stop commanding.
            (Some("vehicle not heard from: not commanding".to_string()), was_heard)
        } else if !armed {
            (Some("vehicle disarmed: motion refused (diversign never arms)".to_string()), true)
        } else {
            (None, true)
        };
        let want = if refused.is_some() || stopping { NEUTRAL } else { sticks(setpoint, cfg.stick_limit) };
        sticks_now = if refused.is_some() || stopping {
            NEUTRAL
        } else {
            toward(sticks_now, want, cfg.max_step.max(1))
        };
        if send {
            let mc = MavMessage::MANUAL_CONTROL(apm::MANUAL_CONTROL_DATA {
                x: sticks_now[0],
                y: sticks_now[1],
                z: sticks_now[2],
                r: sticks_now[3],
                buttons: 0,
                target: cfg.target_system,
            });
            if conn.send(&header(&cfg, &mut seq), &mc).is_ok() {
                let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
                s.status.manual_sent += 1;
                s.status.last_sticks = sticks_now;
            }
        }
        if heard && armed && !stopping {
            if let Some(m) = mode.filter(|m| Some(*m) != vmode) {
                if last_mode_req.is_none_or(|t| tick.duration_since(t) >= Duration::from_millis(500)) {
                    let sm = MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
                        param1: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
                        param2: m as f32,
                        param3: 0.0,
                        param4: 0.0,
                        param5: 0.0,
                        param6: 0.0,
                        param7: 0.0,
                        command: apm::MavCmd::MAV_CMD_DO_SET_MODE,
                        target_system: cfg.target_system,
                        target_component: 1,
                        confirmation: 0,
                    });
                    let _ = conn.send(&header(&cfg, &mut seq), &sm);
                    last_mode_req = Some(tick);
                }
            }
        }
        shared.lock().unwrap_or_else(|e| e.into_inner()).status.refused = refused;
        was_heard = heard;
        if stopping {
            break;
        }
        if let Some(rest) = period.checked_sub(tick.elapsed()) {
            std::thread::sleep(rest);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stick_ranges_and_neutral() {
        assert_eq!(sticks(Setpoint::default(), 1000), NEUTRAL);
        assert_eq!(
            sticks(Setpoint { surge: 1.0, sway: -1.0, heave: 1.0, yaw: -1.0 }, 1000),
            [1000, -1000, 1000, -1000]
        );
        assert_eq!(sticks(Setpoint { heave: -1.0, ..Setpoint::default() }, 1000)[2], 0);
        assert_eq!(
            sticks(Setpoint { heave: -5.0, surge: f32::NAN, ..Setpoint::default() }, 1000),
            [0, 0, 0, 0]
        );
        assert_eq!(toward(NEUTRAL, [1000, 0, 0, 0], 150), [150, 0, 350, 0]);
    }

    #[test]
    fn malformed_connection_strings_are_refused() {
        for a in [
            "",
            "udp:1.2.3.4:5",
            "udpin:0.0.0.0",
            "tcpout::5760",
            "udpout:host:99999",
            "serial:/dev/x:fast",
            "http://x",
        ] {
            let e = MavlinkVehicle::connect(a, MavlinkConfig::default())
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(e.contains("bad MAVLink connection"), "{a}: {e}");
        }
        assert_eq!(ardusub_mode("SURFACE"), Some(9));
        assert_eq!(ardusub_mode("ALT_HOLD"), Some(2));
        assert_eq!(ardusub_mode("FLY"), None);
    }
}
