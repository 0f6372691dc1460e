//! Flight modes as PX4 and ArduPilot spell them in `HEARTBEAT.custom_mode`.
//!
//! PX4 packs a main mode in bits 16–23 and a sub mode in bits 24–31
//! (`px4_custom_mode.h`): OFFBOARD is main mode 6; AUTO (4) has the sub modes READY 1,
//! TAKEOFF 2, LOITER 3 (the "Hold" mode), MISSION 4, RTL 5, LAND 6. ArduCopter's
//! `custom_mode` is the mode number itself: GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17.
//! `MAV_CMD_DO_SET_MODE` carries them as `param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`,
//! `param2` = main mode (PX4) or mode number (ArduPilot), `param3` = sub mode (PX4).

/// Which autopilot firmware a heartbeat comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Firmware {
    /// PX4 (`MAV_AUTOPILOT_PX4`).
    Px4,
    /// ArduPilot (`MAV_AUTOPILOT_ARDUPILOTMEGA`).
    ArduPilot,
    /// Anything else: modes are not decoded.
    Other,
}

/// The flight modes hexa cares about, whichever firmware flies them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FlightMode {
    /// External velocity setpoints are flown: PX4 OFFBOARD, ArduPilot GUIDED.
    Offboard,
    /// Position hold: PX4 AUTO.LOITER ("Hold"), ArduPilot LOITER or BRAKE.
    Hold,
    /// Taking off: PX4 AUTO.TAKEOFF (ArduPilot takes off in GUIDED).
    Takeoff,
    /// Landing: PX4 AUTO.LAND, ArduPilot LAND.
    Land,
    /// Returning: PX4 AUTO.RTL, ArduPilot RTL.
    ReturnToLaunch,
    /// Manual and assisted modes (PX4 MANUAL, ALTCTL, POSCTL, …; ArduPilot STABILIZE, …).
    Manual,
    /// Any other mode, by its raw `custom_mode`.
    Other(u32),
}

const PX4_MAIN_MANUAL: u8 = 1;
const PX4_MAIN_POSCTL: u8 = 3;
const PX4_MAIN_AUTO: u8 = 4;
const PX4_MAIN_OFFBOARD: u8 = 6;
const PX4_AUTO_TAKEOFF: u8 = 2;
const PX4_AUTO_LOITER: u8 = 3;
const PX4_AUTO_RTL: u8 = 5;
const PX4_AUTO_LAND: u8 = 6;

const COPTER_STABILIZE: u32 = 0;
const COPTER_GUIDED: u32 = 4;
const COPTER_LOITER: u32 = 5;
const COPTER_RTL: u32 = 6;
const COPTER_LAND: u32 = 9;
const COPTER_BRAKE: u32 = 17;

/// PX4's `custom_mode` of a main and sub mode.
pub const fn px4_custom_mode(main: u8, sub: u8) -> u32 {
    ((main as u32) << 16) | ((sub as u32) << 24)
}

/// PX4's (main, sub) of a `custom_mode`.
pub const fn px4_main_sub(custom_mode: u32) -> (u8, u8) {
    (
        ((custom_mode >> 16) & 0xff) as u8,
        (custom_mode >> 24) as u8,
    )
}

impl FlightMode {
    /// The mode a heartbeat's `custom_mode` names.
    pub fn decode(firmware: Firmware, custom_mode: u32) -> FlightMode {
        match firmware {
            Firmware::Px4 => match px4_main_sub(custom_mode) {
                (PX4_MAIN_OFFBOARD, _) => FlightMode::Offboard,
                (PX4_MAIN_AUTO, PX4_AUTO_LOITER) => FlightMode::Hold,
                (PX4_MAIN_AUTO, PX4_AUTO_TAKEOFF) => FlightMode::Takeoff,
                (PX4_MAIN_AUTO, PX4_AUTO_LAND) => FlightMode::Land,
                (PX4_MAIN_AUTO, PX4_AUTO_RTL) => FlightMode::ReturnToLaunch,
                (1..=3 | 5 | 7 | 8, _) => FlightMode::Manual,
                _ => FlightMode::Other(custom_mode),
            },
            Firmware::ArduPilot => match custom_mode {
                COPTER_GUIDED => FlightMode::Offboard,
                COPTER_LOITER | COPTER_BRAKE => FlightMode::Hold,
                COPTER_LAND => FlightMode::Land,
                COPTER_RTL => FlightMode::ReturnToLaunch,
                COPTER_STABILIZE | 1 | 2 => FlightMode::Manual,
                _ => FlightMode::Other(custom_mode),
            },
            Firmware::Other => FlightMode::Other(custom_mode),
        }
    }

