//! The Zenoh benchmarks' own parts: a fleet of publishers linked on loopback (127.0.0.1) to one
//! watcher, and `bench zenoh` itself — every vehicle puts a recognition sample of a real one's
//! size at a fixed rate, the watcher reads everything — returned as figures with their Markdown.

use crate::publish::{PublishOptions, Publisher, Topic};
use crate::watch::{Heard, Message, Watcher};
use crate::{Join, Mode, ZenohError};
use diversign_pipeline::wire::{EndReason, EndRecord, HandSample, Recognition, RunInfo};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::{Duration, Instant};

/// A free TCP port on loopback (bound and released).
fn free_port() -> Result<u16, ZenohError> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(ZenohError::z)?;
    Ok(l.local_addr().map_err(ZenohError::z)?.port())
}

/// A watcher listening on a loopback port and one publisher per name linked to it, returned once
/// the watcher has seen every publisher's token (at most 10 s).
pub fn loopback_fleet(names: &[String]) -> Result<(Watcher, Vec<Publisher>), ZenohError> {
    let ep = format!("tcp/127.0.0.1:{}", free_port()?);
    let w = Watcher::start(&Join { mode: Mode::Peer, listen: vec![ep.clone()], connect: vec![] }, "*")?;
    let mut pubs = Vec::new();
    for n in names {
        let join =
            Join { mode: Mode::Peer, connect: vec![ep.clone()], listen: vec!["tcp/127.0.0.1:0".into()] };
        let info = RunInfo { name: n.clone(), ..RunInfo::default() };
        pubs.push(Publisher::start(PublishOptions { name: n.clone(), join, control_token: None, info })?);
    }
    let (mut up, until) = (0, Instant::now() + Duration::from_secs(10));
    while up < names.len() {
        match w.next(Duration::from_millis(100)) {
            Some(Heard::Up(_)) => up += 1,
            _ if Instant::now() > until => {
                return Err(ZenohError::Zenoh(format!(
                    "bench: the watcher heard {up} of {} vehicles",
                    names.len()
                )))
            }
            _ => {}
        }
    }
    Ok((w, pubs))
}

/// One vehicle's figures.
#[derive(Clone, Debug, Default)]
pub struct VehicleFigures {
    /// Its name.
    pub name: String,
    /// Samples put.
    pub sent: u64,
    /// Samples the watcher read.
    pub received: u64,
    /// Samples the publisher dropped (its queue full).
    pub dropped: u64,
    /// Each put, µs: serialising and queueing for the publisher's thread (what a frame pays).
    pub put_us: Vec<f64>,
    /// Each delivery, ms: put → the watcher's queue.
    pub delivery_ms: Vec<f64>,
}

/// `bench zenoh`'s result.
#[derive(Clone, Debug, Default)]
pub struct FleetFigures {
    /// Vehicles.
    pub vehicles: usize,
    /// Samples a second each.
    pub fps: f64,
    /// Seconds each.
    pub seconds: f64,
    /// Per vehicle.
    pub per_vehicle: Vec<VehicleFigures>,
    /// Samples the watcher's own queue lost.
    pub watcher_lost: u64,
}

/// A recognition sample of a real frame's size, put at `t` on the benchmark's clock.
fn sample(k: u64, t: f64) -> Recognition {
    Recognition {
        t,
        frame: k,
        name: format!("frame {k}"),
        label: "Hold".into(),
        candidate: Some("Hold".into()),
        distance: Some(0.4123),
        gate: Some(0.7412),
        gate_ratio: Some(0.5563),
        margin: Some(3),
        width: 640,
        height: 480,
        hands: vec![HandSample::boxed([301.2, 188.4, 455.9, 390.1])],
        bbox: Some([301.2, 188.4, 455.9, 390.1]),
        ..Recognition::default()
    }
}

