//! hexa's frames ↔ MAVLink's.
//!
//! | | hexa | MAVLink |
//! |---|---|---|
//! | inertial | `x` east, `y` north, `z` up (ENU, REP-103) | local NED: `x` north, `y` east, `z` down |
//! | yaw | `ψ` from east, counter-clockwise | from north, clockwise: `ψ_NED = π/2 − ψ` |
//! | body | forward, left, up (FLU) | forward, right, down (FRD) |
//! | yaw rate | `ω` about up | about down: `ω_FRD = −ω` |
//!
//! hexa's model is four-degree-of-freedom (pose `[x, y, z, ψ]`, velocities in the heading
//! frame), so the body frame here is the heading frame: yawed, not rolled or pitched — as
//! MAVLink's `MAV_FRAME_BODY_NED` is for PX4's and ArduPilot's velocity setpoints. The
//! mapping is an involution on positions (`NED → ENU` is the same swap and sign), and every
//! function here has its inverse, tested both ways.

pub use nalgebra::Vector3;
use nalgebra::Vector4;
use std::f64::consts::FRAC_PI_2;

/// Wraps an angle into `(−π, π]`.
pub fn wrap(a: f64) -> f64 {
    let r = a.rem_euclid(std::f64::consts::TAU);
    if r > std::f64::consts::PI {
        r - std::f64::consts::TAU
    } else {
        r
    }
}

