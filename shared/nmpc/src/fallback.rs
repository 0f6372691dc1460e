//! The fallback policy of a tick that produced no iterate (every QP failed): the plan in
//! force, shifted to now, while it lasts; then zero velocity (hover), forgetting the plan
//! and the warm start so the next tick starts cold.

use crate::controller::TickInput;
use crate::outcome::CommandMode;
use crate::plan::project_inputs;
use crate::plan_in_force::PlanInForce;
use crate::settings::NmpcSettings;
use hexa_model::Input;

impl PlanInForce {
    /// The command and its mode when the tick has no plan of its own.
    pub(crate) fn fallback(
        &mut self,
        input: &TickInput<'_>,
        settings: &NmpcSettings,
    ) -> (Input, CommandMode) {
        let n = settings.horizon;
        if self.valid {
            let age = ((input.time_s - self.plan.t0_s) / settings.sample_time_s).round();
            if age >= 0.0 && (age as usize) < n {
                let mut u = [self.plan.u[age as usize]];
                project_inputs(
                    &mut u,
                    &input.last_command,
                    &settings.input_max(),
                    &settings.input_rate_max(),
                );
                return (u[0], CommandMode::Fallback);
            }
        }
        self.valid = false;
        self.has_guess = false;
        (Input::zeros(), CommandMode::Hover)
    }
}
