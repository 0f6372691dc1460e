//! The convergence test and the input checks of issue 17: obstacle slots follow the plan (five
//! obstacles, four slots, the fifth on the way), the reported shortfall agrees with the plan,
//! a last command rounded past its bound is projected instead of failing, and values that
//! would overflow are refused with the field named.

#![allow(clippy::field_reassign_with_default)] // tests change one setting at a time

use hexa_model::{Input, ModelFile, State, VehicleModel};
use hexa_nmpc::{
    Deadline, Nmpc, NmpcSettings, ObstacleEstimate, Pose, TickError, TickInput, TickOutcome,
};
use std::path::PathBuf;

fn model() -> VehicleModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models/paper-dmd.toml");
    ModelFile::load(&path).expect("model loads")
}

fn settings() -> NmpcSettings {
    let mut s = NmpcSettings::default();
    s.max_sqp_iterations = 100;
    s.estimator.enabled = false;
    s
}

fn sphere(id: u32, position: [f64; 3], radius: f64) -> ObstacleEstimate {
    ObstacleEstimate {
        id,
        position,
        velocity: [0.0; 3],
        acceleration: [0.0; 3],
        radius,
        stamp_s: None,
    }
}

/// A reference 2 m along x from a hover at the origin, at 7 m.
fn reference(n: usize) -> Vec<Pose> {
    (1..=n)
        .map(|k| Pose::new((0.15 * k as f64).min(2.0), 0.0, 7.0, 0.0))
        .collect()
}

