//! A log as CSV: one file per topic of [`TopicName::ALL`], columns documented by
//! [`columns`] (and in the `COLUMNS.md` written beside the files).

use crate::ReportError;
use hexa_log::Log;
use hexa_msgs::{
    CommandMode, HealthState, ServiceKind, SolveOutcome, StateSource, TopicName, VehicleState,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A topic's CSV columns with their meaning (the file is `<topic>.csv`).
pub fn columns(topic: TopicName) -> &'static [(&'static str, &'static str)] {
    match topic {
        TopicName::State | TopicName::TrueState => STATE_COLUMNS,
        TopicName::Command => COMMAND_COLUMNS,
        TopicName::Obstacles => OBSTACLE_COLUMNS,
        TopicName::Telemetry => TELEMETRY_COLUMNS,
        TopicName::Health => HEALTH_COLUMNS,
        TopicName::Plan => PLAN_COLUMNS,
    }
}

const PLAN_COLUMNS: &[(&str, &str)] = &[
    (
        "stamp_s",
        "simulated time of the state the plan starts from [s]",
    ),
    ("wall_ns", "publication wall time [ns since the epoch]"),
    ("seq", "plan sequence number"),
    ("state_seq", "sequence number of the state it starts from"),
    ("k", "point index (0: the state the plan starts from)"),
    ("t_s", "simulated time of the point: stamp_s + k dt_s [s]"),
    ("x", "planned position east [m]"),
    ("y", "planned position north [m]"),
    ("z", "planned position up [m]"),
    ("radius_m", "the vehicle's radius [m]"),
];

const COMMAND_COLUMNS: &[(&str, &str)] = &[
    (
        "stamp_s",
        "simulated time of the state this command answers [s]",
    ),
    ("wall_ns", "publication wall time [ns since the epoch]"),
    ("seq", "command sequence number"),
    ("state_seq", "sequence number of the state it answers"),
    ("u_l", "forward velocity command [m/s]"),
    ("u_m", "lateral velocity command [m/s]"),
    ("u_n", "vertical velocity command [m/s]"),
    ("u_omega", "yaw-rate command [rad/s]"),
    ("mode", "Tracking | Fallback | Hover"),
];

const OBSTACLE_COLUMNS: &[(&str, &str)] = &[
    ("stamp_s", "simulated time of the measurement [s]"),
    ("wall_ns", "publication wall time [ns since the epoch]"),
    ("seq", "message sequence number"),
    ("id", "obstacle id (one row per obstacle per message)"),
    ("x", "centre x [m]"),
    ("y", "centre y [m]"),
    ("z", "centre z [m]"),
    ("vx", "velocity x [m/s]"),
    ("vy", "velocity y [m/s]"),
    ("vz", "velocity z [m/s]"),
    ("radius", "radius [m]"),
];

const TELEMETRY_COLUMNS: &[(&str, &str)] = &[
    ("stamp_s", "simulated time of the state [s]"),
    ("wall_ns", "publication wall time [ns since the epoch]"),
    ("seq", "telemetry sequence number"),
    ("state_seq", "sequence number of the state"),
    ("solve_ms", "whole NMPC tick wall time [ms]"),
    ("cost", "objective of the plan"),
    ("max_slack", "largest obstacle slack [m]"),
    (
        "constraint_violation",
        "largest clearance shortfall of the plan [m]",
    ),
    (
        "min_predicted_clearance",
        "smallest predicted clearance [m] (1e9 without obstacles)",
    ),
    ("primal_residual", "nonlinear constraint residual"),
    ("dual_residual", "Lagrangian-gradient residual"),
    ("obstacle_age_s", "age of the obstacle data used [s]"),
    (
        "outcome",
        "Converged | IterationLimit | TimeLimit | SolverFailure | StateRefused",
    ),
    ("mode", "Tracking | Fallback | Hover (the command sent)"),
    ("sqp_iterations", "SQP iterations"),
    ("qp_iterations", "interior-point iterations"),
    ("qp_failures", "QPs that failed"),
    ("obstacles_considered", "obstacles in the QP's slots"),
    ("degraded", "1 when running degraded (stale obstacles)"),
    (
        "margin_m",
        "margin planned beyond r_i + r_safe at the first stage [m]",
    ),
    ("sides_tried", "other sides of an obstacle tried"),
    (
        "side_switched",
        "1 when the plan passes an obstacle on another side than its warm start",
    ),
    (
        "dead_time_samples",
        "command dead time compensated [samples]",
    ),
];

