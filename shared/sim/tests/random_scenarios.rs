//! The controller on random scenarios nobody tuned for (lockstep, so the figures are the same
//! on any machine): the first seeds of each kind, with the paper's noise and without, on the
//! exact model and on a mismatched plant. Any substep inside `r_safe` of an obstacle fails.

use hexa_scenario::{RandomScenario, Scenario};
use std::path::PathBuf;

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models")
}

fn fly(request: RandomScenario) -> hexa_sim::Metrics {
    let file = request.generate(&models());
    let scenario = Scenario::from_spec(file, &PathBuf::from("random.toml")).expect("valid");
    hexa_sim::run_lockstep(&scenario, |_| {})
        .expect("runs")
        .metrics
}

fn no_violations(requests: impl Iterator<Item = RandomScenario>) {
    let mut failures = Vec::new();
    for request in requests {
        let m = fly(request.clone());
        if m.safety_violations > 0 {
            failures.push(format!(
                "seed {} ({} obstacles, noise {}, mismatch {}): {} substeps inside r_safe, min clearance {:?}",
                request.seed,
                request.obstacles,
                request.paper_noise,
                request.mismatch,
                m.safety_violations,
                m.min_clearance_m
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn three_and_six_obstacles_with_and_without_noise() {
    no_violations((0..3).flat_map(|seed| {
        [(3, 1, true), (6, 2, true), (6, 2, false)].map(|(obstacles, moving, paper_noise)| {
            RandomScenario {
                seed,
                obstacles,
                moving,
                paper_noise,
                ..RandomScenario::default()
            }
        })
    }));
}

#[test]
fn a_mismatched_plant() {
    // Lag, dead time, drag and wind on the nominal model: the dead time is estimated and
    // compensated, the residuals feed the margin.
    no_violations(
        (0..4)
            .map(|seed| RandomScenario {
                seed,
                obstacles: 3,
                moving: 1,
                mismatch: true,
                ..RandomScenario::default()
            })
            .chain((0..2).map(|seed| RandomScenario {
                seed,
                obstacles: 6,
                moving: 2,
                mismatch: true,
                ..RandomScenario::default()
            })),
    );
}

fn dead_times(path: &str) -> Vec<u32> {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../deploy/scenarios")
        .join(path);
    let scenario = Scenario::load(&file).expect("scenario");
    hexa_sim::run_lockstep(&scenario, |_| {})
        .expect("runs")
        .ticks
        .iter()
        .filter_map(|t| t.telemetry.map(|t| t.dead_time_samples))
        .collect()
}

#[test]
fn the_dead_time_is_found_on_a_delayed_plant_and_none_on_the_exact_one() {
    // mismatch-sim: 0.1 s of dead time and a 0.15 s lag, one sample of delay and a lag: the
    // best whole number of samples is 2. paper-sim: the exact model, never any.
    let mismatched = dead_times("mismatch-sim.toml");
    let settled = &mismatched[mismatched.len() / 2..];
    assert!(settled.iter().all(|&d| d == 2), "{:?}", &settled[..20]);
    assert!(dead_times("paper-sim.toml").iter().all(|&d| d == 0));
}
