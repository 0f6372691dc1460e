//! What the controller remembers between ticks: the plan in force (the last tick's that
//! produced one), the warm start it gives the next tick, and whether a guess exists at all.

use crate::controller::TickInput;
use crate::iterate::Iterate;
use crate::plan::{Plan, project_inputs};
use crate::settings::NmpcSettings;
use hexa_model::{Disturbance, Input, Rk4, VehicleModel};

/// The plan in force and the warm-start state.
#[derive(Debug, Clone)]
pub(crate) struct PlanInForce {
    pub(crate) plan: Plan,
    /// The plan may be used (it came from a tick that solved, and is not used up).
    pub(crate) valid: bool,
    /// A previous tick left a guess to warm-start from.
    pub(crate) has_guess: bool,
}

impl PlanInForce {
    /// No plan, no guess, for a horizon of `n` samples.
    pub(crate) fn none(n: usize) -> Self {
        Self {
            plan: Plan::zeros(n),
            valid: false,
            has_guess: false,
        }
    }

    /// Forgets the plan and the guess.
    pub(crate) fn reset(&mut self) {
        self.has_guess = false;
        self.valid = false;
    }

    /// The plan, while it may be used.
    pub(crate) fn current(&self) -> Option<&Plan> {
        self.valid.then_some(&self.plan)
    }

    /// Fills `guess` for this tick: the plan shifted by the samples elapsed since it was made
    /// (states beyond its end rolled out with the model), or on a cold start the last command
    /// held (projected onto bounds and rates) and rolled out; `x₀` is pinned to the state.
    pub(crate) fn warm_start(
        &mut self,
        guess: &mut Iterate,
        input: &TickInput<'_>,
        settings: &NmpcSettings,
        model: &VehicleModel,
        rk: &Rk4,
        d: &Disturbance,
    ) {
        let n = settings.horizon;
        if self.valid && self.has_guess {
            let shift = ((input.time_s - self.plan.t0_s) / settings.sample_time_s)
                .round()
                .max(0.0) as usize;
            for k in 0..n {
                let src = (k + shift).min(n - 1);
                guess.u[k] = self.plan.u[src];
            }
            guess.x[0] = input.state;
            for k in 1..=n {
                let src = k + shift;
                guess.x[k] = if src <= n {
                    self.plan.x[src]
                } else {
                    rk.step(model, &guess.x[k - 1], &guess.u[k - 1], d)
                };
            }
        } else {
            guess.u.fill(input.last_command);
            project_inputs(
                &mut guess.u,
                &input.last_command,
                &settings.input_max(),
                &settings.input_rate_max(),
            );
            guess.x[0] = input.state;
            for k in 0..n {
                guess.x[k + 1] = rk.step(model, &guess.x[k], &guess.u[k], d);
            }
            self.has_guess = true;
        }
        guess.x[0] = input.state;
    }

    /// Makes the inputs `u` the plan in force: bounds and rates made exact from the last
    /// command, states rolled out from the tick's state with the disturbance `d`. Returns the
    /// command to apply now.
    pub(crate) fn adopt(
        &mut self,
        u: &[Input],
        input: &TickInput<'_>,
        settings: &NmpcSettings,
        model: &VehicleModel,
        rk: &Rk4,
        d: &Disturbance,
    ) -> Input {
        self.plan.t0_s = input.time_s;
        self.plan.disturbance = *d;
        self.plan.u.copy_from_slice(u);
        project_inputs(
            &mut self.plan.u,
            &input.last_command,
            &settings.input_max(),
            &settings.input_rate_max(),
        );
        self.plan.x[0] = input.state;
        self.plan.roll_out(model, rk);
        self.valid = true;
        self.plan.u[0]
    }
}
