//! The Foxglove-native view of a flight, built from hexa's messages and the scenario, for the
//! MCAP log (beside hexa's own JSON channels) and for the live viewer.
//!
//! Channels of vehicle `v` ([`SceneChannel`]), in the fixed frame `world` (hexa's inertial
//! frame: x east, y north, z up, as Foxglove's 3-D panel draws it):
//! - `/hexa/v/foxglove/tf`: `foxglove.FrameTransform` `world → v` (position and yaw);
//! - `/hexa/v/foxglove/pose`: `foxglove.PoseInFrame`, the same pose;
//! - `/hexa/v/foxglove/scene`: `foxglove.SceneUpdate` with entities `vehicle`, `reference`,
//!   `flown`, `plan` and per obstacle `obstacle/<id>` (its body, its safety sphere of radius
//!   `r + r_safe` coloured by the vehicle's clearance, and a label);
//! - `/hexa/v/foxglove/metrics`: JSON `hexa.view_metrics` (tracking error and clearance), for
//!   plots.
//!
//! Contract: [`SceneBuilder`] turns each message into the channel messages it changes and
//! nothing else (each entity is replaced by its id; obstacles are drawn where they are at the
//! newest pose, so a set that comes after later states does not pull them back); a state with
//! a non-finite stamp or pose changes nothing, and an obstacle set's invalid obstacles are
//! left out (and so deleted from the view). The vehicle, the obstacles and the plan vanish
//! 2 s after their last refresh (a stopped controller's plan, a deletion a lossy viewer
//! dropped). Poses come from `true_state` once one has been seen (a simulation), from
//! `state` otherwise (a real vehicle), at most every [`SceneSettings::pose_interval_s`]; the
//! flown path and the reference are re-sent every [`SceneSettings::path_interval_s`] and
//! [`SceneSettings::reference_interval_s`] so a viewer that joins late sees them. Those
//! intervals count the messages' `stamp_s` (simulated time); the channel messages are stamped
//! with the sources' `wall_ns` (a `hexa sim` log stamps simulated time there).

#![warn(missing_docs)]

mod builder;
mod channels;
mod entities;
mod record;

pub use builder::{SceneBuilder, SceneSettings};
pub use channels::{ChannelSpec, SceneChannel, SceneMessage};
pub use record::SceneRecorder;
