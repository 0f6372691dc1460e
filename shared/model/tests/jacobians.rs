//! The analytic Jacobians of the continuous model and of the RK4 step agree with central finite
//! differences, on both model files and on random states; the linear part of the DMDc step
//! matches the matrix exponential.

use hexa_model::{Disturbance, Input, ModelFile, NU, NX, Rk4, State, VehicleModel};
use nalgebra::{Matrix4, SMatrix};
use std::path::PathBuf;

fn model(name: &str) -> VehicleModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../deploy/models")
        .join(name);
    ModelFile::load(&path).expect("model file loads")
}

/// A deterministic pseudo-random sequence in [-1, 1] (no dependency needed for test points).
fn points(seed: u64, n: usize) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

fn random_point(seed: u64) -> (State, Input) {
    let p = points(seed, NX + NU);
    let x = State::from_fn(|i, _| p[i] * if i < 3 { 5.0 } else { 1.0 });
    let u = Input::from_fn(|i, _| p[NX + i]);
    (x, u)
}

fn max_abs<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> f64 {
    m.iter().fold(0.0_f64, |a, v| a.max(v.abs()))
}

fn check_continuous(m: &VehicleModel) {
    let d = Disturbance::zeros();
    for seed in 0..50 {
        let (x, u) = random_point(seed);
        let (fx, fu) = m.jacobians(&x, &u);
        let eps = 1e-6;
        let mut fx_fd = SMatrix::<f64, NX, NX>::zeros();
        for j in 0..NX {
            let mut xp = x;
            let mut xm = x;
            xp[j] += eps;
            xm[j] -= eps;
            let col = (m.derivative(&xp, &u, &d) - m.derivative(&xm, &u, &d)) / (2.0 * eps);
            fx_fd.set_column(j, &col);
        }
        let mut fu_fd = SMatrix::<f64, NX, NU>::zeros();
        for j in 0..NU {
            let mut up = u;
            let mut um = u;
            up[j] += eps;
            um[j] -= eps;
            let col = (m.derivative(&x, &up, &d) - m.derivative(&x, &um, &d)) / (2.0 * eps);
            fu_fd.set_column(j, &col);
        }
        let scale = 1.0 + max_abs(&fx).max(max_abs(&fu));
        assert!(
            max_abs(&(fx - fx_fd)) < 1e-6 * scale,
            "{} ∂f/∂x seed {seed}",
            m.name
        );
        assert!(
            max_abs(&(fu - fu_fd)) < 1e-6 * scale,
            "{} ∂f/∂u seed {seed}",
            m.name
        );
    }
}

fn check_discrete(m: &VehicleModel, rk: &Rk4) {
    let d = Disturbance::zeros();
    for seed in 100..150 {
        let (x, u) = random_point(seed);
        let (next, j) = rk.step_with_jacobians(m, &x, &u, &d);
        assert_eq!(
            next,
            rk.step(m, &x, &u, &d),
            "step and step_with_jacobians agree"
        );
        let eps = 1e-6;
        for c in 0..NX {
            let mut xp = x;
            let mut xm = x;
            xp[c] += eps;
            xm[c] -= eps;
            let col = (rk.step(m, &xp, &u, &d) - rk.step(m, &xm, &u, &d)) / (2.0 * eps);
            let err = (j.a.column(c) - col).amax();
            assert!(
                err < 1e-7 * (1.0 + col.amax()),
                "{} ∂x⁺/∂x col {c}: {err}",
                m.name
            );
        }
        for c in 0..NU {
            let mut up = u;
            let mut um = u;
            up[c] += eps;
            um[c] -= eps;
            let col = (rk.step(m, &x, &up, &d) - rk.step(m, &x, &um, &d)) / (2.0 * eps);
            let err = (j.b.column(c) - col).amax();
            assert!(
                err < 1e-7 * (1.0 + col.amax()),
                "{} ∂x⁺/∂u col {c}: {err}",
                m.name
            );
        }
    }
}

#[test]
fn dmd_continuous_jacobians_match_finite_differences() {
    check_continuous(&model("paper-dmd.toml"));
}

#[test]
fn el_continuous_jacobians_match_finite_differences() {
    let mut m = model("paper-el.toml");
    check_continuous(&m);
    // Non-zero a, b exercise the ζ terms that vanish at the defaults.
    if let hexa_model::Dynamics::EulerLagrange(el) = &m.dynamics {
        let el = hexa_model::EulerLagrangeDynamics::new(el.zeta, 0.3, -0.2).expect("invertible");
        m.dynamics = hexa_model::Dynamics::EulerLagrange(el);
    }
    m.kinematics.dx = 0.2;
    m.kinematics.dy = -0.1;
    check_continuous(&m);
}

