//! The vehicle side: what commands do. Motion profiles turn each command into a setpoint over time
//! (in the diver's frame for Left/Right), the Tracking controller keeps the diver centred in the
//! image, and a 4-DOF simulator with a pinhole camera closes the loop without hardware.
//!
//! Conventions: setpoints are normalised to [-1, 1] per axis — surge + forward, sway + to the
//! vehicle's right, heave + up, yaw + clockwise seen from above (turn right). The camera looks
//! forward along the vehicle's surge axis, facing the diver.

pub mod ardusub;
pub mod control;
pub mod helm;
pub mod mavlink;
pub mod scenario;
pub mod sim;
pub mod sink;
pub mod tracking;

pub use ardusub::ArduMode;
pub use helm::{Helm, HoldMode, Profile, Setpoint};
pub use sim::{Diver, SimConfig, Simulator, VehicleState};
pub use sink::{open_sink, CommandSink, SinkKind, SinkOptions, Stopped, VehicleSpec, VehicleStatus};
pub use tracking::{TrackingController, TrackingGains};
