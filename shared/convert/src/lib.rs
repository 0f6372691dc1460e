//! Messages ⇄ numerics, in one place: obstacle sets to the NMPC's estimates, the NMPC's
//! outcome to telemetry and command messages, and back (for metrics from logs), and a
//! flight's states and commands as a system-identification data set ([`dataset`]).
//!
//! The one crate where the two pillars meet: it depends on the message types and the NMPC and
//! on nothing that does I/O, so the services, `hexa sim`'s log writer and the reports convert
//! the same way without pulling in a transport.
//!
//! Contract: [`from_telemetry`] inverts [`telemetry`] on every figure a message carries
//! (a predicted clearance beyond 1e9 m, "no obstacle", is carried as 1e9; `min_step` and
//! `obstacles_rejected`, which a message has no room for, come back as 1 and 0), and a
//! refused state ([`refused_telemetry`]) reads back as `None`.

#![warn(missing_docs)]

mod dataset;

pub use dataset::{DatasetError, StateSource, dataset};

use hexa_msgs::{
    CommandMode, ControllerTelemetry, Obstacle, ObstacleSet, PLAN_CAPACITY, SolveOutcome,
    VelocityCommand,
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
        acceleration: [0.0; 3],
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
#[derive(Debug, Clone, Copy, PartialEq)]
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
        margin_m: t.margin_m,
        sides_tried: t.sides_tried,
        side_switched: u32::from(t.side_switched),
        dead_time_samples: t.dead_time_samples,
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
        margin_m: m.margin_m,
        sides_tried: m.sides_tried,
        side_switched: m.side_switched != 0,
        dead_time_samples: m.dead_time_samples,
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
    source: u32,
) -> VelocityCommand {
    VelocityCommand {
        stamp_s,
        wall_ns: hexa_msgs::wall_ns(),
        seq,
        state_seq,
        state_wall_ns,
        u,
        mode: mode.code(),
        source,
    }
}

/// The plan message of an NMPC plan whose states are `sample_time_s` apart, stamped with the
/// plan's start time (`meta` gives the sequence numbers): each state's position, or every
/// `stride`-th state when the horizon has more points than a message carries (`dt_s` is then
/// `stride · sample_time_s`, and the message ends up to `stride − 1` samples before the
/// horizon does). `None` when a position, `sample_time_s` or `radius_m` is not finite or is
/// negative.
pub fn plan(
    plan: &hexa_nmpc::Plan,
    meta: &TickMeta,
    sample_time_s: f64,
    radius_m: f64,
) -> Option<hexa_msgs::Plan> {
    let stride = plan.x.len().div_ceil(PLAN_CAPACITY).max(1);
    let positions: Vec<[f64; 3]> = plan
        .x
        .iter()
        .step_by(stride)
        .map(|x| [x[0], x[1], x[2]])
        .collect();
    let msg = hexa_msgs::Plan::new(
        plan.t0_s,
        meta.seq,
        meta.state_seq,
        sample_time_s * stride as f64,
        radius_m,
        &positions,
    )
    .ok()?;
    msg.problem().is_none().then_some(msg)
}

