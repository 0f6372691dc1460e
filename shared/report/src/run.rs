//! One logged run, as the figures need it: series over time taken from the log, the
//! scenario's reference and true obstacles at the same instants, and the run's metrics.

use crate::ReportError;
use crate::metrics::metrics_from_log;
use hexa_log::Log;
use hexa_msgs::{CommandMode, SolveOutcome};
use hexa_scenario::ScenarioFile;
use hexa_sim::Metrics;
use std::path::{Path, PathBuf};

/// Where the scenario of a run comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunSource {
    /// The log's own `hexa.scenario` metadata.
    Embedded,
    /// A scenario file given by the user (for logs that do not record theirs).
    File(PathBuf),
}

/// A true-state sample with the reference at its instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Time \[s\].
    pub t_s: f64,
    /// Position `[x, y, z]` \[m\].
    pub p: [f64; 3],
    /// Heading ψ \[rad\].
    pub psi: f64,
    /// Reference pose `[x, y, z, ψ]`.
    pub reference: [f64; 4],
}

/// One control tick: the command sent and the controller's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickSample {
    /// State time \[s\].
    pub t_s: f64,
    /// The command `[u_l, u_m, u_n, u_ω]`, if one was logged for this tick.
    pub command: Option<[f64; 4]>,
    /// Whole-tick solve time \[ms\].
    pub solve_ms: f64,
    /// SQP iterations.
    pub sqp_iterations: u32,
    /// Interior-point iterations.
    pub qp_iterations: u32,
    /// The command was not the fresh plan's (fallback, hover, or the state was refused).
    pub not_tracking: bool,
    /// The controller was in degraded mode (stale obstacles).
    pub degraded: bool,
}

/// An obstacle's true path at the path samples' instants.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleTrack {
    /// Identifier.
    pub id: u32,
    /// Radius \[m\].
    pub radius: f64,
    /// Centre at each path sample.
    pub centre: Vec<[f64; 3]>,
    /// Distance from the vehicle to the surface at each path sample \[m\].
    pub clearance: Vec<f64>,
}

impl ObstacleTrack {
    /// The index of the closest approach.
    pub fn closest(&self) -> usize {
        self.clearance
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |(i, _)| i)
    }
}

/// A run ready to be drawn.
#[derive(Debug, Clone)]
pub struct Run {
    /// Label in legends and tables (the log's folder or file name).
    pub label: String,
    /// The log file.
    pub log_path: PathBuf,
    /// The scenario it flew.
    pub spec: ScenarioFile,
    /// Its metrics.
    pub metrics: Metrics,
    /// True states with the reference (every plant substep).
    pub path: Vec<PathSample>,
    /// Control ticks in time order.
    pub ticks: Vec<TickSample>,
    /// Obstacles' true paths.
    pub obstacles: Vec<ObstacleTrack>,
    /// Messages per topic in the log.
    pub counts: std::collections::BTreeMap<String, u64>,
    /// The log ended without its summary (the writer was killed).
    pub truncated: bool,
    /// Every service's heartbeats (their counters, for the services table).
    pub health: Vec<hexa_msgs::Health>,
}

impl Run {
    /// Reads the log at `log_path` (with the files a restarted logger wrote beside it, see
    /// [`hexa_log::read_run_logs`]) and the scenario from `source`.
    pub fn load(log_path: &Path, source: &RunSource) -> Result<Self, ReportError> {
        let log = hexa_log::read_run_logs(log_path)?;
        let spec = scenario(&log, log_path, source)?;
        if log.true_state.is_empty() {
            return Err(ReportError::Empty(log_path.to_path_buf()));
        }
        let metrics = metrics_from_log(&spec, &log);
        Ok(Self::from_log(log_path, spec, metrics, &log))
    }

