//! The simulated autopilot's logic, as PX4 behaves for offboard control — no I/O, no clock of
//! its own (every call is given the simulated time), so it is tested directly.
//!
//! * Disarmed at boot, in MANUAL; `MAV_CMD_COMPONENT_ARM_DISARM` arms or disarms.
//! * `MAV_CMD_DO_SET_MODE` to OFFBOARD is accepted only while setpoints stream: the newest
//!   younger than `COM_OF_LOSS_T`, the condition of PX4's `OffboardChecks` (one fresh setpoint
//!   is enough, which is why MAVSDK's `offboard.start()` may follow its first setpoint at
//!   once); to HOLD (AUTO.LOITER) always; other modes are denied.
//! * In OFFBOARD and armed, the newest body-velocity setpoint is flown, bounded by PX4's
//!   default limits (`MPC_XY_VEL_MAX` 12 m/s, `MPC_Z_VEL_MAX_UP` 3, `MPC_Z_VEL_MAX_DN` 1.5,
//!   `MPC_MAN_Y_MAX` 150 °/s). No setpoint for `COM_OF_LOSS_T` → HOLD at the position of that
//!   moment (PX4's `COM_OBL_RC_ACT` default).
//! * HOLD (and TAKEOFF, which climbs to its altitude and then holds) flies a position loop to
//!   its target; disarmed, the inputs are zero.
//! * Every `COMMAND_LONG` addressed to it is answered with a `COMMAND_ACK`;
//!   `MAV_CMD_SET_MESSAGE_INTERVAL` sets a telemetry rate. `MAV_CMD_REQUEST_MESSAGE` (and the
//!   older `MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`) queues the message for the vehicle to send
//!   and is accepted only for the messages the vehicle can send, denied otherwise — as PX4's
//!   `handle_request_message_command` answers.
//! * A `PING` request (target 0/0) is returned to its sender, as PX4 does.
//! * Home is where the vehicle is when the autopilot first sees it, and is set again on
//!   arming (PX4 sets home while disarmed once the position is valid, and on arming).
//! * Landed state as PX4's land detector reports it: landed while disarmed, in the air once
//!   armed (taking off in TAKEOFF).
//! * Setpoints that are not body velocities with the velocity-and-yaw-rate mask, or carry NaN,
//!   are refused and counted; so are frames addressed to another system.

use hexa_mavlink::dialect::{MavCmd, MavLandedState, MavMessage, MavResult};
use hexa_mavlink::frames::command_from_setpoint;
use hexa_mavlink::messages::{body_velocity_of, command_ack};
use hexa_mavlink::{Firmware, FlightMode, MavHeader};
use hexa_model::{Input, State, wrap_angle};
use std::collections::BTreeMap;

/// PX4's `COM_OF_LOSS_T` default \[s\].
pub const OFFBOARD_LOSS_S: f64 = 1.0;
/// `MPC_XY_VEL_MAX` \[m/s\].
const XY_VEL_MAX: f64 = 12.0;
/// `MPC_Z_VEL_MAX_UP` \[m/s\].
const Z_VEL_MAX_UP: f64 = 3.0;
/// `MPC_Z_VEL_MAX_DN` \[m/s\].
const Z_VEL_MAX_DN: f64 = 1.5;
/// `MPC_MAN_Y_MAX` \[rad/s\].
const YAW_RATE_MAX: f64 = 150.0 * std::f64::consts::PI / 180.0;
/// Position-hold gain \[1/s\] (velocity per metre of error) and heading gain.
const HOLD_GAIN: f64 = 1.0;
/// Hold's velocity bound \[m/s\].
const HOLD_VEL_MAX: f64 = 2.0;
/// Take-off is done within this distance of its altitude \[m\].
const TAKEOFF_DONE_M: f64 = 0.1;
/// `AUTOPILOT_VERSION`'s message id, what `MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES` asks for.
pub const ID_AUTOPILOT_VERSION: u32 = 148;

/// What the autopilot has counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AutopilotCounts {
    /// Setpoints accepted (flown when in offboard and armed).
    pub setpoints: u64,
    /// Setpoints refused (frame, mask, NaN).
    pub setpoints_refused: u64,
    /// Frames addressed to another system.
    pub other_target: u64,
    /// Commands answered.
    pub commands: u64,
    /// Offboard losses (→ hold).
    pub offboard_losses: u64,
}

