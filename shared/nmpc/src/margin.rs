//! The clearance the controller plans with beyond `r_i + r_safe`, derived every tick from what
//! is known instead of a fixed worst case.
//!
//! For stage `k` (1..N) of the horizon the margin is
//! ```text
//! mₖ = m_fixed + κ σ̂ + ê_min(k, L)
//! ```
//! * `σ̂` — the estimator's position standard deviation, scaled to the noise its innovations
//!   actually show ([`StateEstimator::position_std`](crate::StateEstimator::position_std));
//!   `κ` = `noise_sigmas`. A clean sensor gives almost nothing.
//! * `ê_j` — the model's `j`-step prediction error: how far the vehicle ended up from where
//!   the model, started `j` ticks earlier from the estimate then (with the disturbance
//!   estimated then), put it under the commands actually applied since
//!   (`‖p̂(t) − F^j(x̂(t − j t_s), u…)‖`, `j = 1..L`, `L` = `residual_lags`): a peak envelope
//!   that follows each new residual up at once and decays by `residual_decay` per tick. It is
//!   what model error (lag, delay, drag, wind the disturbance estimate has not caught) and
//!   noise did to the predictions lately — zero with an exact model and a clean sensor. It is
//!   not how far the vehicle strayed from an earlier *plan*: later plans change the commands
//!   on purpose (a new obstacle, the rate limit), and that deviation is planned, not an error
//!   the margin must cover. Stage `k` of a plan posed `d` samples ahead (the dead time) takes
//!   the envelope of `k + d` steps.
//! * `m_fixed` = `safety_margin_m`, a floor the user may add (0 by default).
//!
//! Each obstacle adds its own term `m_{i,k}`: how far the prediction of its motion has missed
//! lately, `k` ticks ahead ([`obstacle_motion`](crate::obstacle_motion), which also chooses how
//! each obstacle is predicted).
//!
//! The chord between samples is added per stage by the obstacle constraints
//! ([`ObstacleConstraints`](crate::obstacles::ObstacleConstraints)), from the planned motion.

use crate::obstacle_motion::{ObstacleMotion, ObstaclePrediction};
use crate::obstacles::{ObstacleEstimate, Sphere};
use hexa_model::{Disturbance, Input, Rk4, State, VehicleModel};
use serde::{Deserialize, Serialize};

/// How the margin is derived.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarginSettings {
    /// `κ`: standard deviations of the position estimate kept as margin.
    pub noise_sigmas: f64,
    /// `L`: the longest prediction (in ticks) whose residual is tracked; later stages use it
    /// (default: the default horizon, so every stage has its own).
    pub residual_lags: usize,
    /// Factor by which the vehicle's residual envelope decays per tick (in (0, 1]).
    pub residual_decay: f64,
    /// Factor by which an obstacle's residual envelope decays per tick (in (0, 1]): slower
    /// than the vehicle's, since an obstacle's way of moving persists and the error of a
    /// periodic mover peaks again once per period (0.999 holds a peak for about a minute at
    /// 10 Hz).
    pub obstacle_residual_decay: f64,
    /// How the obstacles are predicted: by the predictor that has missed least lately
    /// (`adaptive`) or all at their reported velocity (`constant-velocity`, the paper's).
    pub obstacle_prediction: ObstaclePrediction,
    /// Keep the chord between two samples out of the sphere (the chord term); `false` leaves
    /// the rows at the samples only, as the paper's OCP has them (for comparing solvers on
    /// exactly that problem).
    pub between_samples: bool,
}

impl Default for MarginSettings {
    fn default() -> Self {
        Self {
            noise_sigmas: 3.0,
            residual_lags: crate::settings::DEFAULT_HORIZON,
            residual_decay: 0.99,
            obstacle_residual_decay: 0.999,
            obstacle_prediction: ObstaclePrediction::Adaptive,
            between_samples: true,
        }
    }
}

impl MarginSettings {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.noise_sigmas.is_finite() && self.noise_sigmas >= 0.0) {
            return Err(("margin.noise_sigmas", "must be finite and ≥ 0".into()));
        }
        if !(1..=100).contains(&self.residual_lags) {
            return Err(("margin.residual_lags", "must be in 1..=100".into()));
        }
        if !(self.residual_decay > 0.0 && self.residual_decay <= 1.0) {
            return Err(("margin.residual_decay", "must be in (0, 1]".into()));
        }
        if !(self.obstacle_residual_decay > 0.0 && self.obstacle_residual_decay <= 1.0) {
            return Err(("margin.obstacle_residual_decay", "must be in (0, 1]".into()));
        }
        Ok(())
    }
}

/// One open-loop prediction: the model started `age` ticks ago from the estimate then, carried
/// through the commands applied since.
#[derive(Debug, Clone)]
struct Chain {
    age: usize,
    state: State,
    disturbance: Disturbance,
}