#[test]
fn rk4_step_jacobians_match_finite_differences() {
    let rk = Rk4::new(0.1, 1).expect("valid");
    check_discrete(&model("paper-dmd.toml"), &rk);
    let rk = Rk4::new(0.1, 3).expect("valid");
    let mut m = model("paper-dmd.toml");
    m.kinematics.dx = 0.15;
    check_discrete(&m, &rk);
    let rk = Rk4::new(0.1, 10).expect("valid");
    check_discrete(&model("paper-el.toml"), &rk);
}

#[test]
fn dmd_velocity_block_matches_matrix_exponential() {
    let m = model("paper-dmd.toml");
    let hexa_model::Dynamics::Dmdc(dmd) = &m.dynamics else {
        panic!("paper-dmd is a DMDc model")
    };
    let dt = 0.1;
    let expected_a = (dmd.a * dt).exp();
    // ∫₀^dt e^{As} ds B by a fine trapezoidal rule on the exact exponential.
    let n = 2000;
    let mut integral = Matrix4::<f64>::zeros();
    for i in 0..=n {
        let w = if i == 0 || i == n { 0.5 } else { 1.0 };
        integral += (dmd.a * (dt * i as f64 / n as f64)).exp() * w;
    }
    let expected_b = integral * (dt / n as f64) * dmd.b;
    // RK4 is fourth order: 40 substeps of 2.5 ms bring the global error below 1e-9.
    let rk = Rk4::new(dt, 40).expect("valid");
    let (x, u) = random_point(7);
    let (_, j) = rk.step_with_jacobians(&m, &x, &u, &Disturbance::zeros());
    let a_mu = j.a.fixed_view::<4, 4>(4, 4).into_owned();
    let b_mu = j.b.fixed_view::<4, 4>(4, 0).into_owned();
    assert!(
        (a_mu - expected_a).amax() < 1e-9,
        "A block {}",
        (a_mu - expected_a).amax()
    );
    assert!(
        (b_mu - expected_b).amax() < 1e-8,
        "B block {}",
        (b_mu - expected_b).amax()
    );
    // μ does not depend on η.
    assert_eq!(j.a.fixed_view::<4, 4>(4, 0).amax(), 0.0);
}

#[test]
fn model_file_errors_name_the_field() {
    let bad = "name = \"x\"\n[dynamics]\nkind = \"dmdc\"\na = [[1.0,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nb = [[1.0,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nextra = 1\n";
    let err = ModelFile::parse(bad, std::path::Path::new("bad.toml"))
        .expect_err("must be refused")
        .to_string();
    assert!(err.contains("bad.toml") && err.contains("extra"), "{err}");
    let bad = "name = \"x\"\n[dynamics]\nkind = \"euler-lagrange\"\nzeta = [0.0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]\n";
    let err = ModelFile::parse(bad, std::path::Path::new("sing.toml"))
        .expect_err("must be refused")
        .to_string();
    assert!(
        err.contains("sing.toml") && err.contains("singular"),
        "{err}"
    );
    let bad = "name = \"x\"\n[dynamics]\nkind = \"magic\"\n";
    let err = ModelFile::parse(bad, std::path::Path::new("k.toml"))
        .expect_err("must be refused")
        .to_string();
    assert!(err.contains("k.toml") && err.contains("magic"), "{err}");
}

#[test]
fn model_file_round_trips() {
    let m = model("paper-el.toml");
    let text = toml::to_string(&ModelFile::from_model(&m)).expect("serialises");
    let back = ModelFile::parse(&text, std::path::Path::new("rt")).expect("parses");
    assert_eq!(back, m);
}

#[test]
fn discrete_jacobian_pattern_covers_every_nonzero() {
    for (name, substeps) in [("paper-dmd.toml", 1), ("paper-el.toml", 10)] {
        let m = model(name);
        let pattern = m.discrete_jacobian_pattern();
        assert!(
            pattern.count() < NX * NX + NX * NU,
            "{name}: some structure is found"
        );
        let rk = Rk4::new(0.1, substeps).expect("valid");
        for seed in 200..260 {
            let (x, u) = random_point(seed);
            let (_, j) = rk.step_with_jacobians(&m, &x, &u, &Disturbance::zeros());
            for r in 0..NX {
                for c in 0..NX {
                    assert!(pattern.a[r][c] || j.a[(r, c)] == 0.0, "{name} a[{r}][{c}]");
                }
                for c in 0..NU {
                    assert!(pattern.b[r][c] || j.b[(r, c)] == 0.0, "{name} b[{r}][{c}]");
                }
            }
        }
    }
    // Velocities never depend on the pose.
    let p = model("paper-dmd.toml").discrete_jacobian_pattern();
    assert!((4..8).all(|r| (0..4).all(|c| !p.a[r][c])));
}
