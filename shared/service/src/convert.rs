//! Messages ⇄ numerics, in one place: obstacle sets to the NMPC's estimates, the NMPC's
//! outcome to telemetry and command messages, and back (for metrics from logs).

use hexa_msgs::{
    CommandMode, ControllerTelemetry, Obstacle, ObstacleSet, SolveOutcome, VelocityCommand,
};
use hexa_nmpc::{ObstacleEstimate, Telemetry, TickOutcome};

/// The NMPC's view of an obstacle set (positions refer to the set's stamp). `inflate_m` grows
/// every radius (a margin for stale data).
pub fn estimates(set: &ObstacleSet, inflate_m: f64, out: &mut Vec<ObstacleEstimate>) {
    out.clear();
    out.extend(set.as_slice().iter().map(|o| ObstacleEstimate {
        id: o.id,
        position: o.position,
        velocity: o.velocity,
        radius: o.radius + inflate_m,
        stamp_s: Some(set.stamp_s),
    }));
}

/// A message obstacle from the NMPC's view.
pub fn obstacle(e: &ObstacleEstimate) -> Obstacle {
    Obstacle {
        id: e.id,
        reserved: 0,
        position: e.position,
        velocity: e.velocity,
        radius: e.radius,
    }
}

/// The message code of a command mode.
pub fn mode(m: hexa_nmpc::CommandMode) -> CommandMode {
    match m {
        hexa_nmpc::CommandMode::Tracking => CommandMode::Tracking,
        hexa_nmpc::CommandMode::Fallback => CommandMode::Fallback,
        hexa_nmpc::CommandMode::Hover => CommandMode::Hover,
    }
}

/// The NMPC's command mode of a message code.
pub fn nmpc_mode(m: CommandMode) -> hexa_nmpc::CommandMode {
    match m {
        CommandMode::Tracking => hexa_nmpc::CommandMode::Tracking,
        CommandMode::Fallback => hexa_nmpc::CommandMode::Fallback,
        CommandMode::Hover => hexa_nmpc::CommandMode::Hover,
    }
}

/// The message outcome of an NMPC outcome.
pub fn outcome(o: TickOutcome) -> SolveOutcome {
    match o {
        TickOutcome::Converged => SolveOutcome::Converged,
        TickOutcome::IterationLimit => SolveOutcome::IterationLimit,
        TickOutcome::TimeLimit => SolveOutcome::TimeLimit,
        TickOutcome::SolverFailure => SolveOutcome::SolverFailure,
    }
}

/// Telemetry message fields from one tick.
pub struct TickMeta {
    /// State time \[s\].
    pub stamp_s: f64,
    /// Telemetry sequence number.
    pub seq: u64,
    /// The state's sequence number.
    pub state_seq: u64,
    /// Age of the obstacle data \[s\].
    pub obstacle_age_s: f64,
    /// Degraded (stale obstacles).
    pub degraded: bool,
}

/// The telemetry message of a tick.
pub fn telemetry(t: &Telemetry, meta: &TickMeta) -> ControllerTelemetry {
    ControllerTelemetry {
        stamp_s: meta.stamp_s,
        wall_ns: hexa_msgs::wall_ns(),
        seq: meta.seq,
        state_seq: meta.state_seq,
        solve_time_s: t.solve_time_s,
        cost: t.cost,
        max_slack: t.max_slack,
        constraint_violation: t.constraint_violation,
        min_predicted_clearance: t.min_predicted_clearance.min(1e9),
        primal_residual: t.primal_residual,
        dual_residual: t.dual_residual,
        obstacle_age_s: meta.obstacle_age_s,
        outcome: outcome(t.outcome).code(),
        mode: mode(t.mode).code(),
        sqp_iterations: t.sqp_iterations,
        qp_iterations: t.qp_iterations,
        qp_failures: t.qp_failures,
        obstacles_considered: t.obstacles_considered,
        degraded: u32::from(meta.degraded),
        reserved: 0,
    }
}

/// The telemetry message of a tick whose state was refused (non-finite or stale): outcome
/// `StateRefused`, mode hover, no solve.
pub fn refused_telemetry(meta: &TickMeta) -> ControllerTelemetry {
    let none = Telemetry::without_solve(TickOutcome::SolverFailure, hexa_nmpc::CommandMode::Hover);
    ControllerTelemetry {
        outcome: SolveOutcome::StateRefused.code(),
        mode: CommandMode::Hover.code(),
        ..telemetry(&none, meta)
    }
}

/// The NMPC telemetry of a logged message (`None` for a refused state).
pub fn from_telemetry(m: &ControllerTelemetry) -> Option<Telemetry> {
    let outcome = match m.outcome().ok()? {
        SolveOutcome::Converged => TickOutcome::Converged,
        SolveOutcome::IterationLimit => TickOutcome::IterationLimit,
        SolveOutcome::TimeLimit => TickOutcome::TimeLimit,
        SolveOutcome::SolverFailure => TickOutcome::SolverFailure,
        SolveOutcome::StateRefused => return None,
    };
    Some(Telemetry {
        outcome,
        mode: nmpc_mode(CommandMode::from_code(m.mode).ok()?),
        solve_time_s: m.solve_time_s,
        sqp_iterations: m.sqp_iterations,
        qp_iterations: m.qp_iterations,
        qp_failures: m.qp_failures,
        cost: m.cost,
        max_slack: m.max_slack,
        constraint_violation: m.constraint_violation,
        min_predicted_clearance: m.min_predicted_clearance,
        primal_residual: m.primal_residual,
        dual_residual: m.dual_residual,
        min_step: 1.0,
        obstacles_considered: m.obstacles_considered,
        obstacles_rejected: 0,
    })
}

/// A command message.
pub fn command(
    u: [f64; 4],
    mode: CommandMode,
    seq: u64,
    stamp_s: f64,
    state_seq: u64,
    state_wall_ns: u64,
) -> VelocityCommand {
    VelocityCommand {
        stamp_s,
        wall_ns: hexa_msgs::wall_ns(),
        seq,
        state_seq,
        state_wall_ns,
        u,
        mode: mode.code(),
        reserved: 0,
    }
}