/// What the margin learns from at each tick.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Observation<'a> {
    /// The prediction model and its integrator.
    pub model: &'a VehicleModel,
    pub rk: &'a Rk4,
    /// Time of the estimate \[s\].
    pub time_s: f64,
    /// The estimated state and the disturbance estimated with it.
    pub estimate: &'a State,
    pub disturbance: &'a Disturbance,
    /// The command in effect over the period that ended now.
    pub applied: &'a Input,
    /// The estimator's position standard deviation \[m\].
    pub position_std: f64,
    /// `m_fixed`.
    pub fixed: f64,
    /// The dead time the plans are posed after \[samples\].
    pub dead_time_samples: usize,
    /// The obstacles as reported now.
    pub obstacles: &'a [ObstacleEstimate],
}

/// The residual envelopes and the margins of the current tick.
#[derive(Debug, Clone)]
pub(crate) struct Margin {
    settings: MarginSettings,
    sample_time_s: f64,
    /// The open-loop predictions under way, oldest first (at most `L`).
    chains: std::collections::VecDeque<Chain>,
    /// When the last observation was made \[s\].
    last_time_s: Option<f64>,
    /// `ê_j`, `j = 1..=L` (index `j − 1`).
    envelope: Vec<f64>,
    /// `mₖ`, `k = 0..=N` (index `k`; `m₀` unused).
    stage: Vec<f64>,
    /// The obstacles' predictions and their envelopes.
    obstacles: ObstacleMotion,
}

impl Margin {
    /// No history yet, for a horizon of `n` samples of `sample_time_s`.
    pub(crate) fn new(settings: MarginSettings, n: usize, sample_time_s: f64) -> Self {
        let lags = settings.residual_lags;
        Self {
            settings,
            sample_time_s,
            chains: std::collections::VecDeque::with_capacity(lags + 1),
            last_time_s: None,
            envelope: vec![0.0; lags],
            stage: vec![0.0; n + 1],
            obstacles: ObstacleMotion::new(
                settings.obstacle_prediction,
                lags,
                settings.obstacle_residual_decay,
                sample_time_s,
            ),
        }
    }

    /// Forgets the history (the vehicle was reset).
    pub(crate) fn reset(&mut self) {
        self.chains.clear();
        self.last_time_s = None;
        self.envelope.fill(0.0);
        self.obstacles.reset();
    }

    /// Carries each open-loop prediction one period through the command applied, measures its
    /// error against the estimate, and starts a new one from it; sets this tick's stage
    /// margins. Measures the obstacles' predictors against their new reports and writes into
    /// `predicted` the obstacles as the tick predicts them.
    pub(crate) fn update(&mut self, seen: &Observation<'_>, predicted: &mut Vec<ObstacleEstimate>) {
        self.obstacles
            .update(seen.time_s, seen.obstacles, predicted);
        let decay = self.settings.residual_decay;
        for e in &mut self.envelope {
            *e *= decay;
        }
        // The chains step one sample per tick: a tick that is not one sample after the last
        // (a skipped tick, a clock jump) starts them afresh.
        let one_sample = self.last_time_s.is_some_and(|t| {
            (seen.time_s - t - self.sample_time_s).abs() < 0.5 * self.sample_time_s
        });
        if !one_sample {
            self.chains.clear();
        }
        self.last_time_s = Some(seen.time_s);
        let p = seen.estimate.fixed_rows::<3>(0).into_owned();
        for chain in &mut self.chains {
            chain.state = seen
                .rk
                .step(seen.model, &chain.state, seen.applied, &chain.disturbance);
            chain.age += 1;
            let e = (p - chain.state.fixed_rows::<3>(0)).norm();
            if e.is_finite() {
                let slot = &mut self.envelope[chain.age - 1];
                *slot = slot.max(e);
            }
        }
        let lags = self.envelope.len();
        self.chains.retain(|c| c.age < lags);
        self.chains.push_back(Chain {
            age: 0,
            state: *seen.estimate,
            disturbance: *seen.disturbance,
        });
        let floor = seen.fixed + self.settings.noise_sigmas * seen.position_std;
        // A longer prediction never gets a smaller envelope than a shorter one.
        let mut running: f64 = 0.0;
        for j in 1..=seen.dead_time_samples.min(lags) {
            running = running.max(self.envelope[j - 1]);
        }
        for k in 1..self.stage.len() {
            let j = k + seen.dead_time_samples;
            if j <= lags {
                running = running.max(self.envelope[j - 1]);
            }
            self.stage[k] = floor + running;
        }
        self.stage[0] = floor;
    }

    /// The margins `mₖ` of this tick (index `k`, 0..=N).
    #[cfg(test)]
    pub(crate) fn stages(&self) -> &[f64] {
        &self.stage
    }

    /// `mₖ`.
    pub(crate) fn stage(&self, k: usize) -> f64 {
        self.stage[k.min(self.stage.len() - 1)]
    }

    /// The distance the plan must keep at stage `k` from the centre of `o`, before the chord
    /// term: `rᵢ + r_safe + mₖ + m_{i,k}`.
    pub(crate) fn required(&self, o: &ObstacleEstimate, safety_radius_m: f64, k: usize) -> f64 {
        o.radius + safety_radius_m + self.stage(k) + self.obstacle(o.id, k)
    }