/// The autopilot.
pub struct Autopilot {
    system_id: u8,
    component_id: u8,
    armed: bool,
    mode: FlightMode,
    loss_s: f64,
    /// The newest accepted setpoint as hexa's input, and its arrival.
    setpoint: Option<(f64, Input)>,
    /// Where HOLD (or TAKEOFF) flies to: `[x, y, z, ψ]`.
    target: [f64; 4],
    /// Telemetry intervals set by `MAV_CMD_SET_MESSAGE_INTERVAL` \[s\] (negative: off).
    intervals: BTreeMap<u32, f64>,
    /// The `time_boot_ms` echoed by the newest setpoint.
    echoed_ms: Option<u32>,
    /// The message ids the vehicle can send when asked (`MAV_CMD_REQUEST_MESSAGE`).
    requestable: Vec<u32>,
    /// Messages asked for and not yet sent, in order.
    requested: Vec<u32>,
    /// Home: when it was set \[s\] and where, `[x, y, z, ψ]`.
    home: Option<(f64, [f64; 4])>,
    counts: AutopilotCounts,
}

impl Autopilot {
    /// A disarmed autopilot in MANUAL with ids `(system, component)`.
    pub fn new(system_id: u8, component_id: u8, offboard_loss_s: f64) -> Self {
        Self {
            system_id,
            component_id,
            armed: false,
            mode: FlightMode::Manual,
            loss_s: offboard_loss_s,
            setpoint: None,
            target: [0.0; 4],
            intervals: BTreeMap::new(),
            echoed_ms: None,
            requestable: Vec::new(),
            requested: Vec::new(),
            home: None,
            counts: AutopilotCounts::default(),
        }
    }

    /// The same autopilot, accepting `MAV_CMD_REQUEST_MESSAGE` for these message ids (the ones
    /// its vehicle can send); any other id is denied.
    pub fn answering_requests_for(mut self, ids: &[u32]) -> Self {
        self.requestable = ids.to_vec();
        self
    }

    /// The messages asked for since the last call, in order, for the vehicle to send.
    pub fn take_requested(&mut self) -> Vec<u32> {
        std::mem::take(&mut self.requested)
    }

    /// Home, once known: when it was set \[s\] and where, `[x, y, z, ψ]` in hexa's frame.
    pub fn home(&self) -> Option<(f64, [f64; 4])> {
        self.home
    }

