//! The link lost at any moment of a flight, and never back: what the plant's failsafe does
//! then decides whether the vehicle keeps out of the spheres. Each flight (paper-sim and
//! random scenarios nobody tuned for) is flown in lockstep once; then, from every half second
//! of it, the plant goes on alone as its watchdog would — the last command held for the
//! command timeout, then the failsafe — for 8 s while the obstacles move on. Deterministic:
//! the same figures on any machine.
//!
//! Beside the two failsafes, the figure shows a third behaviour for reference: the NMPC's
//! planned inputs replayed to the horizon's end, then the brake (the plan message carries
//! positions only, so the plant cannot do this today).

use hexa_model::{Input, State};
use hexa_plant_sim::Failsafe;
use hexa_scenario::{RandomScenario, Scenario};
use hexa_service::defaults::COMMAND_TIMEOUT_S;
use hexa_sim::{Plant, SimResult, TickRecord, Wind};
use std::path::PathBuf;

/// How long the plant is followed after the link is lost: past the horizon, until a vehicle
/// coasting from its top speed has stopped.
const FOLLOWED_S: f64 = 8.0;

/// What the plant does once the command timeout has passed.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Behaviour {
    Failsafe(Failsafe),
    /// Reference only: the last plan's inputs, then the brake.
    PlannedInputs,
}

fn deploy() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy")
}

/// The input at `now` (after the command timeout) from the plant's state `x`; `ts` is the
/// NMPC's sample time (the spacing of its planned inputs).
fn input(
    behaviour: Behaviour,
    last: &TickRecord,
    now: f64,
    x: &State,
    ts: f64,
    input_max: &[f64; 4],
) -> Input {
    match behaviour {
        Behaviour::Failsafe(f) => f.input(x, input_max),
        Behaviour::PlannedInputs => {
            let planned = last.plan.as_ref().and_then(|plan| {
                let k = ((now - plan.t0_s) / ts).floor();
                (k >= 0.0)
                    .then(|| plan.u.get(k as usize).copied())
                    .flatten()
            });
            planned.unwrap_or_else(|| Failsafe::Brake.input(x, input_max))
        }
    }
}

/// The least clearance (distance to an obstacle's surface) the plant reaches when the link
/// is lost after the command of tick `k - 1`.
fn least_clearance(scenario: &Scenario, run: &SimResult, k: usize, behaviour: Behaviour) -> f64 {
    let spec = &scenario.spec;
    let substeps = scenario.substeps_per_period();
    let start = &run.trajectory[k * substeps];
    let last = &run.ticks[k - 1];
    assert!(
        (start.t_s - k as f64 * spec.run.period_s).abs() < 1e-9,
        "trajectory indexing"
    );
    let input_max = spec.controller.nmpc.input_max;
    let ts = spec.controller.nmpc.sample_time_s;
    let mut plant = Plant::new(
        scenario.plant_model.clone(),
        spec.run.plant_substep_s,
        Wind::new(spec.wind, spec.run.seed),
        start.x,
    )
    .expect("plant");
    let mut least = f64::INFINITY;
    let steps = (FOLLOWED_S / spec.run.plant_substep_s).round() as usize;
    for _ in 0..steps {
        let now = start.t_s + plant.time_s();
        let u = if now - last.t_s <= COMMAND_TIMEOUT_S + 1e-9 {
            last.command
        } else {
            input(behaviour, last, now, plant.state(), ts, &input_max)
        };
        plant.advance(&u, 1, |s| {
            for o in &spec.obstacles {
                let e = o.estimate_at(start.t_s + s.t_s);
                let d = (0..3)
                    .map(|i| (s.x[i] - e.position[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                least = least.min(d - e.radius);
            }
        });
    }
    least
}

/// Outages from every half second of the flight: (outages, those that entered r_safe, the
/// least clearance).
fn outages(scenario: &Scenario, run: &SimResult, behaviour: Behaviour) -> (usize, usize, f64) {
    let r_safe = scenario.spec.controller.nmpc.safety_radius_m;
    let every = (0.5 / scenario.spec.run.period_s).round() as usize;
    let (mut count, mut inside, mut least) = (0, 0, f64::INFINITY);
    for k in (every..run.ticks.len()).step_by(every) {
        let c = least_clearance(scenario, run, k, behaviour);
        count += 1;
        inside += usize::from(c < r_safe);
        least = least.min(c);
    }
    (count, inside, least)
}

fn scenarios() -> Vec<(String, Scenario)> {
    let mut out = vec![(
        "paper-sim".to_string(),
        Scenario::load(&deploy().join("scenarios/paper-sim.toml")).expect("paper-sim"),
    )];
    for seed in 0..4 {
        let file = RandomScenario {
            seed,
            obstacles: 6,
            moving: 3,
            ..RandomScenario::default()
        }
        .generate(&deploy().join("models"));
        let s = Scenario::from_spec(file, &PathBuf::from("random.toml")).expect("valid");
        out.push((format!("random seed {seed} (6 obstacles, 3 moving)"), s));
    }
    out
}

#[test]
fn braking_keeps_a_vehicle_that_lost_its_link_out_of_spheres_it_would_coast_into() {
    let brake = Behaviour::Failsafe(Failsafe::Brake);
    let coast = Behaviour::Failsafe(Failsafe::ZeroVelocity);
    let (mut braked_total, mut coasted_total) = (0, 0);
    for (name, scenario) in scenarios() {
        let run = hexa_sim::run_lockstep(&scenario, |_| {}).expect("flies");
        assert_eq!(
            run.metrics.safety_violations, 0,
            "{name}: the flight itself"
        );
        let (count, braked, braked_least) = outages(&scenario, &run, brake);
        let (_, coasted, coasted_least) = outages(&scenario, &run, coast);
        let (_, planned, planned_least) = outages(&scenario, &run, Behaviour::PlannedInputs);
        eprintln!(
            "figure lost link, {name}: of {count} outages, inside r_safe within {FOLLOWED_S} s: \
             brake {braked} (least clearance {braked_least:.3} m), zero velocity {coasted} \
             ({coasted_least:.3} m), planned inputs then brake {planned} ({planned_least:.3} m)"
        );
        braked_total += braked;
        coasted_total += coasted;
    }
    // A stopped vehicle can still be run into by a mover (the plant knows no obstacles), so
    // braking cannot promise none, and on one flight it can lose to coasting by an outage or
    // two; over the flights it must enter the spheres clearly less often.
    assert!(
        2 * braked_total < coasted_total + coasted_total / 2,
        "braking entered r_safe in {braked_total} outages, coasting in {coasted_total}: \
         braking must enter at most three quarters as often"
    );
}
