//! Run metrics, taken on the true plant state at plant-substep resolution.
//!
//! * `rmse_pos_m`, `max_pos_err_m`: `‖p − p_ref‖` over `t ≥ metrics_from_s`;
//! * `min_clearance_m`: `min ‖p − pᵢ‖ − rᵢ` over all substeps and obstacles;
//! * `safety_violations`: substeps whose clearance to some obstacle is below `r_safe`;
//! * `solve_ms`: the NMPC tick's wall time; the tick counters by outcome and mode.

use hexa_nmpc::{CommandMode, ObstacleEstimate, Telemetry, TickOutcome};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Distribution of solve times \[ms\].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveTimes {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl SolveTimes {
    /// Nearest-rank percentiles of `ms` (sorted in place).
    pub fn from_samples(ms: &mut [f64]) -> Self {
        if ms.is_empty() {
            return Self::default();
        }
        ms.sort_by(f64::total_cmp);
        let rank = |q: f64| ms[((q * ms.len() as f64).ceil() as usize).clamp(1, ms.len()) - 1];
        Self {
            p50: rank(0.50),
            p99: rank(0.99),
            max: ms[ms.len() - 1],
            mean: ms.iter().sum::<f64>() / ms.len() as f64,
        }
    }
}

/// The control-loop latency the plant measured over a run \[ms\]: from the publication of
/// each state to the arrival of the command answering it (solve and both transports
/// included). Only a run of separate processes has one (`hexa run`, a deployment's log).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControlLoopLatency {
    /// Commands measured.
    pub commands: u64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

/// The metrics of one run (the JSON written by `--json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Scenario name.
    pub scenario: String,
    /// Control ticks.
    pub ticks: u64,
    /// Simulated time \[s\].
    pub duration_s: f64,
    /// RMS position error over the metrics window \[m\].
    pub rmse_pos_m: f64,
    /// Largest position error over the metrics window \[m\].
    pub max_pos_err_m: f64,
    /// Smallest distance to an obstacle's surface \[m\]; `null` without obstacles.
    pub min_clearance_m: Option<f64>,
    /// The vehicle's safety radius the violations are counted against \[m\].
    pub safety_radius_m: f64,
    /// Plant substeps with clearance below the safety radius.
    pub safety_violations: u64,
    /// NMPC tick wall time.
    pub solve_ms: SolveTimes,
    /// Ticks whose command was not the fresh plan's (fallback or hover).
    pub fallback_ticks: u64,
    /// Ticks that commanded hover.
    pub hover_ticks: u64,
    /// Ticks where no QP succeeded.
    pub solver_failures: u64,
    /// Ticks that converged.
    pub converged_ticks: u64,
    /// Ticks ended by the SQP iteration limit.
    pub iteration_limit_ticks: u64,
    /// Ticks ended by the wall-time limit.
    pub time_limit_ticks: u64,
    /// Mean SQP iterations per tick.
    pub sqp_iterations_mean: f64,
    /// Mean interior-point iterations per tick.
    pub qp_iterations_mean: f64,
    /// Ticks whose state was refused (non-finite).
    pub rejected_states: u64,
    /// The plant's control-loop latency, when the plant ran as its own process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_loop_latency_ms: Option<ControlLoopLatency>,
}

/// Accumulates [`Metrics`] sample by sample.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    metrics_from_s: f64,
    safety_radius_m: f64,
    sq_err_sum: f64,
    err_samples: u64,
    max_err: f64,
    min_clearance: f64,
    violations: u64,
    last_t: f64,
    solve_ms: Vec<f64>,
    ticks: u64,
    fallback: u64,
    hover: u64,
    failures: u64,
    converged: u64,
    iter_limit: u64,
    time_limit: u64,
    sqp_sum: u64,
    qp_sum: u64,
    rejected: u64,
}

impl MetricsAccumulator {
    /// Starts an empty accumulation.
    pub fn new(metrics_from_s: f64, safety_radius_m: f64) -> Self {
        Self {
            metrics_from_s,
            safety_radius_m,
            sq_err_sum: 0.0,
            err_samples: 0,
            max_err: 0.0,
            min_clearance: f64::INFINITY,
            violations: 0,
            last_t: 0.0,
            solve_ms: Vec::new(),
            ticks: 0,
            fallback: 0,
            hover: 0,
            failures: 0,
            converged: 0,
            iter_limit: 0,
            time_limit: 0,
            sqp_sum: 0,
            qp_sum: 0,
            rejected: 0,
        }
    }