    /// The landed state as PX4's land detector reports it: landed while disarmed (PX4
    /// considers a disarmed vehicle landed), taking off in TAKEOFF, in the air otherwise.
    pub fn landed_state(&self) -> MavLandedState {
        match (self.armed, self.mode) {
            (false, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            (true, FlightMode::Takeoff) => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            (true, _) => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        }
    }

    /// Home is set where the vehicle is first seen.
    fn see(&mut self, t: f64, x: &State) {
        if self.home.is_none() {
            self.set_home(t, x);
        }
    }

    fn set_home(&mut self, t: f64, x: &State) {
        self.home = Some((t, [x[0], x[1], x[2], x[3]]));
    }

    /// Armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// The counts.
    pub fn counts(&self) -> AutopilotCounts {
        self.counts
    }

    /// The interval a message id was set to, if it was.
    pub fn interval_s(&self, id: u32) -> Option<f64> {
        self.intervals.get(&id).copied()
    }

    /// The `time_boot_ms` the newest setpoint answered, once (for the loop latency).
    pub fn take_echo(&mut self) -> Option<u32> {
        self.echoed_ms.take()
    }

    /// PX4's `OffboardChecks`: offboard is available while the newest setpoint is younger
    /// than `COM_OF_LOSS_T`.
    fn streaming(&self, t: f64) -> bool {
        self.setpoint
            .is_some_and(|(at, _)| t - at <= self.loss_s + 1e-9)
    }

    fn hold_here(&mut self, x: &State) {
        self.target = [x[0], x[1], x[2], x[3]];
    }

    /// Handles one frame at simulated time `t` with the vehicle at `x`; returns the replies.
    // PING is marked deprecated by MAVLink (superseded by TIMESYNC); PX4 and MAVSDK still use it.
    #[allow(deprecated)]
    pub fn handle(
        &mut self,
        t: f64,
        x: &State,
        header: &MavHeader,
        msg: &MavMessage,
    ) -> Vec<MavMessage> {
        self.see(t, x);
        let to = (header.system_id.min(255) as u8, header.component_id);
        let ours =
            |sys: u8, comp: u8| sys == self.system_id && (comp == 0 || comp == self.component_id);
        match msg {
            // A ping request goes back to whoever sent it; a reply to someone's ping is not ours.
            MavMessage::PING(p) if p.target_system == 0 && p.target_component == 0 => {
                vec![MavMessage::PING(hexa_mavlink::dialect::PING_DATA {
                    time_usec: p.time_usec,
                    seq: p.seq,
                    target_system: to.0,
                    target_component: to.1,
                })]
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                if !ours(sp.target_system, sp.target_component) {
                    self.counts.other_target += 1;
                    return Vec::new();
                }
                match body_velocity_of(sp) {
                    Ok(v) => {
                        self.counts.setpoints += 1;
                        self.setpoint = Some((t, Input::from(command_from_setpoint(&v))));
                        self.echoed_ms = Some(sp.time_boot_ms);
                    }
                    Err(_) => self.counts.setpoints_refused += 1,
                }
                Vec::new()
            }
            MavMessage::COMMAND_LONG(c) => {
                if !ours(c.target_system, c.target_component) {
                    self.counts.other_target += 1;
                    return Vec::new();
                }
                self.counts.commands += 1;
                let result =
                    self.command(t, x, c.command, [c.param1, c.param2, c.param3, c.param7]);
                vec![command_ack(to, c.command, result)]
            }
            _ => Vec::new(),
        }
    }

    // MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES is superseded, but MAVSDK falls back to it.
    #[allow(deprecated)]
    fn command(&mut self, t: f64, x: &State, cmd: MavCmd, p: [f32; 4]) -> MavResult {
        match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if p[0] == 1.0 {
                    if !self.armed {
                        self.armed = true;
                        self.hold_here(x);
                        self.set_home(t, x);
                        if self.mode == FlightMode::Manual {
                            self.mode = FlightMode::Hold;
                        }
                    }
                    MavResult::MAV_RESULT_ACCEPTED
                } else if p[0] == 0.0 {
                    self.armed = false;
                    self.mode = FlightMode::Manual;
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                match FlightMode::from_set_mode_params(Firmware::Px4, p[1], p[2]) {
                    FlightMode::Offboard if self.streaming(t) => {
                        self.mode = FlightMode::Offboard;
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    FlightMode::Offboard => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                    FlightMode::Hold => {
                        self.mode = FlightMode::Hold;
                        self.hold_here(x);
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    FlightMode::Manual => {
                        self.mode = FlightMode::Manual;
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    _ => MavResult::MAV_RESULT_DENIED,
                }
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if !self.armed {
                    return MavResult::MAV_RESULT_DENIED;
                }
                let alt = if p[3].is_finite() {
                    f64::from(p[3])
                } else {
                    2.5
                };
                self.target = [x[0], x[1], x[2] + alt, x[3]];
                self.mode = FlightMode::Takeoff;
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let (id, us) = (p[0], p[1]);
                if !(id.is_finite() && id >= 0.0 && us.is_finite()) {
                    return MavResult::MAV_RESULT_DENIED;
                }
                // 0 asks for the default rate; −1 disables the message.
                let s = if us < 0.0 { -1.0 } else { f64::from(us) * 1e-6 };
                if us == 0.0 {
                    self.intervals.remove(&(id as u32));
                } else {
                    self.intervals.insert(id as u32, s);
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0];
                if id.is_finite() && id >= 0.0 {
                    self.request(id.round() as u32)
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            // Superseded by MAV_CMD_REQUEST_MESSAGE, still answered by PX4 with AUTOPILOT_VERSION.
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => self.request(ID_AUTOPILOT_VERSION),
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// Queues message `id` if the vehicle can send it: accepted, else denied (PX4 denies what it
    /// cannot send).
    fn request(&mut self, id: u32) -> MavResult {
        if self.requestable.contains(&id) {
            self.requested.push(id);
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            MavResult::MAV_RESULT_DENIED
        }
    }

    /// The input to fly at time `t` from state `x` (and the offboard-loss failsafe's check).
    pub fn input(&mut self, t: f64, x: &State) -> Input {
        self.see(t, x);
        if !self.armed {
            return Input::zeros();
        }
        if self.mode == FlightMode::Offboard {
            match self.setpoint {
                Some((at, u)) if t - at <= self.loss_s + 1e-9 => return bounded(&u),
                _ => {
                    self.counts.offboard_losses += 1;
                    self.mode = FlightMode::Hold;
                    self.hold_here(x);
                }
            }
        }
        if self.mode == FlightMode::Takeoff && (x[2] - self.target[2]).abs() < TAKEOFF_DONE_M {
            self.mode = FlightMode::Hold;
        }
        if matches!(self.mode, FlightMode::Hold | FlightMode::Takeoff) {
            return self.position_loop(x);
        }
        Input::zeros()
    }

    /// Body velocities towards the target: a proportional loop in the inertial frame,
    /// rotated into the heading frame and bounded.
    fn position_loop(&self, x: &State) -> Input {
        let (s, c) = x[3].sin_cos();
        let e = [
            self.target[0] - x[0],
            self.target[1] - x[1],
            self.target[2] - x[2],
        ];
        let mut v = [HOLD_GAIN * e[0], HOLD_GAIN * e[1], HOLD_GAIN * e[2]];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > HOLD_VEL_MAX {
            v.iter_mut().for_each(|a| *a *= HOLD_VEL_MAX / n);
        }
        let yaw_rate = HOLD_GAIN * wrap_angle(self.target[3] - x[3]);
        bounded(&Input::new(
            c * v[0] + s * v[1],
            -s * v[0] + c * v[1],
            v[2],
            yaw_rate,
        ))
    }
}

/// PX4's velocity and yaw-rate limits.
fn bounded(u: &Input) -> Input {
    let xy = (u[0] * u[0] + u[1] * u[1]).sqrt();
    let k = if xy > XY_VEL_MAX {
        XY_VEL_MAX / xy
    } else {
        1.0
    };
    Input::new(
        u[0] * k,
        u[1] * k,
        u[2].clamp(-Z_VEL_MAX_DN, Z_VEL_MAX_UP),
        u[3].clamp(-YAW_RATE_MAX, YAW_RATE_MAX),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_mavlink::frames::FrdVelocity;
    use hexa_mavlink::messages::{arm, body_velocity_setpoint, set_mode};
    use nalgebra::Vector3;

    const GCS: MavHeader = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };

    fn ack(replies: &[MavMessage]) -> MavResult {
        match replies {
            [MavMessage::COMMAND_ACK(a)] => a.result,
            other => panic!("expected one ack, got {other:?}"),
        }
    }

    fn setpoint(vx: f64) -> MavMessage {
        body_velocity_setpoint(
            (1, 1),
            Firmware::Px4,
            0,
            &FrdVelocity {
                velocity: Vector3::new(vx, 0.0, 0.0),
                yaw_rate: 0.0,
            },
        )
    }

    #[test]
    fn offboard_needs_a_setpoint_stream_and_falls_back_to_hold_after_the_loss_time() {
        let mut ap = Autopilot::new(1, 1, OFFBOARD_LOSS_S);
        let x = State::zeros();
        let offboard = set_mode((1, 1), Firmware::Px4, FlightMode::Offboard).expect("px4");
        assert_eq!(
            ack(&ap.handle(0.0, &x, &GCS, &arm((1, 1), true))),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            ack(&ap.handle(0.0, &x, &GCS, &offboard)),
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        );
        for k in 0..5 {
            ap.handle(0.1 * k as f64, &x, &GCS, &setpoint(1.0));
        }
        assert_eq!(
            ack(&ap.handle(0.45, &x, &GCS, &offboard)),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(ap.input(0.5, &x)[0], 1.0);
        // The setpoint goes stale: hold after COM_OF_LOSS_T, at the position of that moment.
        assert_eq!(ap.input(0.4 + OFFBOARD_LOSS_S - 0.01, &x)[0], 1.0);
        let here = State::from_column_slice(&[3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let u = ap.input(0.4 + OFFBOARD_LOSS_S + 0.01, &here);
        assert_eq!(ap.mode(), FlightMode::Hold);
        assert_eq!(u, Input::zeros(), "holds where it is");
        assert_eq!(ap.counts().offboard_losses, 1);
        // Pushed off its hold point, it flies back.
        let pushed = State::from_column_slice(&[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(ap.input(2.0, &pushed)[0] > 0.0);
    }

    #[test]
    fn disarmed_it_flies_nothing_and_bad_setpoints_are_refused() {
        let mut ap = Autopilot::new(1, 1, OFFBOARD_LOSS_S);
        let x = State::zeros();
        ap.handle(0.0, &x, &GCS, &setpoint(1.0));
        assert_eq!(ap.input(0.0, &x), Input::zeros());
        ap.handle(0.0, &x, &GCS, &setpoint(f64::NAN));
        assert_eq!(ap.counts().setpoints_refused, 1);
        // Addressed to system 2.
        let other = body_velocity_setpoint(
            (2, 1),
            Firmware::Px4,
            0,
            &FrdVelocity {
                velocity: Vector3::zeros(),
                yaw_rate: 0.0,
            },
        );
        ap.handle(0.0, &x, &GCS, &other);
        assert_eq!(ap.counts().other_target, 1);
    }

    fn request_message(id: f32) -> MavMessage {
        hexa_mavlink::messages::command_long(
            (1, 1),
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [
                id,
                f32::NAN,
                f32::NAN,
                f32::NAN,
                f32::NAN,
                f32::NAN,
                f32::NAN,
            ],
        )
    }

    #[test]
    #[allow(deprecated)]
    fn requested_messages_are_queued_only_when_the_vehicle_can_send_them() {
        let mut ap = Autopilot::new(1, 1, OFFBOARD_LOSS_S).answering_requests_for(&[148, 242]);
        let x = State::zeros();
        assert_eq!(
            ack(&ap.handle(0.0, &x, &GCS, &request_message(148.0))),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            ack(&ap.handle(0.0, &x, &GCS, &request_message(242.0))),
            MavResult::MAV_RESULT_ACCEPTED
        );
        // Nothing to send it with: denied, as PX4 denies a message it has no stream for.
        assert_eq!(
            ack(&ap.handle(0.0, &x, &GCS, &request_message(9999.0))),
            MavResult::MAV_RESULT_DENIED
        );
        let capabilities = hexa_mavlink::messages::command_long(
            (1, 1),
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        assert_eq!(
            ack(&ap.handle(0.0, &x, &GCS, &capabilities)),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(ap.take_requested(), vec![148, 242, 148]);
        assert!(ap.take_requested().is_empty());
        // Without a vehicle that sends anything on request, every request is denied.
        let mut bare = Autopilot::new(1, 1, OFFBOARD_LOSS_S);
        assert_eq!(
            ack(&bare.handle(0.0, &x, &GCS, &request_message(148.0))),
            MavResult::MAV_RESULT_DENIED
        );
    }

    #[test]
    #[allow(deprecated)]
    fn pings_come_back_to_their_sender_and_home_is_set_at_first_sight_and_on_arming() {
        let mut ap = Autopilot::new(1, 1, OFFBOARD_LOSS_S);
        let x = State::from_column_slice(&[1.0, 2.0, 3.0, 0.5, 0.0, 0.0, 0.0, 0.0]);
        let ping = MavMessage::PING(hexa_mavlink::dialect::PING_DATA {
            time_usec: 42,
            seq: 7,
            target_system: 0,
            target_component: 0,
        });
        match ap.handle(0.5, &x, &GCS, &ping).as_slice() {
            [MavMessage::PING(p)] => {
                assert_eq!((p.time_usec, p.seq), (42, 7));
                assert_eq!((p.target_system, p.target_component), (255, 190));
            }
            other => panic!("expected the ping back, got {other:?}"),
        }
        assert_eq!(ap.home(), Some((0.5, [1.0, 2.0, 3.0, 0.5])));
        assert_eq!(
            ap.landed_state(),
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        );
        let moved = State::from_column_slice(&[4.0, 5.0, 6.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        ap.input(1.0, &moved);
        assert_eq!(ap.home(), Some((0.5, [1.0, 2.0, 3.0, 0.5])), "set once");
        ap.handle(2.0, &moved, &GCS, &arm((1, 1), true));
        assert_eq!(
            ap.home(),
            Some((2.0, [4.0, 5.0, 6.0, 1.0])),
            "set on arming"
        );
        assert_eq!(ap.landed_state(), MavLandedState::MAV_LANDED_STATE_IN_AIR);
    }

    #[test]
    fn setpoints_are_bounded_by_px4s_limits() {
        let u = bounded(&Input::new(100.0, 0.0, -10.0, 10.0));
        assert_eq!(u[0], XY_VEL_MAX);
        assert_eq!(u[2], -Z_VEL_MAX_DN);
        assert_eq!(u[3], YAW_RATE_MAX);
    }
}
