//! What the plant applies when its commands stop: a stop, then hover.
//!
//! Commanded zero velocity, a vehicle does not stop where it is: it coasts on at the pace of
//! its velocity dynamics (about 1 m from 0.6 m/s with the paper's model), straight along its
//! velocity — and from a path curving round a sphere that line goes into it. So the failsafe
//! brakes: each channel's velocity reference opposes the vehicle's body velocity,
//!
//! `u_i = clamp(−K μ_i, −u_max,i, u_max,i)`, `K` = [`BRAKE_GAIN`],
//!
//! which saturates at the input bound while the vehicle is fast (the shortest stop the bounds
//! allow) and fades to zero — hover — as it comes to rest. `tests/lost_link.rs` measures both
//! behaviours from every half second of flights nobody tuned for.

use hexa_model::{Input, State};

/// The braking gain on the body velocity (per unit): high enough that the reference sits at
/// its bound until the vehicle is slow, so the stop does not depend on its exact value.
pub const BRAKE_GAIN: f64 = 3.0;

/// How the failsafe commands the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Failsafe {
    /// Brake to a stop, then hover (velocity references against the vehicle's velocity).
    Brake,
    /// Command zero velocity at once (the vehicle coasts to a stop).
    ZeroVelocity,
}

impl Failsafe {
    /// The input to apply from the true (or estimated) state `x`, within `input_max`.
    pub fn input(self, x: &State, input_max: &[f64; 4]) -> Input {
        let mut u = Input::zeros();
        if self == Failsafe::Brake {
            for i in 0..4 {
                let v = x[4 + i];
                if v.is_finite() {
                    u[i] = (-BRAKE_GAIN * v).clamp(-input_max[i], input_max[i]);
                }
            }
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn braking_opposes_the_velocity_within_the_bounds_and_fades_at_rest() {
        let mut x = State::zeros();
        x[4] = 0.6;
        x[5] = -0.1;
        x[7] = f64::NAN;
        let u = Failsafe::Brake.input(&x, &[1.0, 1.0, 1.0, 1.5]);
        assert_eq!(u[0], -1.0, "at its bound while fast");
        assert!((u[1] - 0.3).abs() < 1e-12, "{u:?}");
        assert_eq!((u[2], u[3]), (0.0, 0.0), "at rest, or not finite: nothing");
        assert_eq!(Failsafe::ZeroVelocity.input(&x, &[1.0; 4]), Input::zeros());
    }
}