    /// One true-state sample at `t` with the reference position and the obstacles' true
    /// positions at `t`.
    pub fn add_state(
        &mut self,
        t: f64,
        position: Vector3<f64>,
        reference: Vector3<f64>,
        obstacles: &[ObstacleEstimate],
    ) {
        self.last_t = self.last_t.max(t);
        if t >= self.metrics_from_s - 1e-9 {
            let e = (position - reference).norm();
            self.sq_err_sum += e * e;
            self.err_samples += 1;
            self.max_err = self.max_err.max(e);
        }
        let mut violated = false;
        for o in obstacles {
            let c = (position - Vector3::from(o.position)).norm() - o.radius;
            self.min_clearance = self.min_clearance.min(c);
            violated |= c < self.safety_radius_m;
        }
        self.violations += u64::from(violated);
    }

    /// One controller tick.
    pub fn add_tick(&mut self, t: &Telemetry) {
        self.ticks += 1;
        self.solve_ms.push(t.solve_time_s * 1e3);
        self.fallback += u64::from(t.mode != CommandMode::Tracking);
        self.hover += u64::from(t.mode == CommandMode::Hover);
        match t.outcome {
            TickOutcome::Converged => self.converged += 1,
            TickOutcome::IterationLimit => self.iter_limit += 1,
            TickOutcome::TimeLimit => self.time_limit += 1,
            TickOutcome::SolverFailure => self.failures += 1,
        }
        self.sqp_sum += u64::from(t.sqp_iterations);
        self.qp_sum += u64::from(t.qp_iterations);
    }

    /// A tick whose state was refused: the plant's safe behaviour applies.
    pub fn add_rejected_state(&mut self) {
        self.ticks += 1;
        self.rejected += 1;
        self.fallback += 1;
        self.hover += 1;
    }

    /// The metrics so far.
    pub fn finish(&self, scenario: &str) -> Metrics {
        let mut ms = self.solve_ms.clone();
        let per_tick = |sum: u64| {
            if self.ticks == 0 {
                0.0
            } else {
                sum as f64 / self.ticks as f64
            }
        };
        Metrics {
            scenario: scenario.to_string(),
            ticks: self.ticks,
            duration_s: self.last_t,
            rmse_pos_m: if self.err_samples == 0 {
                0.0
            } else {
                (self.sq_err_sum / self.err_samples as f64).sqrt()
            },
            max_pos_err_m: self.max_err,
            min_clearance_m: self.min_clearance.is_finite().then_some(self.min_clearance),
            safety_radius_m: self.safety_radius_m,
            safety_violations: self.violations,
            solve_ms: SolveTimes::from_samples(&mut ms),
            fallback_ticks: self.fallback,
            hover_ticks: self.hover,
            solver_failures: self.failures,
            converged_ticks: self.converged,
            iteration_limit_ticks: self.iter_limit,
            time_limit_ticks: self.time_limit,
            sqp_iterations_mean: per_tick(self.sqp_sum),
            qp_iterations_mean: per_tick(self.qp_sum),
            rejected_states: self.rejected,
            control_loop_latency_ms: None,
        }
    }
}

impl Metrics {
    /// A summary a person reads.
    pub fn summary(&self) -> String {
        let clearance = self
            .min_clearance_m
            .map_or("no obstacles".to_string(), |c| format!("{c:.3} m"));
        let latency = self.control_loop_latency_ms.map_or(String::new(), |l| {
            format!(
                "\nloop latency  p50 {:.3} ms   p99 {:.3} ms   max {:.3} ms   (state published -> command at the plant, {} commands)",
                l.p50, l.p99, l.max, l.commands
            )
        });
        format!(
            "scenario {name}: {ticks} ticks, {dur:.1} s simulated\n\
             tracking      rmse {rmse:.4} m   max {max:.4} m   (t >= window start)\n\
             safety        min clearance {clearance}   violations {viol} (r_safe {rs:.2} m)\n\
             solve time    p50 {p50:.3} ms   p99 {p99:.3} ms   max {smax:.3} ms   mean {mean:.3} ms\n\
             ticks         converged {conv}   iteration-limit {il}   time-limit {tl}   solver failures {fail}\n\
             commands      fallback {fb}   hover {hov}   rejected states {rej}\n\
             iterations    SQP {sqp:.2} / tick   interior-point {qp:.1} / tick{latency}",
            name = self.scenario,
            ticks = self.ticks,
            dur = self.duration_s,
            rmse = self.rmse_pos_m,
            max = self.max_pos_err_m,
            viol = self.safety_violations,
            rs = self.safety_radius_m,
            p50 = self.solve_ms.p50,
            p99 = self.solve_ms.p99,
            smax = self.solve_ms.max,
            mean = self.solve_ms.mean,
            conv = self.converged_ticks,
            il = self.iteration_limit_ticks,
            tl = self.time_limit_ticks,
            fail = self.solver_failures,
            fb = self.fallback_ticks,
            hov = self.hover_ticks,
            rej = self.rejected_states,
            sqp = self.sqp_iterations_mean,
            qp = self.qp_iterations_mean,
        )
    }
}
