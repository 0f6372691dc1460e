//! The two halves of the loop, shared by the in-process simulation and the services so both
//! compute exactly the same numbers: the plant with its measurement noise, and the controller
//! with its reference.

use crate::SimError;
use crate::plant::{Plant, TrueSample};
use crate::random::{MeasurementNoise, Wind};
use crate::reference_clock::ReferenceClock;
use hexa_model::{Input, State};
use hexa_nmpc::{
    CommandMode, Deadline, Nmpc, ObstacleEstimate, ObstaclePath, Pose, Telemetry, TickError,
    TickInput, TickOutcome, TickResult,
};
use hexa_scenario::{ControllerMode, Scenario};
use hexa_sysid::{Excitation, InputLimits};

/// The simulated vehicle and its sensor.
pub struct PlantRunner {
    plant: Plant,
    noise: MeasurementNoise,
    substeps: usize,
    delay: DelayLine,
}

/// Commands waiting out the dead time: `(time it takes effect, command)`.
struct DelayLine {
    delay_s: f64,
    pending: std::collections::VecDeque<(f64, Input)>,
    active: Input,
}

impl DelayLine {
    fn push(&mut self, issued_s: f64, u: Input) {
        self.pending.push_back((issued_s + self.delay_s, u));
    }

    /// The command in effect at `t`.
    fn at(&mut self, t: f64) -> Input {
        while let Some(&(due, u)) = self.pending.front() {
            if due > t + 1e-9 {
                break;
            }
            self.active = u;
            self.pending.pop_front();
        }
        self.active
    }
}

impl PlantRunner {
    /// The scenario's plant at its initial state, with its wind and noise streams.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        let spec = &scenario.spec;
        Ok(Self {
            plant: Plant::new(
                scenario.plant_model.clone(),
                spec.run.plant_substep_s,
                Wind::new(spec.wind, spec.run.seed),
                scenario.initial_state(),
            )
            .ok_or(SimError::Plant)?
            .with_mismatch(spec.plant.mismatch),
            noise: MeasurementNoise::new(spec.noise, spec.run.seed),
            substeps: scenario.substeps_per_period(),
            delay: DelayLine {
                delay_s: spec.plant.command_delay_s,
                pending: std::collections::VecDeque::new(),
                active: Input::zeros(),
            },
        })
    }

    /// What the sensor reports now (true state plus the next noise draw).
    pub fn measure(&mut self) -> State {
        self.noise.measure(self.plant.state())
    }

    /// The true state now.
    pub fn true_sample(&self) -> TrueSample {
        TrueSample {
            t_s: self.plant.time_s(),
            x: *self.plant.state(),
        }
    }

    /// Issues `command` now and integrates one control period; the command takes effect after
    /// the scenario's dead time. `record` sees each substep's start.
    pub fn advance_period(&mut self, command: &Input, mut record: impl FnMut(TrueSample)) {
        self.delay.push(self.plant.time_s(), *command);
        for _ in 0..self.substeps {
            let u = self.delay.at(self.plant.time_s());
            self.plant.advance(&u, 1, &mut record);
        }
    }

    /// The scenario's command dead time \[s\].
    pub fn command_delay_s(&self) -> f64 {
        self.delay.delay_s
    }

    /// Issues `command` at `issued_s` (real time) into the dead-time line; returns the command
    /// in effect at the plant's current time.
    pub fn delayed(&mut self, command: &Input, issued_s: f64) -> Input {
        self.delay.push(issued_s, *command);
        self.delay.at(self.plant.time_s())
    }

    /// Integrates `n` substeps holding `command` (real-time loops step substep by substep).
    pub fn advance_substeps(&mut self, command: &Input, n: usize, record: impl FnMut(TrueSample)) {
        self.plant.advance(command, n, record);
    }

    /// Integrates one substep switching from `before` to `after` at fraction `switch`.
    pub fn advance_switching(
        &mut self,
        before: &Input,
        after: &Input,
        switch: f64,
        record: impl FnMut(TrueSample),
    ) {
        self.plant.advance_switching(before, after, switch, record);
    }

    /// The plant substep \[s\].
    pub fn substep_s(&self) -> f64 {
        self.plant.substep_s()
    }

    /// Substeps per control period.
    pub fn substeps_per_period(&self) -> usize {
        self.substeps
    }
}

