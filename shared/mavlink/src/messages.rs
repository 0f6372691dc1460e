//! The messages hexa sends and the checks on the ones it accepts, written once for the link
//! and the simulated autopilot.

use crate::dialect::{
    COMMAND_ACK_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavFrame,
    MavMessage, MavModeFlag, MavResult, MavState, MavType, PositionTargetTypemask,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use crate::frames::FrdVelocity;
use crate::modes::{Firmware, FlightMode};
use nalgebra::Vector3;

/// The type mask of a velocity-and-yaw-rate setpoint: position, acceleration and yaw ignored
/// (`0x05C7` = 1479, as MAVSDK's `set_velocity_body` sends it).
pub fn velocity_yaw_rate_mask() -> PositionTargetTypemask {
    PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE
}

/// The frame body velocities are sent in: `MAV_FRAME_BODY_NED` for PX4 (velocity in the
/// heading frame, its offboard API's body frame), `MAV_FRAME_BODY_OFFSET_NED` for ArduPilot
/// (what its GUIDED-mode documentation gives for velocities relative to the heading).
///
/// MAVLink marks both deprecated in favour of `MAV_FRAME_BODY_FRD`, but PX4's and ArduPilot's
/// setpoint handlers and MAVSDK still use these two.
#[allow(deprecated)]
pub fn body_frame_for(firmware: Firmware) -> MavFrame {
    match firmware {
        Firmware::ArduPilot => MavFrame::MAV_FRAME_BODY_OFFSET_NED,
        _ => MavFrame::MAV_FRAME_BODY_NED,
    }
}

/// A body velocity setpoint for `target`, stamped with the autopilot time it answers.
pub fn body_velocity_setpoint(
    target: (u8, u8),
    firmware: Firmware,
    time_boot_ms: u32,
    sp: &FrdVelocity,
) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        vx: sp.velocity.x as f32,
        vy: sp.velocity.y as f32,
        vz: sp.velocity.z as f32,
        yaw_rate: sp.yaw_rate as f32,
        type_mask: velocity_yaw_rate_mask(),
        target_system: target.0,
        target_component: target.1,
        coordinate_frame: body_frame_for(firmware),
        ..Default::default()
    })
}

/// Why a setpoint was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SetpointRefused {
    /// Not a body velocity frame.
    #[error("frame is not MAV_FRAME_BODY_NED or MAV_FRAME_BODY_OFFSET_NED")]
    Frame,
    /// The type mask asks for more or less than velocity and yaw rate.
    #[error("type mask is not velocity and yaw rate only")]
    TypeMask,
    /// A velocity or the yaw rate is NaN or infinite.
    #[error("a velocity or the yaw rate is not finite")]
    NotFinite,
}

/// The body velocity of a setpoint, if it is one this implementation flies.
#[allow(deprecated)]
pub fn body_velocity_of(
    sp: &SET_POSITION_TARGET_LOCAL_NED_DATA,
) -> Result<FrdVelocity, SetpointRefused> {
    if !matches!(
        sp.coordinate_frame,
        MavFrame::MAV_FRAME_BODY_NED | MavFrame::MAV_FRAME_BODY_OFFSET_NED
    ) {
        return Err(SetpointRefused::Frame);
    }
    if sp.type_mask != velocity_yaw_rate_mask() {
        return Err(SetpointRefused::TypeMask);
    }
    let v = [sp.vx, sp.vy, sp.vz, sp.yaw_rate];
    if !v.iter().all(|x| x.is_finite()) {
        return Err(SetpointRefused::NotFinite);
    }
    Ok(FrdVelocity {
        velocity: Vector3::new(f64::from(sp.vx), f64::from(sp.vy), f64::from(sp.vz)),
        yaw_rate: f64::from(sp.yaw_rate),
    })
}

/// An onboard computer's heartbeat (`MAV_TYPE_ONBOARD_CONTROLLER`, no autopilot).
pub fn companion_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// The firmware a heartbeat names.
pub fn firmware_of(hb: &HEARTBEAT_DATA) -> Firmware {
    match hb.autopilot {
        MavAutopilot::MAV_AUTOPILOT_PX4 => Firmware::Px4,
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Firmware::ArduPilot,
        _ => Firmware::Other,
    }
}

/// True for an autopilot's heartbeat (not a GCS's, a camera's or a companion's).
pub fn is_autopilot(hb: &HEARTBEAT_DATA) -> bool {
    !matches!(
        hb.autopilot,
        MavAutopilot::MAV_AUTOPILOT_INVALID | MavAutopilot::MAV_AUTOPILOT_GENERIC_MISSION_FULL
    ) && !matches!(
        hb.mavtype,
        MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
    )
}

/// Armed, by a heartbeat's base mode.
pub fn is_armed(hb: &HEARTBEAT_DATA) -> bool {
    hb.base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
}

/// A `COMMAND_LONG` with seven parameters.
pub fn command_long(target: (u8, u8), command: MavCmd, params: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        param5: params[4],
        param6: params[5],
        param7: params[6],
        command,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    })
}

/// `MAV_CMD_COMPONENT_ARM_DISARM`.
pub fn arm(target: (u8, u8), armed: bool) -> MavMessage {
    let a = if armed { 1.0 } else { 0.0 };
    command_long(
        target,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [a, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// `MAV_CMD_DO_SET_MODE` selecting `mode` on `firmware` (`None`: the firmware has no such mode).
pub fn set_mode(target: (u8, u8), firmware: Firmware, mode: FlightMode) -> Option<MavMessage> {
    let (p2, p3) = mode.set_mode_params(firmware)?;
    let custom = f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits());
    Some(command_long(
        target,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [custom, p2, p3, 0.0, 0.0, 0.0, 0.0],
    ))
}

/// `MAV_CMD_NAV_TAKEOFF` to `altitude_m` above the take-off point (param 7; PX4 reads it as
/// AMSL when a global position exists, which the simulated autopilot does not have).
pub fn takeoff(target: (u8, u8), altitude_m: f32) -> MavMessage {
    command_long(
        target,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, altitude_m],
    )
}

/// `MAV_CMD_SET_MESSAGE_INTERVAL` for message `id` every `interval_us` (−1 disables it).
pub fn set_message_interval(target: (u8, u8), id: u32, interval_us: f32) -> MavMessage {
    command_long(
        target,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// A `COMMAND_ACK` answering `command` from `to`.
pub fn command_ack(to: (u8, u8), command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        target_system: to.0,
        target_component: to.1,
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_velocity_mask_is_mavsdks() {
        assert_eq!(velocity_yaw_rate_mask().bits(), 0x05C7);
    }

    #[test]
    #[allow(deprecated)]
    fn setpoints_round_trip_and_nan_is_refused() {
        let sp = FrdVelocity {
            velocity: Vector3::new(1.0, -0.5, 0.25),
            yaw_rate: 0.125,
        };
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) =
            body_velocity_setpoint((1, 1), Firmware::Px4, 5, &sp)
        else {
            panic!("a setpoint")
        };
        assert_eq!(body_velocity_of(&d), Ok(sp));
        let mut nan = d.clone();
        nan.vy = f32::NAN;
        assert_eq!(body_velocity_of(&nan), Err(SetpointRefused::NotFinite));
        let mut local = d.clone();
        local.coordinate_frame = MavFrame::MAV_FRAME_LOCAL_NED;
        assert_eq!(body_velocity_of(&local), Err(SetpointRefused::Frame));
        let mut pos = d;
        pos.type_mask = PositionTargetTypemask::empty();
        assert_eq!(body_velocity_of(&pos), Err(SetpointRefused::TypeMask));
    }
}
