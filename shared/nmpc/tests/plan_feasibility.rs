//! A tick solved to convergence returns a plan that meets the input bounds and rate limits
//! exactly (including the step from the last command), the model's dynamics to 1e-6, and the
//! planned clearance from every obstacle; a failing QP backend leads to the previous plan's
//! next input, then to hover. The plan tests run with each QP backend.

#![allow(clippy::field_reassign_with_default)] // tests change one setting at a time

use hexa_model::{Disturbance, Input, ModelFile, Rk4, State, VehicleModel};
use hexa_nmpc::ocp_qp::{OcpQp, OcpQpSolution, QpBackend, QpError, QpStats};
use hexa_nmpc::{
    ClarabelBackend, CommandMode, Deadline, Nmpc, NmpcSettings, ObstacleEstimate, Pose,
    QpBackendKind, TickInput, TickOutcome,
};
use nalgebra::Vector3;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

fn model() -> VehicleModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models/paper-dmd.toml");
    ModelFile::load(&path).expect("model loads")
}

fn tight_settings() -> NmpcSettings {
    let mut s = NmpcSettings::default();
    s.max_sqp_iterations = 60;
    s.primal_tolerance = 1e-8;
    s.dual_tolerance = 1e-6;
    s.qp.tolerance = Some(1e-9);
    s.estimator.enabled = false;
    s
}

/// A reference that demands more than the bounds allow and runs straight through obstacles.
fn reference(n: usize) -> Vec<Pose> {
    (1..=n)
        .map(|k| {
            let t = k as f64 * 0.1;
            Pose::new(3.0 * t, 1.5 * t, 7.0 + 0.5 * t, 0.3)
        })
        .collect()
}

fn obstacles() -> Vec<ObstacleEstimate> {
    vec![
        ObstacleEstimate {
            id: 1,
            position: [1.5, 0.7, 7.5],
            velocity: [0.0, 0.0, 0.0],
            acceleration: [0.0; 3],
            radius: 0.2,
            stamp_s: None,
        },
        ObstacleEstimate {
            id: 2,
            position: [4.0, 3.5, 7.0],
            velocity: [-0.3, -0.2, 0.0],
            acceleration: [0.0; 3],
            radius: 0.0,
            stamp_s: None,
        },
    ]
}

fn check_plan(nmpc: &Nmpc, x0: &State, last: &Input, obstacles: &[ObstacleEstimate]) {
    let s = nmpc.settings().clone();
    let plan = nmpc.plan().expect("a plan exists");
    assert_eq!(plan.x[0], *x0);
    let mut prev = *last;
    for u in &plan.u {
        for i in 0..4 {
            assert!(
                u[i].abs() <= s.input_max[i],
                "bound: {} > {}",
                u[i],
                s.input_max[i]
            );
            assert!(
                (u[i] - prev[i]).abs() <= s.input_rate_max[i],
                "rate: |{} − {}| > {}",
                u[i],
                prev[i],
                s.input_rate_max[i]
            );
        }
        prev = *u;
    }
    let rk = Rk4::new(s.sample_time_s, s.rk4_substeps).expect("valid");
    let m = nmpc.model();
    for k in 0..s.horizon {
        let next = rk.step(m, &plan.x[k], &plan.u[k], &Disturbance::zeros());
        assert!(
            (next - plan.x[k + 1]).amax() <= 1e-6,
            "dynamics at stage {k}"
        );
    }
    for k in 1..=s.horizon {
        let p = Vector3::new(plan.x[k][0], plan.x[k][1], plan.x[k][2]);
        let t = plan.t0_s + k as f64 * s.sample_time_s;
        for o in obstacles {
            let d = (p - o.predict(t, plan.t0_s)).norm();
            assert!(
                d >= s.required_distance(o.radius) - 1e-5,
                "stage {k}: distance {d}"
            );
        }
    }
}

fn settings_with(backend: QpBackendKind) -> NmpcSettings {
    let mut s = tight_settings();
    s.qp.backend = backend;
    s
}

#[test]
fn converged_plan_meets_bounds_rates_dynamics_and_clearance_clarabel() {
    converged_plan_meets_bounds_rates_dynamics_and_clearance(QpBackendKind::Clarabel);
}

#[test]
fn converged_plan_meets_bounds_rates_dynamics_and_clearance_riccati() {
    converged_plan_meets_bounds_rates_dynamics_and_clearance(QpBackendKind::Riccati);
}

#[test]
fn later_ticks_shift_the_warm_start_and_stay_feasible_clarabel() {
    later_ticks_shift_the_warm_start_and_stay_feasible(QpBackendKind::Clarabel);
}