const HEALTH_COLUMNS: &[(&str, &str)] = &[
    ("stamp_s", "simulated time [s]"),
    ("wall_ns", "publication wall time [ns since the epoch]"),
    ("seq", "heartbeat sequence number"),
    (
        "service",
        "PlantSim | ObstacleGen | Controller | Logger | Bridge | ...",
    ),
    ("state", "Ok | Degraded | Failsafe | ..."),
    ("pid", "process id"),
    (
        "vehicle_mode",
        "the vehicle's mode per its autopilot: Manual | Hold | Offboard | ... (None: not a vehicle's health)",
    ),
    (
        "vehicle_armed",
        "1 when the autopilot reports the vehicle armed",
    ),
    ("received", "messages received on all subscriptions"),
    ("malformed", "messages dropped as malformed"),
    ("gaps", "messages missing by sequence gaps"),
    ("published", "messages published"),
    (
        "command_sources",
        "distinct command sources seen (services that take commands)",
    ),
    (
        "refused",
        "inputs refused for their values (non-finite, a command beyond its envelope)",
    ),
    (
        "clamped",
        "commands bounded to the vehicle's input and rate limits",
    ),
    (
        "foreign",
        "commands from a source other than the one in control (ignored)",
    ),
    (
        "readers_given_up",
        "subscribers this process's lossless publishers gave up waiting for (stopped or dead readers)",
    ),
    (
        "loop_latency_samples",
        "plant only: commands whose control-loop latency (state published -> command received) was measured so far; 0 elsewhere",
    ),
    ("loop_latency_p50_ms", "plant only: its median so far [ms]"),
    (
        "loop_latency_p99_ms",
        "plant only: its 99th percentile so far [ms]",
    ),
    ("loop_latency_max_ms", "plant only: its largest so far [ms]"),
    ("loop_latency_mean_ms", "plant only: its mean so far [ms]"),
];

const STATE_COLUMNS: &[(&str, &str)] = &[
    ("stamp_s", "simulated time [s]"),
    ("wall_ns", "publication wall time [ns since the epoch]"),
    ("seq", "sequence number"),
    ("x", "position x [m]"),
    ("y", "position y [m]"),
    ("z", "position z [m]"),
    ("psi", "heading [rad]"),
    ("mu_l", "forward velocity (body) [m/s]"),
    ("mu_m", "lateral velocity (body) [m/s]"),
    ("mu_n", "vertical velocity [m/s]"),
    ("omega", "yaw rate [rad/s]"),
    ("source", "Measured | True | ..."),
];

fn name<T: std::fmt::Debug, E>(r: Result<T, E>) -> String {
    r.map_or_else(|_| "unknown".to_string(), |v| format!("{v:?}"))
}

/// Appends one CSV row to `b`: `cells` as they display, comma-separated, then a newline.
fn row(b: &mut String, cells: &[&dyn std::fmt::Display]) {
    for (i, cell) in cells.iter().enumerate() {
        if i > 0 {
            b.push(',');
        }
        let _ = write!(b, "{cell}");
    }
    b.push('\n');
}

fn header(topic: TopicName) -> String {
    let mut h = columns(topic)
        .iter()
        .map(|(c, _)| *c)
        .collect::<Vec<_>>()
        .join(",");
    h.push('\n');
    h
}

/// Writes `log` as `dir/<topic>.csv` (every topic of [`TopicName::ALL`], header row first)
/// and `dir/COLUMNS.md`; returns the files. Floats are written so they read back exactly.
pub fn export_csv(log: &Log, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(ReportError::write(dir))?;
    let mut files = Vec::new();
    for topic in TopicName::ALL {
        let path = dir.join(format!("{topic}.csv"));
        std::fs::write(&path, header(topic) + &rows(log, topic))
            .map_err(ReportError::write(&path))?;
        files.push(path);
    }
    let mut doc = String::from(
        "# Columns of the exported CSV files\n\nOne file per topic; the first row names the columns.\n",
    );
    for topic in TopicName::ALL {
        let _ = writeln!(doc, "\n## {topic}.csv\n\n| column | meaning |\n|---|---|");
        for (c, m) in columns(topic) {
            let _ = writeln!(doc, "| `{c}` | {m} |");
        }
    }
    let path = dir.join("COLUMNS.md");
    std::fs::write(&path, doc).map_err(ReportError::write(&path))?;
    files.push(path);
    Ok(files)
}

