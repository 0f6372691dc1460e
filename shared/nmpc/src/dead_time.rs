//! The command dead time, estimated from the flight and compensated.
//!
//! A command issued at `t` reaches the vehicle's dynamics only at `t + D` (link latency, the
//! autopilot's own loop, actuator lag). A plan that assumes it acts at once starts every
//! avoidance `D` late. With `D = d t_s`:
//!
//! - **Estimate.** For each candidate `d = 0..=max_samples` the one-step velocity prediction
//!   `μ̂ₖ₊₁ = F(xₖ, u_{k−d})` is compared with the next measurement; the squared residuals are
//!   summed with forgetting factor `λ`, `Rᵈ ← λ Rᵈ + ‖μₖ₊₁ − μ̂ₖ₊₁‖²`, and the delay in use moves
//!   to the best candidate only when that one's sum is below `switch_ratio` times the current
//!   one's (commands held constant tell the candidates apart by nothing, so the estimate then
//!   stays). The exact model with no delay keeps `d = 0`: every other candidate predicts with
//!   the wrong command.
//! - **Compensate.** The estimator is given the command that was in effect over the last
//!   period, `u_{k−1−d}`, and the plan starts where the commands already in flight take the
//!   vehicle: `x̂(t + D) = F(…F(x̂(t), u_{k−d})…, u_{k−1})`, posed at `t + D` (the reference
//!   shifted by `d` samples, the obstacles predicted from their own time stamps).

use hexa_model::{Disturbance, Input, Rk4, State, VehicleModel};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How the dead time is estimated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeadTimeSettings {
    /// The longest dead time considered, in samples (0: no estimate, no compensation).
    pub max_samples: usize,
    /// Forgetting factor `λ` of the residual sums, per tick (in (0, 1)).
    pub forgetting: f64,
    /// Another candidate is taken when its residual sum is below this fraction of the current
    /// one's (in (0, 1]).
    pub switch_ratio: f64,
}

impl Default for DeadTimeSettings {
    fn default() -> Self {
        Self {
            max_samples: 3,
            forgetting: 0.98,
            switch_ratio: 0.7,
        }
    }
}

impl DeadTimeSettings {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.max_samples > 20 {
            return Err(("dead_time.max_samples", "must be in 0..=20".into()));
        }
        if !(self.forgetting > 0.0 && self.forgetting < 1.0) {
            return Err(("dead_time.forgetting", "must be in (0, 1)".into()));
        }
        if !(self.switch_ratio > 0.0 && self.switch_ratio <= 1.0) {
            return Err(("dead_time.switch_ratio", "must be in (0, 1]".into()));
        }
        Ok(())
    }
}

/// The estimate and the commands it needs.
#[derive(Debug, Clone)]
pub(crate) struct DeadTime {
    settings: DeadTimeSettings,
    /// Commands issued, newest first: `issued[i]` was issued `i + 1` ticks ago.
    issued: VecDeque<Input>,
    /// The last measured state.
    previous: Option<State>,
    /// `Rᵈ` per candidate.
    residuals: Vec<f64>,
    /// The dead time in use, in samples.
    samples: usize,
}

impl DeadTime {
    pub(crate) fn new(settings: DeadTimeSettings) -> Self {
        Self {
            settings,
            issued: VecDeque::with_capacity(settings.max_samples + 2),
            previous: None,
            residuals: vec![0.0; settings.max_samples + 1],
            samples: 0,
        }
    }

    /// Forgets the flight (a restart).
    pub(crate) fn reset(&mut self) {
        self.issued.clear();
        self.previous = None;
        self.residuals.iter_mut().for_each(|r| *r = 0.0);
        self.samples = 0;
    }

    /// The dead time in use \[samples\].
    pub(crate) fn samples(&self) -> usize {
        self.samples
    }

    /// The command issued `ago` ticks before this one (1: the last), the oldest one known
    /// when the flight is younger.
    fn issued(&self, ago: usize) -> Input {
        self.issued
            .get(ago - 1)
            .or(self.issued.back())
            .copied()
            .unwrap_or_else(Input::zeros)
    }