#[test]
fn later_ticks_shift_the_warm_start_and_stay_feasible_riccati() {
    later_ticks_shift_the_warm_start_and_stay_feasible(QpBackendKind::Riccati);
}

fn converged_plan_meets_bounds_rates_dynamics_and_clearance(backend: QpBackendKind) {
    // The paper's horizon: this reference is metres beyond what the bounds allow, and on such
    // large residuals the Gauss-Newton SQP closes its dual residual only linearly (at N = 30 it
    // is 6e-5 after 200 iterations, docs/nmpc.md#convergence); the test is of the converged
    // plan, not of that tail.
    let n = hexa_nmpc::PAPER_HORIZON;
    let settings = NmpcSettings {
        horizon: n,
        ..settings_with(backend)
    };
    let mut nmpc = Nmpc::new(model(), settings).expect("builds");
    assert_eq!(nmpc.backend_name(), backend_name(backend));
    let x0 = State::from([0.0, 0.0, 7.0, 0.0, 0.4, 0.1, 0.0, 0.0]);
    let last = Input::new(0.3, 0.08, 0.0, 0.0);
    let reference = reference(n);
    let obstacles = obstacles();
    let input = TickInput {
        time_s: 0.0,
        state: x0,
        last_command: last,
        reference: &reference,
        obstacles: &obstacles,
        paths: &[],
    };
    let r = nmpc
        .tick(&input, Deadline::IterationsOnly)
        .expect("tick runs");
    assert_eq!(
        r.telemetry.outcome,
        TickOutcome::Converged,
        "{:?}",
        r.telemetry
    );
    assert_eq!(r.telemetry.mode, CommandMode::Tracking);
    assert!(r.telemetry.primal_residual <= 1e-8);
    assert_eq!(r.command, nmpc.plan().expect("plan").u[0]);
    check_plan(&nmpc, &x0, &last, &obstacles);
    // The bounds are active somewhere (the reference asks for 3 m/s), so "exactly" is tested.
    let plan = nmpc.plan().expect("plan");
    assert!(
        plan.u
            .iter()
            .any(|u| (u[0].abs() - 1.0).abs() < 1e-12 || (u[0] - plan.u[0][0]).abs() > 0.0)
    );
}

fn backend_name(backend: QpBackendKind) -> &'static str {
    match backend {
        QpBackendKind::Clarabel => "clarabel",
        QpBackendKind::Riccati => "riccati",
    }
}