/// The NMPC with the scenario's reference — or, for `controller.mode = "excitation"`, the
/// excitation signal (within the NMPC's input bounds and rate limits) in its place.
pub struct ControllerRunner {
    nmpc: Nmpc,
    scenario: Scenario,
    reference: Vec<Pose>,
    clock: ReferenceClock,
    excitation: Option<Excitation>,
}

/// The telemetry of an excitation tick: no solve, the command is the signal.
fn excitation_telemetry() -> Telemetry {
    Telemetry::without_solve(TickOutcome::Converged, CommandMode::Tracking)
}

impl ControllerRunner {
    /// The scenario's controller.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        let spec = &scenario.spec;
        let settings = spec.controller.nmpc.clone();
        let excitation = (spec.controller.mode == ControllerMode::Excitation).then(|| {
            Excitation::new(
                spec.excitation.unwrap_or_default(),
                InputLimits {
                    input_max: settings.input_max,
                    rate_max: settings.input_rate_max,
                    period_s: spec.run.period_s,
                },
                spec.initial.pose,
                spec.run.duration_s,
                spec.run.seed,
            )
        });
        Ok(Self {
            nmpc: Nmpc::new(scenario.controller_model.clone(), settings)?,
            scenario: scenario.clone(),
            reference: Vec::new(),
            clock: ReferenceClock::default(),
            excitation,
        })
    }

    /// One tick at time `t` on the measured state, with the obstacles as known.
    pub fn tick(
        &mut self,
        t: f64,
        measured: State,
        last_command: Input,
        obstacles: &[ObstacleEstimate],
        deadline: Deadline,
    ) -> Result<TickResult, TickError> {
        self.tick_among(t, measured, last_command, obstacles, &[], deadline)
    }

    /// One tick as [`tick`](Self::tick), among other vehicles whose plans are `paths`.
    pub fn tick_among(
        &mut self,
        t: f64,
        measured: State,
        last_command: Input,
        obstacles: &[ObstacleEstimate],
        paths: &[ObstaclePath<'_>],
        deadline: Deadline,
    ) -> Result<TickResult, TickError> {
        if let Some(ex) = &self.excitation {
            if measured.iter().any(|v| !v.is_finite()) {
                return Err(TickError::NonFiniteState);
            }
            let x: [f64; 8] = measured.into();
            return Ok(TickResult {
                command: ex.command(t, &x, &last_command),
                telemetry: excitation_telemetry(),
            });
        }
        let s = self.nmpc.settings();
        let (n, ts) = (s.horizon, s.sample_time_s);
        crate::reference_window(&self.scenario, self.clock.at(t), ts, n, &mut self.reference);
        self.nmpc.tick(
            &TickInput {
                time_s: t,
                state: measured,
                last_command,
                reference: &self.reference,
                obstacles,
                paths,
            },
            deadline,
        )
    }

    /// Resumes after a pause that began at `paused_from_s`, in which the vehicle was stopped:
    /// the reference is read from then on at its point nearest `position` (see
    /// [`ReferenceClock::resume`]). Returns the lag added \[s\].
    pub fn resume_reference(&mut self, paused_from_s: f64, t: f64, position: [f64; 3]) -> f64 {
        self.clock
            .resume(&self.scenario.spec.reference, paused_from_s, t, position)
    }

    /// The reference's clock.
    pub fn reference_clock(&self) -> ReferenceClock {
        self.clock
    }

    /// The NMPC (settings, plan).
    pub fn nmpc(&self) -> &Nmpc {
        &self.nmpc
    }
}