    /// The heartbeat `custom_mode` of this mode on `firmware` (`None` where it has none).
    pub fn encode(self, firmware: Firmware) -> Option<u32> {
        match (firmware, self) {
            (Firmware::Px4, FlightMode::Offboard) => Some(px4_custom_mode(PX4_MAIN_OFFBOARD, 0)),
            (Firmware::Px4, FlightMode::Hold) => {
                Some(px4_custom_mode(PX4_MAIN_AUTO, PX4_AUTO_LOITER))
            }
            (Firmware::Px4, FlightMode::Takeoff) => {
                Some(px4_custom_mode(PX4_MAIN_AUTO, PX4_AUTO_TAKEOFF))
            }
            (Firmware::Px4, FlightMode::Land) => {
                Some(px4_custom_mode(PX4_MAIN_AUTO, PX4_AUTO_LAND))
            }
            (Firmware::Px4, FlightMode::ReturnToLaunch) => {
                Some(px4_custom_mode(PX4_MAIN_AUTO, PX4_AUTO_RTL))
            }
            (Firmware::Px4, FlightMode::Manual) => Some(px4_custom_mode(PX4_MAIN_POSCTL, 0)),
            (Firmware::ArduPilot, FlightMode::Offboard) => Some(COPTER_GUIDED),
            (Firmware::ArduPilot, FlightMode::Hold) => Some(COPTER_LOITER),
            (Firmware::ArduPilot, FlightMode::Takeoff) => Some(COPTER_GUIDED),
            (Firmware::ArduPilot, FlightMode::Land) => Some(COPTER_LAND),
            (Firmware::ArduPilot, FlightMode::ReturnToLaunch) => Some(COPTER_RTL),
            (Firmware::ArduPilot, FlightMode::Manual) => Some(COPTER_STABILIZE),
            (_, FlightMode::Other(m)) => Some(m),
            (Firmware::Other, _) => None,
        }
    }

    /// `MAV_CMD_DO_SET_MODE`'s `(param2, param3)` selecting this mode on `firmware`.
    pub fn set_mode_params(self, firmware: Firmware) -> Option<(f32, f32)> {
        let custom = self.encode(firmware)?;
        Some(match firmware {
            Firmware::Px4 => {
                let (main, sub) = px4_main_sub(custom);
                (f32::from(main), f32::from(sub))
            }
            _ => (custom as f32, 0.0),
        })
    }

    /// The mode `MAV_CMD_DO_SET_MODE`'s `(param2, param3)` select on `firmware`.
    pub fn from_set_mode_params(firmware: Firmware, param2: f32, param3: f32) -> FlightMode {
        let byte = |p: f32| {
            if p.is_finite() && (0.0..=255.0).contains(&p) {
                p.round() as u8
            } else {
                u8::MAX
            }
        };
        match firmware {
            Firmware::Px4 => {
                FlightMode::decode(firmware, px4_custom_mode(byte(param2), byte(param3)))
            }
            _ => FlightMode::decode(firmware, u32::from(byte(param2))),
        }
    }

    /// A short name for logs and health.
    pub fn name(self) -> &'static str {
        match self {
            FlightMode::Offboard => "offboard",
            FlightMode::Hold => "hold",
            FlightMode::Takeoff => "takeoff",
            FlightMode::Land => "land",
            FlightMode::ReturnToLaunch => "rtl",
            FlightMode::Manual => "manual",
            FlightMode::Other(_) => "other",
        }
    }
}

impl From<FlightMode> for hexa_msgs::VehicleMode {
    fn from(m: FlightMode) -> Self {
        use hexa_msgs::VehicleMode as V;
        match m {
            FlightMode::Offboard => V::Offboard,
            FlightMode::Hold => V::Hold,
            FlightMode::Takeoff => V::Takeoff,
            FlightMode::Land => V::Land,
            FlightMode::ReturnToLaunch => V::ReturnToLaunch,
            FlightMode::Manual => V::Manual,
            FlightMode::Other(_) => V::Other,
        }
    }
}

/// PX4's `custom_mode` for MANUAL (a disarmed vehicle's usual mode).
pub const PX4_MANUAL: u32 = px4_custom_mode(PX4_MAIN_MANUAL, 0);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_modes_round_trip_and_match_px4s_numbers() {
        // Offboard as PX4 reports it: main mode 6 in bits 16–23.
        assert_eq!(FlightMode::Offboard.encode(Firmware::Px4), Some(6 << 16));
        assert_eq!(
            FlightMode::Hold.encode(Firmware::Px4),
            Some((4 << 16) | (3 << 24))
        );
        for m in [
            FlightMode::Offboard,
            FlightMode::Hold,
            FlightMode::Takeoff,
            FlightMode::Land,
            FlightMode::ReturnToLaunch,
            FlightMode::Manual,
        ] {
            for fw in [Firmware::Px4, Firmware::ArduPilot] {
                let c = m.encode(fw).expect("has a mode");
                let back = FlightMode::decode(fw, c);
                if !(fw == Firmware::ArduPilot && m == FlightMode::Takeoff) {
                    assert_eq!(back, m, "{fw:?} {m:?}");
                }
                let (p2, p3) = m.set_mode_params(fw).expect("settable");
                assert_eq!(FlightMode::from_set_mode_params(fw, p2, p3), back);
            }
        }
        assert_eq!(
            FlightMode::decode(Firmware::ArduPilot, 4),
            FlightMode::Offboard
        );
        assert_eq!(
            FlightMode::from_set_mode_params(Firmware::Px4, f32::NAN, 0.0),
            FlightMode::Other(px4_custom_mode(255, 0))
        );
    }
}
