//! The controller predicts an oscillating obstacle with its acceleration and keeps a margin of
//! what that prediction misses; with `obstacle_prediction = "constant-velocity"` it keeps the
//! paper's prediction and the larger margin of its misses.

use hexa_model::{Input, ModelFile, State, VehicleModel};
use hexa_nmpc::{
    Deadline, Nmpc, NmpcSettings, ObstacleEstimate, ObstaclePrediction, Pose, TickInput,
};
use std::path::PathBuf;

fn model() -> VehicleModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models/paper-dmd.toml");
    ModelFile::load(&path).expect("model loads")
}

/// The obstacle 6 m away, oscillating along y with velocity 0.5 cos(0.3 t), reported exactly.
fn oscillating(t: f64) -> ObstacleEstimate {
    let (a, w) = (0.5, 0.3);
    ObstacleEstimate {
        id: 9,
        position: [6.0, a / w * (w * t).sin(), 7.0],
        velocity: [0.0, a * (w * t).cos(), 0.0],
        acceleration: [0.0; 3],
        radius: 0.3,
        stamp_s: Some(t),
    }
}

/// The distance the last of `ticks` ticks (a hover at the origin) required at the end of the
/// horizon from the obstacle, beyond its radius and `r_safe`.
fn margin_after(prediction: ObstaclePrediction, ticks: usize) -> f64 {
    // The paper's 2 s horizon, for which the bounds below are worked out.
    let mut settings = NmpcSettings {
        horizon: hexa_nmpc::PAPER_HORIZON,
        ..NmpcSettings::default()
    };
    settings.margin.residual_lags = hexa_nmpc::PAPER_HORIZON;
    settings.margin.obstacle_prediction = prediction;
    let n = settings.horizon;
    let r_safe = settings.safety_radius_m;
    let mut nmpc = Nmpc::new(model(), settings).expect("controller builds");
    let reference = vec![Pose::new(0.0, 0.0, 7.0, 0.0); n];
    let state = State::from([0.0, 0.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mut last_command = Input::zeros();
    let mut obstacle = oscillating(0.0);
    for i in 0..ticks {
        let t = i as f64 * 0.1;
        obstacle = oscillating(t);
        let r = nmpc
            .tick(
                &TickInput {
                    time_s: t,
                    state,
                    last_command,
                    reference: &reference,
                    obstacles: &[obstacle],
                    paths: &[],
                },
                Deadline::IterationsOnly,
            )
            .expect("tick runs");
        last_command = r.command;
    }
    nmpc.required_distance(&obstacle, n) - obstacle.radius - r_safe
}

#[test]
fn an_oscillating_obstacle_gets_the_margin_of_its_acceleration_not_of_its_velocity() {
    let adaptive = margin_after(ObstaclePrediction::Adaptive, 250);
    let paper = margin_after(ObstaclePrediction::ConstantVelocity, 250);
    // Constant velocity misses by up to ½ a ω t² = 0.3 m over the 2 s horizon; with the
    // acceleration, by a ω² t³ / 6 ≤ 0.06 m. The vehicle hovers on a clean sensor, so its own
    // part of the margin is the same on both sides.
    assert!(paper > 0.25, "constant velocity's margin {paper}");
    assert!(adaptive < 0.07, "the adaptive margin {adaptive}");
}