    pub(crate) fn from_log(
        log_path: &Path,
        spec: ScenarioFile,
        metrics: Metrics,
        log: &Log,
    ) -> Self {
        let path: Vec<PathSample> = log
            .true_state
            .iter()
            .map(|s| {
                let r = spec.reference.pose_at(s.stamp_s);
                PathSample {
                    t_s: s.stamp_s,
                    p: [s.x[0], s.x[1], s.x[2]],
                    psi: s.x[3],
                    reference: [r[0], r[1], r[2], r[3]],
                }
            })
            .collect();
        let obstacles = spec
            .obstacles
            .iter()
            .map(|o| {
                let (mut centre, mut clearance) = (Vec::new(), Vec::new());
                let mut radius = 0.0;
                for s in &path {
                    let e = o.estimate_at(s.t_s);
                    radius = e.radius;
                    let d = (0..3)
                        .map(|i| (s.p[i] - e.position[i]).powi(2))
                        .sum::<f64>();
                    centre.push(e.position);
                    clearance.push(d.sqrt() - e.radius);
                }
                ObstacleTrack {
                    id: o.estimate_at(0.0).id,
                    radius,
                    centre,
                    clearance,
                }
            })
            .collect();
        // Commands by state sequence number: each tick's telemetry names the state it answered.
        let commands: std::collections::HashMap<u64, [f64; 4]> =
            log.command.iter().map(|c| (c.state_seq, c.u)).collect();
        let mut ticks: Vec<TickSample> = log
            .telemetry
            .iter()
            .map(|t| {
                let refused = t.outcome() == Ok(SolveOutcome::StateRefused);
                let tracking = CommandMode::from_code(t.mode) == Ok(CommandMode::Tracking);
                TickSample {
                    t_s: t.stamp_s,
                    command: commands.get(&t.state_seq).copied(),
                    solve_ms: t.solve_time_s * 1e3,
                    sqp_iterations: t.sqp_iterations,
                    qp_iterations: t.qp_iterations,
                    not_tracking: refused || !tracking,
                    degraded: t.degraded != 0,
                }
            })
            .collect();
        ticks.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let label = log_path
            .parent()
            .and_then(|d| d.file_name())
            .filter(|_| log_path.file_name().is_some_and(|f| f == "log.mcap"))
            .or_else(|| log_path.file_stem())
            .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned());
        Self {
            label,
            log_path: log_path.to_path_buf(),
            spec,
            metrics,
            path,
            ticks,
            obstacles,
            counts: log.counts.clone(),
            truncated: !log.complete,
            health: log.health.clone(),
        }
    }

    /// Every `stride`-th path sample (and the last), so a figure stays light.
    pub fn path_decimated(&self, max_points: usize) -> Vec<PathSample> {
        decimate(&self.path, max_points)
    }
}

/// Every `⌈len / max⌉`-th element and the last.
pub(crate) fn decimate<T: Copy>(v: &[T], max_points: usize) -> Vec<T> {
    let stride = v.len().div_ceil(max_points.max(1)).max(1);
    let mut out: Vec<T> = v.iter().step_by(stride).copied().collect();
    if let Some(&last) = v.last()
        && !(v.len() - 1).is_multiple_of(stride)
    {
        out.push(last);
    }
    out
}

pub(crate) fn scenario(
    log: &Log,
    log_path: &Path,
    source: &RunSource,
) -> Result<ScenarioFile, ReportError> {
    let (origin, text) = match source {
        RunSource::File(p) => (
            p.display().to_string(),
            std::fs::read_to_string(p).map_err(|e| ReportError::Scenario {
                origin: p.display().to_string(),
                message: e.to_string(),
            })?,
        ),
        RunSource::Embedded => {
            let (path, text) = log
                .scenario()
                .ok_or_else(|| ReportError::NoScenario(log_path.to_path_buf()))?;
            (
                format!("{path} (recorded in {})", log_path.display()),
                text.to_string(),
            )
        }
    };
    toml::from_str(&text).map_err(|e| ReportError::Scenario {
        origin,
        message: e.to_string(),
    })
}