    /// The same for a sphere of the tick: a reported obstacle adds its own `m_{i,k}`, a path
    /// none.
    pub(crate) fn required_sphere(&self, o: &Sphere, safety_radius_m: f64, k: usize) -> f64 {
        o.radius + safety_radius_m + self.stage(k) + o.track.map_or(0.0, |id| self.obstacle(id, k))
    }

    /// `m_{i,k}` of the obstacle with `id` (0 for one not seen before).
    pub(crate) fn obstacle(&self, id: u32, k: usize) -> f64 {
        self.obstacles.margin(id, k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::test_models::first_order as model;

    /// Observes `estimate` at `time_s` after `applied` was in effect; no noise, no dead time.
    fn observe(m: &mut Margin, time_s: f64, estimate: &State, applied: &Input, dead_time: usize) {
        let model = model();
        let rk = Rk4::new(0.1, 1).expect("rk4");
        m.update(
            &Observation {
                model: &model,
                rk: &rk,
                time_s,
                estimate,
                disturbance: &Disturbance::zeros(),
                applied,
                position_std: 0.0,
                fixed: 0.0,
                dead_time_samples: dead_time,
                obstacles: &[],
            },
            &mut Vec::new(),
        );
    }

    #[test]
    fn an_exact_model_needs_no_margin_however_the_commands_change() {
        let model = model();
        let rk = Rk4::new(0.1, 1).expect("rk4");
        let mut m = Margin::new(MarginSettings::default(), 20, 0.1);
        let mut x = State::zeros();
        let mut applied = Input::zeros();
        for tick in 0..60 {
            let t = tick as f64 * 0.1;
            observe(&mut m, t, &x, &applied, 0);
            // Every tick commands something new (as replanning does): planned, not an error.
            applied = Input::new((0.9 * t).sin(), (0.4 * t).cos(), 0.3, 0.0);
            x = rk.step(&model, &x, &applied, &Disturbance::zeros());
        }
        assert!(
            m.stages().iter().all(|&v| v.abs() < 1e-12),
            "{:?}",
            m.stages()
        );
    }

    #[test]
    fn a_prediction_that_was_off_raises_the_margin_from_its_lag_on() {
        let mut m = Margin::new(MarginSettings::default(), 20, 0.1);
        let hover = Input::zeros();
        observe(&mut m, 0.0, &State::zeros(), &hover, 0);
        observe(&mut m, 0.1, &State::zeros(), &hover, 0);
        // At rest under zero commands, the vehicle is found 0.2 m away: both chains (one and
        // two steps old) missed by 0.2 m.
        let mut moved = State::zeros();
        moved[0] = 0.2;
        observe(&mut m, 0.2, &moved, &hover, 0);
        let s = m.stages();
        assert!((s[1] - 0.2).abs() < 1e-12, "{s:?}");
        assert!((s[2] - 0.2).abs() < 1e-12 && (s[20] - 0.2).abs() < 1e-12);
        assert_eq!(s[0], 0.0);
    }

    #[test]
    fn a_dead_time_takes_the_envelope_of_the_longer_prediction() {
        let mut m = Margin::new(MarginSettings::default(), 20, 0.1);
        let hover = Input::zeros();
        observe(&mut m, 0.0, &State::zeros(), &hover, 0);
        let mut moved = State::zeros();
        moved[0] = 0.1;
        // The one-step prediction missed by 0.1 m; nothing is known of two steps yet.
        observe(&mut m, 0.1, &moved, &hover, 0);
        assert!((m.stages()[1] - 0.1).abs() < 1e-12);
        // Still there: the one-step prediction is now right, the two-step one (from 0.0)
        // missed by 0.1 m. Without a dead time stage 1 takes the one-step envelope (the last
        // miss, decayed once); posed two samples ahead, it is a three-step prediction and takes
        // the two-step miss.
        let mut without = m.clone();
        observe(&mut without, 0.2, &moved, &hover, 0);
        assert!(
            (without.stages()[1] - 0.1 * 0.99).abs() < 1e-12,
            "{:?}",
            without.stages()
        );
        observe(&mut m, 0.2, &moved, &hover, 2);
        assert!((m.stages()[1] - 0.1).abs() < 1e-12, "{:?}", m.stages());
    }

    #[test]
    fn a_tick_that_is_not_one_sample_later_restarts_the_predictions() {
        let mut m = Margin::new(MarginSettings::default(), 20, 0.1);
        let hover = Input::zeros();
        observe(&mut m, 0.0, &State::zeros(), &hover, 0);
        let mut moved = State::zeros();
        moved[0] = 0.5;
        // Half a second later: the chain from 0.0 would be compared one step on; it is dropped.
        observe(&mut m, 0.5, &moved, &hover, 0);
        assert!(m.stages().iter().all(|&v| v == 0.0), "{:?}", m.stages());
    }
}
