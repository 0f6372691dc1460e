//! The simulated vehicle: the plant model integrated by RK4 at a fixed substep under a held
//! command and the wind.

use crate::random::Wind;
use hexa_model::{Input, Rk4, State, VehicleModel};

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
        })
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
            // Rk4::new refuses a zero-length piece (the command arrived at a boundary).
            if let Some(rk) = Rk4::new(dt, 1) {
                self.state = rk.step(&self.model, &self.state, &u, &d);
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
            self.state = self.rk.step(&self.model, &self.state, &u, &d);
            self.wind.advance(h);
            self.substeps_done += 1;
        }
    }
}
