//! MAVLink 2 for hexa, on the official rust-mavlink's generated `ardupilotmega` dialect (which
//! includes `common`).
//!
//! * [`frames`] — hexa's ENU/FLU frames ↔ MAVLink's NED/FRD, both ways (the one place signs
//!   are decided);
//! * [`modes`] — PX4's and ArduPilot's `custom_mode` numbers ↔ [`FlightMode`];
//! * [`messages`] — the messages hexa sends (heartbeat, commands, body-velocity setpoints with
//!   the velocity-and-yaw-rate type mask) and the checks on the setpoints it accepts;
//! * [`Endpoint`] — connection strings as rust-mavlink spells them (`udpin:`, `udpout:`,
//!   `tcpin:`, `tcpout:`, `serial:`);
//! * [`open`] — a link: a [`LinkSender`] any thread may clone and a [`LinkReceiver`] whose
//!   frame scan ([`FrameScanner`]) counts every refused frame by why (bad CRC, MAVLink 1,
//!   truncated, unknown id, bad flags, bad or missing signature, undecodable) instead of
//!   skipping it silently as rust-mavlink's own connections do.
//!
//! **Contract.** Only MAVLink 2 is spoken. With a [`SigningKey`], every frame sent is signed
//! and every frame received must carry a valid, fresh signature with that key (unsigned,
//! wrongly signed and replayed frames are counted in `bad_signature` and dropped). Nothing
//! here panics on any input bytes.

#![warn(missing_docs)]

mod endpoint;
pub mod frames;
mod link;
pub mod messages;
pub mod modes;
mod scanner;

pub use endpoint::{BadEndpoint, Endpoint};
pub use link::{FrameChannel, LinkConfig, LinkError, LinkReceiver, LinkSender, SigningKey, open};
pub use mavlink::MavHeader;
/// The dialect: `ardupilotmega`, a superset of `common`.
pub use mavlink::dialects::ardupilotmega as dialect;
pub use modes::{Firmware, FlightMode};
pub use scanner::{Frame, FrameScanner, ScanCounts, encode, encode_v1};
