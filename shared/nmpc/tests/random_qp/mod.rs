//! Random paper-sized stage QPs for the backend tests (`riccati_agreement`, `riccati_outcomes`):
//! the paper model's RK4 step Jacobians along a random input sequence from a random state,
//! references that demand more than the bounds allow, and obstacles on the nominal path so the
//! bounds, the rate limits and the soft rows are active.

use hexa_model::{Disturbance, Input, ModelFile, NU, Rk4, State, VehicleModel};
use hexa_nmpc::ocp_qp::{OcpQp, OcpQpDims, SoftRow};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

pub fn model() -> VehicleModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models/paper-dmd.toml");
    ModelFile::load(&path).expect("model loads")
}

pub fn dims(model: &VehicleModel, n: usize, m: usize) -> OcpQpDims {
    OcpQpDims {
        horizon: n,
        soft_per_stage: m,
        soft_columns: vec![0, 1, 2],
        jacobian_pattern: model.discrete_jacobian_pattern(),
    }
}

/// One instance from `seed`: horizon `n`, `m` soft rows per stage, `obstacles ≤ m` of them used.
pub fn instance(model: &VehicleModel, n: usize, m: usize, obstacles: usize, seed: u64) -> OcpQp {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rk = Rk4::new(0.1, 1).expect("valid step");
    let d = Disturbance::zeros();
    let mut qp = OcpQp::new(dims(model, n, m));
    let u_max = Input::new(1.0, 1.0, 1.0, 1.5);
    let du = Input::from_element(0.05);
    qp.u_hi = u_max;
    qp.u_lo = -u_max;
    qp.du_max = du;
    qp.slack_penalty = 1000.0;
    let mut x0 = State::zeros();
    for i in 0..3 {
        x0[i] = rng.random_range(-5.0..5.0);
    }
    x0[2] += 7.0;
    x0[3] = rng.random_range(-3.0..3.0);
    for i in 4..8 {
        x0[i] = rng.random_range(-0.8..0.8);
    }
    qp.x0 = x0;
    // Sometimes exactly on a bound, as after a saturated tick.
    qp.u_prev = Input::from_fn(|i, _| {
        if rng.random_bool(0.15) {
            u_max[i] * if rng.random_bool(0.5) { 1.0 } else { -1.0 }
        } else {
            rng.random_range(-u_max[i]..u_max[i])
        }
    });
    // A nominal (SQP-iterate-like) input sequence and its rollout; linearise along it.
    let mut x = x0;
    let mut u = qp.u_prev;
    let mut path = vec![Vector3::new(x0[0], x0[1], x0[2])];
    for k in 0..n {
        for i in 0..NU {
            u[i] = (u[i] + rng.random_range(-1.5..1.5) * du[i]).clamp(-u_max[i], u_max[i]);
        }
        let (next, j) = rk.step_with_jacobians(model, &x, &u, &d);
        qp.a[k] = j.a;
        qp.b[k] = j.b;
        // A small defect, as between SQP iterates.
        let defect = State::from_fn(|_, _| rng.random_range(-1e-3..1e-3));
        qp.c[k] = next - j.a * x - j.b * u + defect;
        x = next;
        path.push(Vector3::new(x[0], x[1], x[2]));
    }
    // Reference: a straight line that runs away faster than the inputs allow.
    let speed = Vector3::new(
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
        rng.random_range(-1.0..1.0),
    );
    let yaw_rate = rng.random_range(-2.0..2.0);
    let w: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.5..2.0));
    let r_weight = rng.random_range(0.002..0.02);
    for k in 1..=n {
        let t = 0.1 * k as f64;
        let reference = [
            x0[0] + speed[0] * t,
            x0[1] + speed[1] * t,
            x0[2] + speed[2] * t,
            x0[3] + yaw_rate * t,
        ];
        for i in 0..4 {
            qp.q_diag[k][i] = w[i];
            qp.q[k][i] = -w[i] * reference[i];
        }
    }
    for k in 0..n {
        qp.r_diag[k] = Input::from_element(r_weight);
    }
    // Obstacles near the nominal path (static, linearised there as the controller does).
    for j in 0..obstacles.min(m) {
        let at = rng.random_range(1..=n);
        let offset = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-0.5..0.5),
        );
        let centre = path[at] + offset;
        let required = rng.random_range(0.2..0.5) + 0.5;
        for k in 1..=n {
            qp.soft[k - 1][j] = SoftRow::linearised_distance(&path[k], &centre, required);
        }
    }
    qp
}
