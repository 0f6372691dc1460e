//! The Riccati backend's typed outcomes: non-finite data and data of other dimensions are
//! refused, an empty input set and a negative slack penalty are infeasible before iterating,
//! the iteration limit is reported, every soft-constrained instance is feasible (no failure on
//! obstacles the inputs cannot avoid), solving is deterministic and repeatable, and a cold
//! start asked for (a side search's first QP) is the fresh backend's solve.

mod random_qp;

use hexa_nmpc::ocp_qp::{OcpQp, OcpQpSolution, QpBackend, QpError, SoftRow};
use hexa_nmpc::{QpSettings, RiccatiBackend};

fn paper_instance(seed: u64) -> OcpQp {
    random_qp::instance(&random_qp::model(), 20, 4, 3, seed)
}

fn solve(qp: &OcpQp, settings: &QpSettings) -> Result<OcpQpSolution, QpError> {
    let mut backend = RiccatiBackend::new(&qp.dims, settings);
    let mut out = OcpQpSolution::new(&qp.dims);
    backend.solve(qp, &mut out).map(|_| out)
}

#[test]
fn non_finite_data_is_refused() {
    let mut poisoned = Vec::new();
    let mut qp = paper_instance(1);
    qp.a[7][(2, 5)] = f64::NAN;
    poisoned.push(qp);
    let mut qp = paper_instance(2);
    qp.soft[3][1].h = f64::INFINITY;
    poisoned.push(qp);
    let mut qp = paper_instance(3);
    qp.x0[4] = f64::NEG_INFINITY;
    poisoned.push(qp);
    for qp in &poisoned {
        assert_eq!(
            solve(qp, &QpSettings::default()).err(),
            Some(QpError::NonFiniteData)
        );
    }
}

#[test]
fn data_of_other_dimensions_is_refused() {
    let qp = paper_instance(4);
    let other = random_qp::instance(&random_qp::model(), 10, 4, 3, 4);
    let mut backend = RiccatiBackend::new(&qp.dims, &QpSettings::default());
    let mut out = OcpQpSolution::new(&qp.dims);
    assert!(matches!(
        backend.solve(&other, &mut out),
        Err(QpError::Setup(_))
    ));
    let mut short = qp.clone();
    short.soft[5].pop();
    assert!(matches!(
        backend.solve(&short, &mut out),
        Err(QpError::Setup(_))
    ));
}

#[test]
fn an_empty_input_set_is_infeasible() {
    // u_prev beyond the bound by more than one rate step: no u₀ meets both.
    let mut qp = paper_instance(5);
    qp.u_prev[2] = qp.u_hi[2] + 2.0 * qp.du_max[2];
    assert!(matches!(
        solve(&qp, &QpSettings::default()),
        Err(QpError::Infeasible(_))
    ));
    let mut qp = paper_instance(6);
    qp.u_lo[0] = 0.5;
    qp.u_hi[0] = 0.4;
    assert!(matches!(
        solve(&qp, &QpSettings::default()),
        Err(QpError::Infeasible(_))
    ));
    // Exactly one rate step beyond is still feasible (u₀ on the bound).
    let mut qp = paper_instance(7);
    qp.u_prev[1] = qp.u_hi[1] + 0.5 * qp.du_max[1];
    let sol = solve(&qp, &QpSettings::default()).expect("feasible");
    assert!(sol.u[0][1] <= qp.u_hi[1] + 1e-6);
    assert!(sol.u[0][1] >= qp.u_prev[1] - qp.du_max[1] - 1e-6);
}

#[test]
fn a_negative_penalty_is_unbounded() {
    let mut qp = paper_instance(8);
    qp.slack_penalty = -1.0;
    assert!(matches!(
        solve(&qp, &QpSettings::default()),
        Err(QpError::Infeasible(_))
    ));
}

#[test]
fn the_iteration_limit_is_reported() {
    let qp = paper_instance(9);
    let settings = QpSettings {
        max_iterations: 3,
        ..QpSettings::default()
    };
    assert!(matches!(solve(&qp, &settings), Err(QpError::Limit(_))));
}

#[test]
fn unavoidable_obstacles_only_cost_slack() {
    // Every stage's position must be 50 m beyond a plane it cannot reach: the slacks absorb it.
    let mut qp = paper_instance(10);
    for stage in &mut qp.soft {
        let mut g = hexa_model::State::zeros();
        g[0] = 1.0;
        stage[0] = SoftRow { g, h: 50.0 };
    }
    let sol = solve(&qp, &QpSettings::default()).expect("soft rows keep it feasible");
    for (k, s) in sol.slack.iter().enumerate() {
        let x = sol.x[k + 1][0];
        assert!(s[0] >= 50.0 - x - 1e-6, "slack covers the shortfall");
        let mu = sol.soft_multiplier[k][0];
        assert!(mu >= 0.0 && mu <= qp.slack_penalty * (1.0 + 1e-6));
    }
}

#[test]
fn solves_are_repeatable_and_write_the_conventions_the_sqp_reads() {
    let qp = paper_instance(11);
    let mut backend = RiccatiBackend::new(&qp.dims, &QpSettings::default());
    let mut a = OcpQpSolution::new(&qp.dims);
    let mut b = OcpQpSolution::new(&qp.dims);
    backend.solve(&qp, &mut a).expect("solves");
    // A different QP in between, then the first again from a cold start in a fresh backend.
    backend.solve(&paper_instance(12), &mut b).expect("solves");
    let mut fresh = RiccatiBackend::new(&qp.dims, &QpSettings::default());
    fresh.solve(&qp, &mut b).expect("solves");
    assert_eq!(a.u, b.u, "deterministic");
    // Stationarity in x_N: q_N∘x_N + q_N + y_{N−1} − Σ g μ = 0 (sign convention ∇f + Jᵀy).
    let n = qp.dims.horizon;
    let mut r = qp.q_diag[n].component_mul(&a.x[n]) + qp.q[n] + a.dyn_multiplier[n - 1];
    for (j, row) in qp.soft[n - 1].iter().enumerate() {
        let mut g = hexa_model::State::zeros();
        for (c, &col) in qp.dims.soft_columns.iter().enumerate() {
            g[col] = row.g[c];
        }
        r -= g * a.soft_multiplier[n - 1][j];
    }
    assert!(r.amax() <= 1e-3, "terminal stationarity {r}");
    // Dynamics hold.
    for k in 0..n {
        let d = a.x[k + 1] - qp.a[k] * a.x[k] - qp.b[k] * a.u[k] - qp.c[k];
        assert!(d.amax() <= 1e-6);
    }
}

#[test]
fn a_requested_cold_start_repeats_the_cold_solve() {
    let qp = paper_instance(13);
    let settings = QpSettings::default();
    let mut backend = RiccatiBackend::new(&qp.dims, &settings);
    let mut out = OcpQpSolution::new(&qp.dims);
    let cold = backend.solve(&qp, &mut out).expect("solves");
    let first = out.u.clone();
    // The same (x̂, u_prev): the next SQP iteration of a tick, warm-started.
    let warm = backend.solve(&qp, &mut out).expect("solves");
    assert!(warm.iterations < cold.iterations, "{warm:?} vs {cold:?}");
    // Asked to start cold, the backend solves exactly as a fresh one does.
    backend.start_cold_next();
    let again = backend.solve(&qp, &mut out).expect("solves");
    assert_eq!(again, cold);
    assert_eq!(out.u, first);
}