/// A topic's messages in `log` as CSV rows, in the order of [`columns`].
fn rows(log: &Log, topic: TopicName) -> String {
    match topic {
        TopicName::State => state_rows(&log.state),
        TopicName::TrueState => state_rows(&log.true_state),
        TopicName::Command => command_rows(log),
        TopicName::Obstacles => obstacle_rows(log),
        TopicName::Telemetry => telemetry_rows(log),
        TopicName::Health => health_rows(log),
        TopicName::Plan => plan_rows(log),
    }
}

fn state_rows(states: &[VehicleState]) -> String {
    let mut b = String::new();
    for s in states {
        let _ = write!(b, "{},{},{}", s.stamp_s, s.wall_ns, s.seq);
        for v in s.x {
            let _ = write!(b, ",{v}");
        }
        let _ = writeln!(b, ",{}", name::<StateSource, _>(s.source()));
    }
    b
}

fn command_rows(log: &Log) -> String {
    let mut b = String::new();
    for c in &log.command {
        let _ = write!(b, "{},{},{},{}", c.stamp_s, c.wall_ns, c.seq, c.state_seq);
        for v in c.u {
            let _ = write!(b, ",{v}");
        }
        let _ = writeln!(b, ",{}", name(CommandMode::from_code(c.mode)));
    }
    b
}

fn obstacle_rows(log: &Log) -> String {
    let mut b = String::new();
    for set in &log.obstacles {
        for o in set.as_slice() {
            let [x, y, z] = o.position;
            let [vx, vy, vz] = o.velocity;
            let _ = writeln!(
                b,
                "{},{},{},{},{x},{y},{z},{vx},{vy},{vz},{}",
                set.stamp_s, set.wall_ns, set.seq, o.id, o.radius
            );
        }
    }
    b
}

fn plan_rows(log: &Log) -> String {
    let mut b = String::new();
    for p in &log.plan {
        for (k, [x, y, z]) in p.as_slice().iter().enumerate() {
            let t = p.stamp_s + k as f64 * p.dt_s;
            let _ = writeln!(
                b,
                "{},{},{},{},{k},{t},{x},{y},{z},{}",
                p.stamp_s, p.wall_ns, p.seq, p.state_seq, p.radius_m
            );
        }
    }
    b
}

fn telemetry_rows(log: &Log) -> String {
    let mut b = String::new();
    for t in &log.telemetry {
        row(
            &mut b,
            &[
                &t.stamp_s,
                &t.wall_ns,
                &t.seq,
                &t.state_seq,
                &(t.solve_time_s * 1e3),
                &t.cost,
                &t.max_slack,
                &t.constraint_violation,
                &t.min_predicted_clearance,
                &t.primal_residual,
                &t.dual_residual,
                &t.obstacle_age_s,
                &name::<SolveOutcome, _>(t.outcome()),
                &name(CommandMode::from_code(t.mode)),
                &t.sqp_iterations,
                &t.qp_iterations,
                &t.qp_failures,
                &t.obstacles_considered,
                &t.degraded,
                &t.margin_m,
                &t.sides_tried,
                &t.side_switched,
                &t.dead_time_samples,
            ],
        );
    }
    b
}

fn health_rows(log: &Log) -> String {
    let mut b = String::new();
    for h in &log.health {
        row(
            &mut b,
            &[
                &h.stamp_s,
                &h.wall_ns,
                &h.seq,
                &name::<ServiceKind, _>(h.service()),
                &name(HealthState::from_code(h.state)),
                &h.pid,
                &name(hexa_msgs::VehicleMode::from_code(h.vehicle_mode)),
                &h.vehicle_armed,
                &h.received,
                &h.malformed,
                &h.gaps,
                &h.published,
                &h.command_sources,
                &h.refused,
                &h.clamped,
                &h.foreign,
                &h.readers_given_up,
                &h.loop_latency_samples,
                &h.loop_latency_p50_ms,
                &h.loop_latency_p99_ms,
                &h.loop_latency_max_ms,
                &h.loop_latency_mean_ms,
            ],
        );
    }
    b
}