/// The plan a vehicle of a fleet announces after its tick at `t`: `tick_plan`, the plan that
/// tick made ([`hexa_nmpc::Nmpc::plan_made_at`]), as [`plan`] turns it — stamped with its own
/// start, which is later than `t` by the dead time the tick compensated; otherwise (the tick
/// failed or was refused) one point where the vehicle is, `here`, stamped `t`, so the others
/// keep out of a vehicle that is hovering. `None` only when `here` or `radius_m` is not a
/// finite, usable value.
pub fn announced_plan(
    tick_plan: Option<&hexa_nmpc::Plan>,
    here: [f64; 3],
    meta: &TickMeta,
    sample_time_s: f64,
    radius_m: f64,
) -> Option<hexa_msgs::Plan> {
    tick_plan
        .and_then(|p| plan(p, meta, sample_time_s, radius_m))
        .or_else(|| {
            let msg = hexa_msgs::Plan::new(
                meta.stamp_s,
                meta.seq,
                meta.state_seq,
                sample_time_s,
                radius_m,
                &[here],
            )
            .ok()?;
            msg.problem().is_none().then_some(msg)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_plan_is_thinned_to_the_capacity_and_a_bad_one_withheld() {
        let mut p = hexa_nmpc::Plan::zeros(200);
        p.t0_s = 12.5;
        for (k, x) in p.x.iter_mut().enumerate() {
            x[0] = k as f64;
        }
        let m = plan(&p, &meta(), 0.1, 0.3).expect("a finite plan");
        assert!(m.count as usize <= PLAN_CAPACITY);
        let stride = 201usize.div_ceil(PLAN_CAPACITY);
        assert!((m.dt_s - 0.1 * stride as f64).abs() < 1e-12);
        assert_eq!(m.as_slice()[1][0], stride as f64);
        let last = m.as_slice().last().map_or(0.0, |p| p[0]);
        assert!(
            200.0 - last < stride as f64,
            "ends within a stride of the horizon: {last}"
        );
        assert_eq!(
            (m.stamp_s, m.seq, m.state_seq, m.radius_m),
            (12.5, 7, 9, 0.3)
        );
        let short = hexa_nmpc::Plan::zeros(20);
        assert_eq!(plan(&short, &meta(), 0.1, 0.0).map(|m| m.count), Some(21));
        p.x[0][2] = f64::NAN;
        assert!(plan(&p, &meta(), 0.1, 0.3).is_none());
    }

    fn meta() -> TickMeta {
        TickMeta {
            stamp_s: 12.3,
            seq: 7,
            state_seq: 9,
            obstacle_age_s: 0.05,
            degraded: true,
        }
    }

    #[test]
    fn telemetry_reads_back_as_it_was_sent() {
        let outcomes = [
            TickOutcome::Converged,
            TickOutcome::IterationLimit,
            TickOutcome::TimeLimit,
            TickOutcome::SolverFailure,
        ];
        let modes = [
            hexa_nmpc::CommandMode::Tracking,
            hexa_nmpc::CommandMode::Fallback,
            hexa_nmpc::CommandMode::Hover,
        ];
        for (i, (&outcome, &mode)) in outcomes.iter().zip(modes.iter().cycle()).enumerate() {
            let sent = Telemetry {
                outcome,
                mode,
                solve_time_s: 1e-3 * i as f64,
                sqp_iterations: 2,
                qp_iterations: 11 + i as u32,
                qp_failures: i as u32,
                cost: 3.5,
                max_slack: 0.01,
                constraint_violation: 1e-7,
                min_predicted_clearance: if i == 0 { f64::INFINITY } else { 0.42 },
                primal_residual: 1e-9,
                dual_residual: 2e-9,
                min_step: 1.0,
                obstacles_considered: 3,
                obstacles_rejected: 0,
                margin_m: 0.05,
                sides_tried: i as u32,
                side_switched: i % 2 == 1,
                dead_time_samples: 2,
            };
            let message = telemetry(&sent, &meta());
            assert_eq!(
                (message.seq, message.state_seq, message.degraded),
                (7, 9, 1)
            );
            let back = from_telemetry(&message).expect("a solved tick");
            let expected = Telemetry {
                min_predicted_clearance: sent.min_predicted_clearance.min(1e9),
                ..sent
            };
            assert_eq!(back, expected);
        }
    }

    #[test]
    fn a_refused_state_reads_back_as_none() {
        let m = refused_telemetry(&meta());
        assert_eq!(m.outcome, SolveOutcome::StateRefused.code());
        assert_eq!(m.mode, CommandMode::Hover.code());
        assert_eq!(from_telemetry(&m), None);
    }

    #[test]
    fn obstacles_keep_their_fields_and_grow_by_the_margin() {
        let o = Obstacle {
            id: 4,
            reserved: 0,
            position: [1.0, 2.0, 3.0],
            velocity: [0.1, 0.0, -0.1],
            radius: 0.3,
        };
        let set = ObstacleSet::from_slice(5.0, 1, &[o]).expect("one obstacle fits");
        let mut out = Vec::new();
        estimates(&set, 0.2, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(
            (out[0].id, out[0].position, out[0].velocity),
            (4, o.position, o.velocity)
        );
        assert!((out[0].radius - 0.5).abs() < 1e-15);
        assert_eq!(out[0].stamp_s, Some(5.0));
        let back = obstacle(&ObstacleEstimate {
            radius: 0.3,
            ..out[0]
        });
        assert_eq!(back, o);
    }

    #[test]
    fn modes_map_both_ways() {
        for m in [
            CommandMode::Tracking,
            CommandMode::Fallback,
            CommandMode::Hover,
        ] {
            assert_eq!(mode(nmpc_mode(m)), m);
        }
    }
}