#[test]
fn the_obstacle_on_the_way_gets_a_slot_though_four_others_are_nearer_the_cold_start() {
    // Four spheres around the hover point (nearest to the cold-start guess, which holds the
    // vehicle still), none on the way; the fifth sits on the way to the reference.
    let mut obstacles: Vec<_> = [
        [-0.9, 0.0, 7.0],
        [0.0, 0.9, 7.0],
        [0.0, -0.9, 7.0],
        [0.0, 0.0, 7.9],
    ]
    .iter()
    .enumerate()
    .map(|(i, p)| sphere(i as u32 + 1, *p, 0.0))
    .collect();
    obstacles.push(sphere(5, [1.5, 0.0, 7.0], 0.2));
    let s = settings();
    let n = s.horizon;
    let mut nmpc = Nmpc::new(model(), s.clone()).expect("controller builds");
    let reference = reference(n);
    let state = State::from([0.0, 0.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let r = nmpc
        .tick(
            &TickInput {
                time_s: 0.0,
                state,
                last_command: Input::zeros(),
                reference: &reference,
                obstacles: &obstacles,
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect("tick runs");
    let t = r.telemetry;
    assert_eq!(t.outcome, TickOutcome::Converged, "{t:?}");
    let plan = nmpc.plan().expect("a plan");
    let o5 = nalgebra::Vector3::from(obstacles[4].position);
    let closest = plan
        .x
        .iter()
        .map(|x| (x.fixed_rows::<3>(0).into_owned() - o5).norm())
        .fold(f64::INFINITY, f64::min);
    // The plan moved towards the reference and kept the fifth sphere's distance.
    assert!(plan.x[n][0] > 0.5, "the plan went nowhere: {:?}", plan.x[n]);
    assert!(
        closest >= 0.2 + s.safety_radius_m - 1e-4,
        "converged inside the fifth sphere: {closest} ({t:?})"
    );
    assert!(t.constraint_violation <= 1e-4, "{t:?}");
    assert!(t.max_slack >= t.constraint_violation, "{t:?}");
}

#[test]
fn a_last_command_rounded_past_its_bound_is_projected_not_fatal() {
    let s = settings();
    let n = s.horizon;
    let mut nmpc = Nmpc::new(model(), s.clone()).expect("controller builds");
    let reference = reference(n);
    let last = Input::new(1.0 + 1e-7, -1.0 - 1e-7, 0.0, 1.5 + 1e-9);
    let r = nmpc
        .tick(
            &TickInput {
                time_s: 0.0,
                state: State::from([0.0, 0.0, 7.0, 0.0, 1.0, -1.0, 0.0, 1.5]),
                last_command: last,
                reference: &reference,
                obstacles: &[],
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect("tick runs");
    assert_ne!(r.telemetry.outcome, TickOutcome::SolverFailure);
    let u_max = s.input_max();
    let projected = last.zip_map(&u_max, |u, m| u.clamp(-m, m));
    for i in 0..4 {
        assert!(r.command[i].abs() <= u_max[i], "{:?}", r.command);
        assert!((r.command[i] - projected[i]).abs() <= s.input_rate_max[i] + 1e-12);
    }
}

#[test]
fn values_that_would_overflow_are_refused_with_the_field_named() {
    let s = settings();
    let n = s.horizon;
    let mut nmpc = Nmpc::new(model(), s).expect("controller builds");
    let reference = reference(n);
    let mut state = State::from([0.0, 0.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    state[2] = 1e300;
    let e = nmpc
        .tick(
            &TickInput {
                time_s: 0.0,
                state,
                last_command: Input::zeros(),
                reference: &reference,
                obstacles: &[],
                paths: &[],
            },
            Deadline::IterationsOnly,
        )
        .expect_err("must be refused");
    assert!(
        matches!(
            e,
            TickError::OutOfRange {
                field: "state",
                index: 2,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("state[2]"), "{e}");
    let bad = sphere(1, [0.0, 0.0, 1e300], 0.1);
    assert_eq!(bad.check().expect_err("must be refused").field, "position");
    let negative = sphere(1, [0.0; 3], -0.1);
    let e = negative.check().expect_err("must be refused");
    assert_eq!(e.field, "radius");
    assert!(e.to_string().contains("radius = -0.1"), "{e}");
}

#[test]
fn zero_obstacle_slots_are_refused() {
    let mut s = settings();
    s.obstacle_slots = 0;
    let e = s.validate().expect_err("must be refused");
    assert_eq!(e.field, "obstacle_slots");
}

#[test]
fn an_unstable_model_is_named_as_the_cause() {
    // μ̇ = 50 μ + u: RK4 multiplies μ by about 65 per 0.1 s sample.
    let text = r#"
name = "unstable"
[kinematics]
dx = 0.0
dy = 0.0
[dynamics]
kind = "dmdc"
a = [[50.0, 0.0, 0.0, 0.0], [0.0, 50.0, 0.0, 0.0], [0.0, 0.0, 50.0, 0.0], [0.0, 0.0, 0.0, 50.0]]
b = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
"#;
    let model =
        ModelFile::parse(text, std::path::Path::new("unstable.toml")).expect("model parses");
    let mut s = settings();
    s.horizon = 1000;
    let mut nmpc = Nmpc::new(model, s).expect("controller builds");
    let reference = vec![Pose::new(0.0, 0.0, 7.0, 0.0); 1000];
    let r = nmpc.tick(
        &TickInput {
            time_s: 0.0,
            state: State::from([0.0, 0.0, 7.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            last_command: Input::zeros(),
            reference: &reference,
            obstacles: &[],
            paths: &[],
        },
        Deadline::IterationsOnly,
    );
    assert!(
        matches!(r, Err(TickError::PredictionDiverged { .. })),
        "{r:?}"
    );
}

#[test]
fn the_new_margin_and_retry_settings_are_checked_by_name() {
    let mut s = settings();
    s.margin.obstacle_residual_decay = 0.0;
    let e = Nmpc::new(model(), s).err().expect("must be refused");
    assert!(
        e.to_string().contains("margin.obstacle_residual_decay"),
        "{e}"
    );
    let mut s = settings();
    s.sides_retry_ticks = 5000;
    let e = Nmpc::new(model(), s).err().expect("must be refused");
    assert!(e.to_string().contains("sides_retry_ticks"), "{e}");
    let mut s = settings();
    s.qp.tolerance = Some(f64::NAN);
    let e = Nmpc::new(model(), s).err().expect("must be refused");
    assert!(e.to_string().contains("qp.tolerance"), "{e}");
}