/// ENU position (or any inertial vector) → NED.
pub fn enu_to_ned(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// NED position (or any inertial vector) → ENU.
pub fn ned_to_enu(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// hexa yaw (from east, counter-clockwise) → MAVLink yaw (from north, clockwise), wrapped.
pub fn yaw_enu_to_ned(psi: f64) -> f64 {
    wrap(FRAC_PI_2 - psi)
}

/// MAVLink yaw → hexa yaw, wrapped.
pub fn yaw_ned_to_enu(yaw: f64) -> f64 {
    wrap(FRAC_PI_2 - yaw)
}

/// FLU body vector → FRD.
pub fn flu_to_frd(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// FRD body vector → FLU.
pub fn frd_to_flu(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// A NED velocity → the FRD heading frame of a vehicle at MAVLink yaw `yaw`.
pub fn ned_to_heading_frd(v: Vector3<f64>, yaw: f64) -> Vector3<f64> {
    let (s, c) = yaw.sin_cos();
    Vector3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z)
}

/// An FRD heading-frame velocity of a vehicle at MAVLink yaw `yaw` → NED.
pub fn heading_frd_to_ned(v: Vector3<f64>, yaw: f64) -> Vector3<f64> {
    let (s, c) = yaw.sin_cos();
    Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

/// What an autopilot reports, in its frames: local NED position and velocity, yaw and yaw rate
/// about down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NedState {
    /// Position, local NED \[m\].
    pub position: Vector3<f64>,
    /// Velocity, local NED \[m/s\].
    pub velocity: Vector3<f64>,
    /// Yaw from north, clockwise \[rad\].
    pub yaw: f64,
    /// Yaw rate about down \[rad/s\].
    pub yaw_rate: f64,
}

/// hexa's state `x = [x, y, z, ψ, μ_l, μ_m, μ_n, ω]` from what an autopilot reports.
pub fn hexa_state(s: &NedState) -> [f64; 8] {
    let p = ned_to_enu(s.position);
    let body = frd_to_flu(ned_to_heading_frd(s.velocity, s.yaw));
    [
        p.x,
        p.y,
        p.z,
        yaw_ned_to_enu(s.yaw),
        body.x,
        body.y,
        body.z,
        -s.yaw_rate,
    ]
}

/// What an autopilot would report for hexa's state `x`.
pub fn ned_state(x: &[f64; 8]) -> NedState {
    let yaw = yaw_enu_to_ned(x[3]);
    let velocity = heading_frd_to_ned(flu_to_frd(Vector3::new(x[4], x[5], x[6])), yaw);
    NedState {
        position: enu_to_ned(Vector3::new(x[0], x[1], x[2])),
        velocity,
        yaw,
        yaw_rate: -x[7],
    }
}

/// A body-frame velocity setpoint as MAVLink carries it (`MAV_FRAME_BODY_NED`): forward,
/// right, down \[m/s\] and yaw rate about down \[rad/s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrdVelocity {
    /// Forward, right, down \[m/s\].
    pub velocity: Vector3<f64>,
    /// Yaw rate about down \[rad/s\].
    pub yaw_rate: f64,
}

/// hexa's command `u = [μ_l, μ_m, μ_n, ω]` (FLU, about up) → MAVLink's body velocity setpoint.
pub fn setpoint_from_command(u: &[f64; 4]) -> FrdVelocity {
    FrdVelocity {
        velocity: flu_to_frd(Vector3::new(u[0], u[1], u[2])),
        yaw_rate: -u[3],
    }
}

/// MAVLink's body velocity setpoint → hexa's command `u`.
pub fn command_from_setpoint(sp: &FrdVelocity) -> [f64; 4] {
    let v = frd_to_flu(sp.velocity);
    Vector4::new(v.x, v.y, v.z, -sp.yaw_rate).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-12;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < EPS)
    }

    /// A vehicle facing north (hexa ψ = π/2) flying forward climbs no altitude and moves north:
    /// NED vx > 0; facing east (ψ = 0) forward is NED +y; up is NED −z; a left turn
    /// (counter-clockwise seen from above) is a negative yaw rate about down.
    #[test]
    fn known_motions_map_to_the_right_signs() {
        let north = ned_state(&[0.0, 0.0, 0.0, FRAC_PI_2, 1.0, 0.0, 0.0, 0.0]);
        assert!(close(north.velocity.as_slice(), &[1.0, 0.0, 0.0]));
        assert!(north.yaw.abs() < EPS);
        let east = ned_state(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        assert!(close(east.velocity.as_slice(), &[0.0, 1.0, 0.0]));
        assert!((east.yaw - FRAC_PI_2).abs() < EPS);
        // Left, facing east, is north.
        let left = ned_state(&[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert!(close(left.velocity.as_slice(), &[1.0, 0.0, 0.0]));
        let up = ned_state(&[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0, 0.5]);
        assert!(close(up.velocity.as_slice(), &[0.0, 0.0, -1.0]));
        assert!(close(up.position.as_slice(), &[2.0, 1.0, -3.0]));
        assert!((up.yaw_rate + 0.5).abs() < EPS);
        // The setpoint: forward, left, up, counter-clockwise → +x, −y, −z, negative rate.
        let sp = setpoint_from_command(&[1.0, 2.0, 3.0, 0.25]);
        assert!(close(sp.velocity.as_slice(), &[1.0, -2.0, -3.0]));
        assert!((sp.yaw_rate + 0.25).abs() < EPS);
    }

    #[test]
    fn every_conversion_inverts() {
        for i in 0..200 {
            let f = i as f64;
            let x = [
                (0.37 * f).sin() * 5.0,
                (0.11 * f).cos() * 7.0,
                0.3 * f - 20.0,
                wrap(0.41 * f),
                (0.7 * f).sin(),
                (0.9 * f).cos(),
                (1.3 * f).sin() * 0.5,
                (0.2 * f).cos() * 0.8,
            ];
            assert!(close(&hexa_state(&ned_state(&x)), &x), "{x:?}");
            let u = [x[4], x[5], x[6], x[7]];
            assert!(close(
                &command_from_setpoint(&setpoint_from_command(&u)),
                &u
            ));
            let v = Vector3::new(x[0], x[1], x[2]);
            assert!(close(enu_to_ned(ned_to_enu(v)).as_slice(), v.as_slice()));
            assert!((wrap(yaw_ned_to_enu(yaw_enu_to_ned(x[3])) - x[3])).abs() < EPS);
            let back = ned_to_heading_frd(heading_frd_to_ned(v, x[3]), x[3]);
            assert!(close(back.as_slice(), v.as_slice()));
        }
    }

    #[test]
    fn wrap_lands_in_the_half_open_interval() {
        use std::f64::consts::PI;
        assert!((wrap(PI) - PI).abs() < EPS);
        assert!((wrap(-PI) - PI).abs() < EPS);
        assert!((wrap(3.0 * PI / 2.0) + PI / 2.0).abs() < EPS);
    }
}
