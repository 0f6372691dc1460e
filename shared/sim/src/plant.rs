//! The simulated vehicle: the plant model integrated by RK4 at a fixed substep under a held
//! command and the wind, optionally with unmodelled dynamics (`[plant.mismatch]`: a first-order
//! actuator lag as extra states `u̇_a = (u − u_a)/τ`, integrated exactly, and quadratic drag
//! `−c ∘ μ ∘ |μ|`).

use crate::random::Wind;
use hexa_model::{Disturbance, Input, Rk4, State, VehicleModel};
use hexa_scenario::MismatchSpec;

/// One true-state sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueSample {
    /// Time \[s\].
    pub t_s: f64,
    /// True state.
    pub x: State,
}

/// The plant.
#[derive(Debug, Clone)]
pub struct Plant {
    model: VehicleModel,
    rk: Rk4,
    wind: Wind,
    state: State,
    substeps_done: u64,
    mismatch: MismatchSpec,
    /// The actuator's output `u_a` (the lag's state), when `mismatch.actuator_lag_s > 0`.
    actuator: Input,
}

impl Plant {
    /// A plant at `x0`, `t = 0`, integrating with substep `h`.
    pub fn new(model: VehicleModel, h: f64, wind: Wind, x0: State) -> Option<Self> {
        Some(Self {
            rk: Rk4::new(h, 1)?,
            model,
            wind,
            state: x0,
            substeps_done: 0,
            mismatch: MismatchSpec::default(),
            actuator: Input::zeros(),
        })
    }

    /// Adds unmodelled dynamics; the actuator lag starts at rest (zero output).
    pub fn with_mismatch(mut self, mismatch: MismatchSpec) -> Self {
        self.mismatch = mismatch;
        self.actuator = Input::zeros();
        self
    }

    /// One RK4 step of length `h` holding `u` and `d`, through the mismatch when there is one.
    fn integrate(&mut self, u: &Input, d: &Disturbance, h: f64) {
        if self.mismatch.is_none() {
            if let Some(rk) = Rk4::new(h, 1) {
                self.state = rk.step(&self.model, &self.state, u, d);
            }
            return;
        }
        let (tau, c) = (self.mismatch.actuator_lag_s, self.mismatch.quadratic_drag);
        // The lag is linear with `u` held over the step: its output is integrated exactly,
        // `u_a(s) = u + (u_a(0) − u) e^{−s/τ}`, and fed to RK4 at each stage's time. Explicit
        // RK4 on the lag itself diverges once `h / τ` passes 2.8 (a lag shorter than the
        // substep, which a drawn mismatch can be).
        let ua0 = self.actuator;
        let applied_at = |s: f64| -> Input {
            if tau > 0.0 {
                u + (ua0 - u) * (-s / tau).exp()
            } else {
                *u
            }
        };
        let f = |x: &State, s: f64| -> State {
            let mut dx = self.model.derivative(x, &applied_at(s), d);
            for i in 0..4 {
                dx[4 + i] -= c[i] * x[4 + i] * x[4 + i].abs();
            }
            dx
        };
        let x = self.state;
        let k1 = f(&x, 0.0);
        let k2 = f(&(x + k1 * (0.5 * h)), 0.5 * h);
        let k3 = f(&(x + k2 * (0.5 * h)), 0.5 * h);
        let k4 = f(&(x + k3 * h), h);
        self.state = x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        self.actuator = applied_at(h);
    }

    /// The true state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The integration substep \[s\].
    pub fn substep_s(&self) -> f64 {
        self.rk.dt()
    }

    /// The plant's time \[s\].
    pub fn time_s(&self) -> f64 {
        self.substeps_done as f64 * self.rk.dt()
    }

    /// Integrates one substep whose command switches from `before` to `after` at the fraction
    /// `switch` ∈ \[0, 1\] of the substep (a command that arrived part-way through it):
    /// two RK4 pieces, so a real-time plant applies each command from its arrival.
    pub fn advance_switching(
        &mut self,
        before: &Input,
        after: &Input,
        switch: f64,
        mut record: impl FnMut(TrueSample),
    ) {
        let safe = |u: &Input| {
            if u.iter().all(|v| v.is_finite()) {
                *u
            } else {
                Input::zeros()
            }
        };
        let (before, after) = (safe(before), safe(after));
        let h = self.rk.dt();
        let f = switch.clamp(0.0, 1.0);
        record(TrueSample {
            t_s: self.time_s(),
            x: self.state,
        });
        let d = self.wind.disturbance(self.state[3]);
        for (u, dt) in [(before, f * h), (after, (1.0 - f) * h)] {
            // A zero-length piece (the command arrived at a boundary) is skipped.
            if dt > 0.0 {
                self.integrate(&u, &d, dt);
            }
        }
        self.wind.advance(h);
        self.substeps_done += 1;
    }

    /// Integrates `substeps` substeps holding `u`, calling `record` with the state at the
    /// start of each substep. A non-finite command is replaced by zero velocity (hover) — NaN
    /// never reaches the integrator.
    pub fn advance(&mut self, u: &Input, substeps: usize, mut record: impl FnMut(TrueSample)) {
        let u = if u.iter().all(|v| v.is_finite()) {
            *u
        } else {
            Input::zeros()
        };
        let h = self.rk.dt();
        for _ in 0..substeps {
            record(TrueSample {
                t_s: self.time_s(),
                x: self.state,
            });
            let d = self.wind.disturbance(self.state[3]);
            self.integrate(&u, &d, h);
            self.wind.advance(h);
            self.substeps_done += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_model::ModelFile;
    use hexa_scenario::WindSpec;

    #[test]
    fn a_lag_shorter_than_the_substep_stays_bounded_and_settles_on_the_command() {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../deploy/models/mismatch-el.toml");
        let model = ModelFile::load(&path).expect("model loads");
        let wind = Wind::new(WindSpec::default(), 0);
        let mut plant = Plant::new(model, 0.01, wind, State::zeros())
            .expect("a valid substep")
            .with_mismatch(MismatchSpec {
                actuator_lag_s: 0.0018,
                quadratic_drag: [0.02, 0.02, 0.0, 0.0],
            });
        let u = Input::new(0.5, -0.3, 0.2, 0.1);
        plant.advance(&u, 2000, |_| {});
        assert!(plant.state().iter().all(|v| v.is_finite() && v.abs() < 1e3));
        assert!((plant.actuator - u).norm() < 1e-9, "{:?}", plant.actuator);
    }
}