/// `vehicles` publishers on loopback, each putting a recognition sample `fps` times a second for
/// `seconds`, to one watcher that reads everything (it waits up to 10 s past the end).
pub fn fleet(vehicles: usize, fps: f64, seconds: f64) -> Result<FleetFigures, ZenohError> {
    let names: Vec<String> = (1..=vehicles).map(|k| format!("rov{k}")).collect();
    let (w, pubs) = loopback_fleet(&names)?;
    let frames = (fps * seconds).round() as u64;
    let base = Instant::now();
    let period = Duration::from_secs_f64(1.0 / fps);
    let threads: Vec<_> = pubs
        .into_iter()
        .map(|mut p| {
            std::thread::spawn(move || {
                let mut put_us = Vec::with_capacity(frames as usize);
                for k in 0..frames {
                    std::thread::sleep(
                        (base + period.mul_f64(k as f64)).saturating_duration_since(Instant::now()),
                    );
                    let s = Instant::now();
                    p.send(Topic::Recognition, &sample(k, base.elapsed().as_secs_f64()));
                    put_us.push(s.elapsed().as_nanos() as f64 / 1e3);
                }
                let end = EndRecord {
                    t: frames as f64 / fps,
                    reason: EndReason::Other("bench".into()),
                    frames: frames as usize,
                    setpoint: Default::default(),
                    commands: 0,
                    heard_by_watch: None,
                };
                p.send(Topic::End, &end);
                let dropped = p.stats().dropped.load(std::sync::atomic::Ordering::Relaxed);
                p.close();
                (put_us, dropped)
            })
        })
        .collect();
    let mut heard: BTreeMap<String, (u64, Vec<f64>, bool)> = BTreeMap::new();
    let deadline = base + Duration::from_secs_f64(seconds + 10.0);
    while Instant::now() < deadline && !(heard.len() == vehicles && heard.values().all(|h| h.2)) {
        let Some(Heard::Sample { name, message }) = w.next(Duration::from_millis(100)) else { continue };
        let h = heard.entry(name).or_default();
        match *message {
            Message::Recognition(r) => {
                h.0 += 1;
                h.1.push((base.elapsed().as_secs_f64() - r.t).max(0.0) * 1e3);
            }
            Message::End(_) => h.2 = true,
            _ => {}
        }
    }
    let mut per_vehicle = Vec::new();
    for (name, t) in names.iter().zip(threads) {
        let (put_us, dropped) =
            t.join().map_err(|_| ZenohError::Zenoh("bench: a publisher thread panicked".into()))?;
        let (received, delivery_ms, _) = heard.remove(name).unwrap_or_default();
        per_vehicle.push(VehicleFigures {
            name: name.clone(),
            sent: frames,
            received,
            dropped,
            put_us,
            delivery_ms,
        });
    }
    Ok(FleetFigures { vehicles, fps, seconds, per_vehicle, watcher_lost: w.lost() })
}

impl FleetFigures {
    /// The table `bench zenoh` prints.
    pub fn to_markdown(&self) -> String {
        let q = |v: &[f64], p: f64| diversign_core::stats::quantile(v, p).unwrap_or(f64::NAN);
        let mut out = format!(
            "diversign bench zenoh — {} vehicle(s) × {} fps × {} s → one watcher, peers on loopback (127.0.0.1)\n\n",
            self.vehicles, self.fps, self.seconds
        );
        out.push_str("| vehicle | sent | received | lost | dropped by the publisher | put median µs | put p99 µs | delivery median ms | delivery p99 ms |\n");
        out.push_str("|---|---|---|---|---|---|---|---|---|\n");
        let mut lost_all = 0;
        for v in &self.per_vehicle {
            let lost = v.sent.saturating_sub(v.received);
            lost_all += lost;
            let _ = writeln!(
                out,
                "| {} | {} | {} | {lost} | {} | {:.1} | {:.1} | {:.2} | {:.2} |",
                v.name,
                v.sent,
                v.received,
                v.dropped,
                q(&v.put_us, 0.5),
                q(&v.put_us, 0.99),
                q(&v.delivery_ms, 0.5),
                q(&v.delivery_ms, 0.99)
            );
        }
        let lost =
            if lost_all == 0 { "no sample lost".to_string() } else { format!("{lost_all} samples lost") };
        let _ = writeln!(
            out,
            "\n{lost}; put = serialising a sample and queueing it for the publisher's thread (what a frame pays), delivery = put → the watcher's queue, same machine"
        );
        if self.watcher_lost > 0 {
            let _ = writeln!(out, "the watcher's own queue lost {}", self.watcher_lost);
        }
        out
    }
}
