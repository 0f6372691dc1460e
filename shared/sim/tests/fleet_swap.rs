//! Fleets flown by [`hexa_sim::run_fleet_lockstep`] on the exact model, no noise: every
//! controller plans among the others' plans of the tick before.
//!
//! * Two vehicles meeting head-on pass each other on their right (the keep-right rule).
//! * Four and eight vehicles swap through the centre of a circle: no two closer than
//!   `2 r + r_safe`, every vehicle at its goal.
//! * Eight vehicles in two crossing streams, and random fleets (random starts, goals and
//!   static spheres on the way, over several seeds): the same, and no sphere entered.
//! * Swaps of four on a plant unlike the model (lag, drag, dead time, wind drawn from the
//!   seed; the paper's noise): the same. Each vehicle's plan is then posed after the dead
//!   time it estimates, and the others must take it as announced.
//!
//! The same swaps with the paper's noise fly in the CLI tests (`hexa sim`), a controller
//! killed mid-swap and bad plans on the wire in `tests/fleet.rs` (as processes).

use hexa_scenario::{
    CrossingScenario, FleetOptions, RandomFleetScenario, Scenario, ScenarioFile, SwapScenario,
};
use hexa_sim::FleetResult;
use std::path::PathBuf;

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models")
}

/// `n` vehicles of 0.2 m, exact model, no noise.
fn quiet(n: usize) -> FleetOptions {
    FleetOptions {
        paper_noise: false,
        ..FleetOptions::new(n)
    }
}

fn load(file: ScenarioFile) -> Scenario {
    Scenario::from_spec(file, &models().join("fleet.toml")).expect("loads")
}

/// The swap of `vehicles` on a circle of `radius_m`, exact model, no noise.
fn swap(vehicles: usize, radius_m: f64) -> Scenario {
    let request = SwapScenario {
        fleet: quiet(vehicles),
        radius_m,
    };
    request.validate().expect("a valid swap");
    load(request.generate(&models()))
}

/// No two vehicles closer than `2 r + r_safe`, none inside a sphere, every one at its goal.
fn assert_safe_and_arrived(what: &str, r: &FleetResult) {
    let farthest = r
        .vehicles
        .iter()
        .map(|v| v.goal_error_m)
        .fold(0.0, f64::max);
    let grazes: u64 = r.vehicles.iter().map(|v| v.metrics.safety_violations).sum();
    eprintln!(
        "{what}: least distance {:.3} m, farthest from its goal {farthest:.3} m, obstacle violations {grazes}",
        r.least_separation_m
    );
    assert_eq!(
        r.separation_violations, 0,
        "{what}: least {}",
        r.least_separation_m
    );
    assert!(r.least_separation_m >= r.required_separation_m, "{what}");
    assert_eq!(grazes, 0, "{what}: substeps inside an obstacle's r_safe");
    assert!(
        farthest < 0.1,
        "{what}: a vehicle ended {farthest} m from its goal"
    );
}

#[test]
fn two_vehicles_meeting_head_on_pass_each_other_on_the_right() {
    let scenario = swap(2, 4.0);
    let r = hexa_sim::run_fleet_lockstep(&scenario, |_| {}).expect("flies");
    eprintln!("2 head-on: least distance {:.3} m", r.least_separation_m);
    assert_eq!(r.separation_violations, 0, "least {}", r.least_separation_m);
    for v in &r.vehicles {
        assert!(
            v.goal_error_m < 0.1,
            "{} ended {} m from its goal",
            v.id,
            v.goal_error_m
        );
    }
    // Where they were closest, each is off its straight path to its own right.
    let closest = r
        .separation
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .map(|(k, _)| k)
        .expect("ticks");
    for (i, (_, own)) in scenario.vehicles().iter().enumerate() {
        let start = own.spec.initial.pose;
        let goal = own.spec.reference.pose_at(scenario.spec.run.duration_s);
        let (dx, dy) = (goal[0] - start[0], goal[1] - start[1]);
        let length = (dx * dx + dy * dy).sqrt();
        // The right of the direction of travel (x east, y north, z up).
        let right = (dy / length, -dx / length);
        let p = r.paths[i][closest];
        let offset = (p[0] - start[0]) * right.0 + (p[1] - start[1]) * right.1;
        eprintln!("vehicle {i}: {offset:.3} m to its right where the two were closest");
        assert!(
            offset > 0.05,
            "vehicle {i} passed {offset:.3} m to its right"
        );
    }
}

#[test]
fn four_and_eight_vehicles_swap_through_the_centre() {
    for n in [4, 8] {
        let r = hexa_sim::run_fleet_lockstep(&swap(n, 4.0), |_| {}).expect("flies");
        assert_safe_and_arrived(&format!("{n} antipodal"), &r);
    }
}

#[test]
fn two_crossing_streams_of_four_pass_through_each_other() {
    let fleet = quiet(8);
    let spacing_m = 1.5;
    let request = CrossingScenario {
        fleet,
        spacing_m,
        length_m: CrossingScenario::length_for(&fleet, spacing_m),
    };
    request.validate().expect("a valid crossing");
    let r =
        hexa_sim::run_fleet_lockstep(&load(request.generate(&models())), |_| {}).expect("flies");
    assert_safe_and_arrived("8 crossing", &r);
}

#[test]
fn random_fleets_among_static_spheres_keep_apart_and_arrive() {
    for seed in 0..3 {
        let request = RandomFleetScenario {
            fleet: FleetOptions { seed, ..quiet(6) },
            area_m: 8.0,
            obstacles: 3,
            obstacle_radius_m: (0.2, 0.5),
        };
        request.validate().expect("a valid random fleet");
        let file = request.generate(&models()).expect("placed");
        let r = hexa_sim::run_fleet_lockstep(&load(file), |_| {}).expect("flies");
        assert_safe_and_arrived(&format!("random fleet of 6, seed {seed}"), &r);
    }
}

#[test]
fn swaps_on_a_mismatched_plant_keep_apart_and_arrive() {
    let mut delayed = 0;
    for seed in 0..5 {
        let request = SwapScenario {
            fleet: FleetOptions {
                seed,
                mismatch: true,
                ..FleetOptions::new(4)
            },
            radius_m: 4.0,
        };
        request.validate().expect("a valid swap");
        let scenario = load(request.generate(&models()));
        delayed += usize::from(scenario.spec.plant.command_delay_s > 0.0);
        let r = hexa_sim::run_fleet_lockstep(&scenario, |_| {}).expect("flies");
        assert_safe_and_arrived(&format!("4 antipodal, mismatch seed {seed}"), &r);
    }
    assert!(delayed > 0, "some draw has a command dead time");
}
