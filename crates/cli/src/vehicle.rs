//! `diversign vehicle neutral`: one neutral MANUAL_CONTROL for what supervises diversign (the
//! BlueOS entrypoint, the topside systemd unit) to send when the diversign process died without
//! its own (SIGKILL, a crash, the OOM killer).

use anyhow::Result;
use clap::{Args, Subcommand};
use diversign_vehicle::mavlink::{send_neutral, MavlinkConfig};
use diversign_vehicle::VehicleSpec;
use std::time::Duration;

/// `diversign vehicle …`.
#[derive(Subcommand)]
pub enum VehicleCmd {
    /// Send a neutral MANUAL_CONTROL (x 0, y 0, z 500, r 0) as diversign's GCS identity (255/193)
    /// at once, three copies 20 ms apart, and exit: for a supervisor after the diversign process
    /// died abnormally, so that the last stick on the wire is neutral.
    Neutral(NeutralArgs),
}

/// Arguments of `diversign vehicle neutral`.
#[derive(Args)]
pub struct NeutralArgs {
    /// The vehicle, as `run --vehicle` names it: mavlink:CONNECTION.
    #[arg(long)]
    pub vehicle: VehicleSpec,
    /// The vehicle's system id (MANUAL_CONTROL's target).
    #[arg(long, default_value_t = 1)]
    pub target_system: u8,
    /// A listening connection (udpin, tcpin) waits this long for the vehicle's first message.
    #[arg(long, default_value_t = 2.0, value_name = "SECONDS", value_parser = crate::args::positive_seconds(60.0))]
    pub wait: f64,
}

/// Runs `diversign vehicle …`.
pub fn run(c: VehicleCmd) -> Result<()> {
    let VehicleCmd::Neutral(a) = c;
    let VehicleSpec::Mavlink(conn) = &a.vehicle else {
        anyhow::bail!("--vehicle {}: only a MAVLink vehicle (mavlink:CONNECTION) takes a neutral", a.vehicle);
    };
    let cfg = MavlinkConfig { target_system: a.target_system, ..MavlinkConfig::default() };
    let n = send_neutral(conn, &cfg, 3, Duration::from_secs_f64(a.wait))?;
    eprintln!(
        "vehicle: neutral MANUAL_CONTROL sent {n} time(s) as {}/{} to system {} over {conn}",
        cfg.system_id, cfg.component_id, cfg.target_system
    );
    Ok(())
}