    /// Takes this tick's measurement and the last command issued, updates the residual sums
    /// and the dead time in use.
    pub(crate) fn observe(
        &mut self,
        model: &VehicleModel,
        rk: &Rk4,
        d: &Disturbance,
        measured: &State,
        last_command: &Input,
    ) {
        if self.settings.max_samples == 0 {
            return;
        }
        self.issued.push_front(*last_command);
        self.issued.truncate(self.settings.max_samples + 2);
        if let Some(previous) = self.previous {
            let lambda = self.settings.forgetting;
            // Over the last period the plant applied the command issued 1 + d ticks ago.
            for (cand, sum) in self.residuals.iter_mut().enumerate() {
                let u = self
                    .issued
                    .get(cand)
                    .or(self.issued.back())
                    .copied()
                    .unwrap_or_else(Input::zeros);
                let predicted = rk.step(model, &previous, &u, d);
                let e = (measured.fixed_rows::<4>(4) - predicted.fixed_rows::<4>(4)).norm_squared();
                if e.is_finite() {
                    *sum = lambda * *sum + e;
                }
            }
            let (best, best_sum) = self
                .residuals
                .iter()
                .copied()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, 0.0));
            if best != self.samples
                && best_sum < self.settings.switch_ratio * self.residuals[self.samples]
            {
                self.samples = best;
            }
        }
        self.previous = Some(*measured);
    }

    /// The command in effect over the last period (for the estimator).
    pub(crate) fn applied_last_period(&self, last_command: &Input) -> Input {
        if self.samples == 0 {
            *last_command
        } else {
            self.issued(self.samples + 1)
        }
    }

    /// `x̂(t + D)`: `x` carried through the commands already in flight.
    pub(crate) fn carry(
        &self,
        model: &VehicleModel,
        rk: &Rk4,
        d: &Disturbance,
        x: &State,
    ) -> State {
        (1..=self.samples)
            .rev()
            .fold(*x, |x, ago| rk.step(model, &x, &self.issued(ago), d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_models::first_order as model;

    /// Flies a plant that applies each command `true_delay` ticks late under a varying
    /// command; returns the estimate.
    fn estimate(true_delay: usize) -> usize {
        let model = model();
        let rk = Rk4::new(0.1, 1).expect("rk4");
        let d = Disturbance::zeros();
        let mut dt = DeadTime::new(DeadTimeSettings::default());
        let mut x = State::zeros();
        let mut sent: Vec<Input> = Vec::new();
        for k in 0..200 {
            let t = k as f64 * 0.1;
            let u = Input::new((0.7 * t).sin(), (0.3 * t).cos(), 0.2 * (1.1 * t).sin(), 0.0);
            // The command the plant applies over [t, t + 0.1).
            let applied = if sent.len() >= true_delay && true_delay > 0 {
                sent[sent.len() - true_delay]
            } else if true_delay == 0 {
                u
            } else {
                Input::zeros()
            };
            let last = sent.last().copied().unwrap_or_else(Input::zeros);
            dt.observe(&model, &rk, &d, &x, &last);
            sent.push(u);
            x = rk.step(&model, &x, &applied, &d);
        }
        dt.samples()
    }

    #[test]
    fn the_dead_time_of_the_plant_is_found() {
        assert_eq!(estimate(0), 0);
        assert_eq!(estimate(1), 1);
        assert_eq!(estimate(2), 2);
        assert_eq!(estimate(3), 3);
    }

    #[test]
    fn carry_applies_the_commands_in_flight_oldest_first() {
        let model = model();
        let rk = Rk4::new(0.1, 1).expect("rk4");
        let d = Disturbance::zeros();
        let mut dt = DeadTime::new(DeadTimeSettings::default());
        let (u1, u2) = (
            Input::new(1.0, 0.0, 0.0, 0.0),
            Input::new(0.0, 1.0, 0.0, 0.0),
        );
        dt.observe(&model, &rk, &d, &State::zeros(), &u1);
        dt.observe(&model, &rk, &d, &State::zeros(), &u2);
        dt.samples = 2;
        let x = State::zeros();
        let expected = rk.step(&model, &rk.step(&model, &x, &u1, &d), &u2, &d);
        assert_eq!(dt.carry(&model, &rk, &d, &x), expected);
        // Issued 3 ticks ago: before the flight began, so the oldest known.
        assert_eq!(dt.applied_last_period(&u2), u1);
    }
}
