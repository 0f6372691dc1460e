//! hexa's `state` from an autopilot's telemetry: `LOCAL_POSITION_NED` (position and velocity)
//! joined with the newest `ATTITUDE` (yaw and yaw rate), or `ODOMETRY` alone; stamped with the
//! autopilot's `time_boot_ms` less an origin.

use hexa_mavlink::dialect::{ATTITUDE_DATA, LOCAL_POSITION_NED_DATA, MavFrame, ODOMETRY_DATA};
use hexa_mavlink::frames::{NedState, heading_frd_to_ned, hexa_state};
use nalgebra::Vector3;

/// Where the state's time starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TimeOrigin {
    /// The autopilot's boot (`time_boot_ms` as it is): a simulated autopilot that boots when
    /// the scenario starts.
    Boot,
    /// The first state the link publishes (a real vehicle, booted long before the flight).
    FirstState,
}

/// An assembled state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assembled {
    /// Time \[s\] from the origin.
    pub stamp_s: f64,
    /// The autopilot's time of the measurement \[ms since boot\].
    pub time_boot_ms: u32,
    /// hexa's state.
    pub x: [f64; 8],
}

/// Joins the telemetry into states.
pub struct StateAssembly {
    origin: TimeOrigin,
    origin_ms: Option<u32>,
    attitude: Option<ATTITUDE_DATA>,
    /// An attitude older (or newer) than this from the position is not joined to it \[ms\].
    max_skew_ms: u32,
}

impl StateAssembly {
    /// An assembly joining attitudes at most `max_skew_ms` from their position.
    pub fn new(origin: TimeOrigin, max_skew_ms: u32) -> Self {
        Self {
            origin,
            origin_ms: None,
            attitude: None,
            max_skew_ms,
        }
    }

    fn stamp(&mut self, ms: u32) -> f64 {
        let origin = match self.origin {
            TimeOrigin::Boot => 0,
            TimeOrigin::FirstState => *self.origin_ms.get_or_insert(ms),
        };
        f64::from(ms.wrapping_sub(origin)) * 1e-3
    }

    /// Keeps the newest attitude.
    pub fn attitude(&mut self, a: &ATTITUDE_DATA) {
        self.attitude = Some(a.clone());
    }

    /// A state from a position joined with the newest attitude, if there is one close enough
    /// in time and every value is finite.
    pub fn position(&mut self, p: &LOCAL_POSITION_NED_DATA) -> Option<Assembled> {
        let a = self.attitude.as_ref()?;
        if p.time_boot_ms.abs_diff(a.time_boot_ms) > self.max_skew_ms {
            return None;
        }
        let s = NedState {
            position: Vector3::new(p.x.into(), p.y.into(), p.z.into()),
            velocity: Vector3::new(p.vx.into(), p.vy.into(), p.vz.into()),
            yaw: a.yaw.into(),
            yaw_rate: a.yawspeed.into(),
        };
        self.finish(p.time_boot_ms, &s)
    }

    /// A state from `ODOMETRY` in `MAV_FRAME_LOCAL_NED` with its velocity in the body frame
    /// (`MAV_FRAME_BODY_FRD`) or in `MAV_FRAME_LOCAL_NED`.
    pub fn odometry(&mut self, o: &ODOMETRY_DATA) -> Option<Assembled> {
        if o.frame_id != MavFrame::MAV_FRAME_LOCAL_NED {
            return None;
        }
        let [w, x, y, z] = o.q.map(f64::from);
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        let v = Vector3::new(o.vx.into(), o.vy.into(), o.vz.into());
        let velocity = match o.child_frame_id {
            MavFrame::MAV_FRAME_BODY_FRD => heading_frd_to_ned(v, yaw),
            MavFrame::MAV_FRAME_LOCAL_NED => v,
            _ => return None,
        };
        let s = NedState {
            position: Vector3::new(o.x.into(), o.y.into(), o.z.into()),
            velocity,
            yaw,
            yaw_rate: o.yawspeed.into(),
        };
        self.finish((o.time_usec / 1000) as u32, &s)
    }

    fn finish(&mut self, ms: u32, s: &NedState) -> Option<Assembled> {
        let x = hexa_state(s);
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Assembled {
            stamp_s: self.stamp(ms),
            time_boot_ms: ms,
            x,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_position_joins_the_attitude_of_its_time_and_not_a_stale_one() {
        let mut s = StateAssembly::new(TimeOrigin::FirstState, 50);
        let p = LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1000,
            x: 1.0,
            y: 2.0,
            z: -3.0,
            vx: 1.0,
            ..Default::default()
        };
        assert!(s.position(&p).is_none(), "no attitude yet");
        s.attitude(&ATTITUDE_DATA {
            time_boot_ms: 990,
            yaw: 0.0,
            ..Default::default()
        });
        let a = s.position(&p).expect("joined");
        // North at 1 m/s, facing north: hexa (x east, y north, z up) = (2, 1, 3), ψ = π/2,
        // forward 1 m/s.
        assert_eq!(a.stamp_s, 0.0);
        assert!((a.x[0] - 2.0).abs() < 1e-9 && (a.x[1] - 1.0).abs() < 1e-9);
        assert!((a.x[2] - 3.0).abs() < 1e-9);
        assert!((a.x[3] - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((a.x[4] - 1.0).abs() < 1e-6);
        let later = LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1100,
            ..p
        };
        assert!(s.position(&later).is_none(), "attitude 110 ms old");
        let nan = LOCAL_POSITION_NED_DATA { x: f32::NAN, ..p };
        assert!(s.position(&nan).is_none());
    }

    #[test]
    fn odometry_in_the_body_frame_gives_the_same_state() {
        let mut s = StateAssembly::new(TimeOrigin::Boot, 50);
        // Facing east (yaw π/2 about down), 1 m/s forward in FRD.
        let h = std::f32::consts::FRAC_PI_4;
        let o = ODOMETRY_DATA {
            time_usec: 2_000_000,
            q: [h.cos(), 0.0, 0.0, h.sin()],
            vx: 1.0,
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            ..Default::default()
        };
        let a = s.odometry(&o).expect("odometry");
        assert_eq!(a.stamp_s, 2.0);
        assert!(a.x[3].abs() < 1e-6, "facing east is ψ = 0");
        assert!((a.x[4] - 1.0).abs() < 1e-6);
    }
}