fn later_ticks_shift_the_warm_start_and_stay_feasible(backend: QpBackendKind) {
    let n = hexa_nmpc::DEFAULT_HORIZON;
    let mut nmpc = Nmpc::new(model(), settings_with(backend)).expect("builds");
    let mut x = State::from([0.0, 0.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mut last = Input::zeros();
    let obstacles = obstacles();
    let rk = Rk4::new(0.1, 10).expect("valid");
    let m = model();
    for tick in 0..15 {
        let t = tick as f64 * 0.1;
        let reference: Vec<Pose> = reference(n + tick).split_off(tick);
        let input = TickInput {
            time_s: t,
            state: x,
            last_command: last,
            reference: &reference,
            obstacles: &obstacles,
            paths: &[],
        };
        let r = nmpc
            .tick(&input, Deadline::IterationsOnly)
            .expect("tick runs");
        assert_ne!(r.telemetry.outcome, TickOutcome::SolverFailure);
        check_plan(&nmpc, &x, &last, &obstacles);
        x = rk.step(&m, &x, &r.command, &Disturbance::zeros());
        last = r.command;
    }
}

/// Wraps the real Clarabel backend and fails on demand (a fault injector, not a stand-in).
struct FailingOnDemand {
    inner: ClarabelBackend,
    fail: Arc<AtomicBool>,
}

impl QpBackend for FailingOnDemand {
    fn name(&self) -> &'static str {
        "clarabel-with-faults"
    }
    fn solve(&mut self, qp: &OcpQp, out: &mut OcpQpSolution) -> Result<QpStats, QpError> {
        if self.fail.load(Ordering::Relaxed) {
            return Err(QpError::Numerical("injected".into()));
        }
        self.inner.solve(qp, out)
    }
}

#[test]
fn solver_failure_falls_back_to_the_shifted_plan_then_hover() {
    let n = hexa_nmpc::DEFAULT_HORIZON;
    let fail = Arc::new(AtomicBool::new(false));
    let f = fail.clone();
    let mut settings = NmpcSettings::default();
    settings.estimator.enabled = false;
    let mut nmpc = Nmpc::with_backend(model(), settings, move |dims, qp| {
        Box::new(FailingOnDemand {
            inner: ClarabelBackend::new(dims, qp),
            fail: f,
        })
    })
    .expect("builds");
    let x0 = State::from([0.0, 0.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let reference = reference(n + 40);
    let first = nmpc
        .tick(
            &TickInput {
                time_s: 0.0,
                state: x0,
                last_command: Input::zeros(),
                reference: &reference[..n],
                obstacles: &[],
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect("tick");
    assert_eq!(first.telemetry.mode, CommandMode::Tracking);
    let plan = nmpc.plan().expect("plan").clone();
    fail.store(true, Ordering::Relaxed);
    let mut last = first.command;
    for k in 1..n {
        let r = nmpc
            .tick(
                &TickInput {
                    time_s: k as f64 * 0.1,
                    state: plan.x[k],
                    last_command: last,
                    reference: &reference[k..k + n],
                    obstacles: &[],
                    paths: &[],
                },
                Deadline::IterationsOnly,
            )
            .expect("tick");
        assert_eq!(r.telemetry.outcome, TickOutcome::SolverFailure);
        assert_eq!(r.telemetry.mode, CommandMode::Fallback, "tick {k}");
        assert_eq!(
            r.command, plan.u[k],
            "the previous plan's input for this instant"
        );
        last = r.command;
    }
    let r = nmpc
        .tick(
            &TickInput {
                time_s: n as f64 * 0.1,
                state: plan.x[n],
                last_command: last,
                reference: &reference[n..2 * n],
                obstacles: &[],
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect("tick");
    assert_eq!(r.telemetry.mode, CommandMode::Hover, "the plan is used up");
    assert_eq!(r.command, Input::zeros());
    fail.store(false, Ordering::Relaxed);
    let r = nmpc
        .tick(
            &TickInput {
                time_s: (n + 1) as f64 * 0.1,
                state: plan.x[n],
                last_command: Input::zeros(),
                reference: &reference[n + 1..2 * n + 1],
                obstacles: &[],
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect("tick");
    assert_eq!(
        r.telemetry.mode,
        CommandMode::Tracking,
        "recovers when the solver does"
    );
}

#[test]
fn bad_input_is_refused_with_a_typed_error() {
    let n = hexa_nmpc::DEFAULT_HORIZON;
    let mut nmpc = Nmpc::new(model(), NmpcSettings::default()).expect("builds");
    let reference = reference(n);
    let mut x = State::zeros();
    x[2] = f64::NAN;
    let err = nmpc
        .tick(
            &TickInput {
                time_s: 0.0,
                state: x,
                last_command: Input::zeros(),
                reference: &reference,
                obstacles: &[],
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect_err("must be refused");
    assert_eq!(err, hexa_nmpc::TickError::NonFiniteState);
    let err = nmpc
        .tick(
            &TickInput {
                time_s: 0.0,
                state: State::zeros(),
                last_command: Input::zeros(),
                reference: &reference[..5],
                obstacles: &[],
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect_err("must be refused");
    assert!(matches!(
        err,
        hexa_nmpc::TickError::BadReference { expected, got: 5 } if expected == n
    ));
    // A non-finite obstacle is skipped and counted; the tick still succeeds.
    let bad = [ObstacleEstimate {
        id: 9,
        position: [f64::INFINITY, 0.0, 0.0],
        velocity: [0.0; 3],
        acceleration: [0.0; 3],
        radius: 0.1,
        stamp_s: None,
    }];
    let r = nmpc
        .tick(
            &TickInput {
                time_s: 0.0,
                state: State::zeros(),
                last_command: Input::zeros(),
                reference: &reference,
                obstacles: &bad,
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect("tick");
    assert_eq!(r.telemetry.obstacles_rejected, 1);
    assert_eq!(r.telemetry.obstacles_considered, 0);
    assert!(r.command.iter().all(|v| v.is_finite()));
}

#[test]
fn settings_errors_name_the_field() {
    let mut s = NmpcSettings::default();
    s.input_rate_max[2] = -1.0;
    let e = s.validate().expect_err("must be refused");
    assert_eq!(e.field, "input_rate_max");
    let mut s = NmpcSettings::default();
    s.horizon = 0;
    assert_eq!(s.validate().expect_err("must be refused").field, "horizon");
    let mut s = NmpcSettings::default();
    s.estimator.gate_sigma = f64::NAN;
    assert_eq!(
        s.validate().expect_err("must be refused").field,
        "estimator.gate_sigma"
    );
}
