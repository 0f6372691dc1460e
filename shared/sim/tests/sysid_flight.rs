//! Identification flights end to end: excite the paper's DMD plant (`deploy/scenarios/sysid-*`),
//! identify `[A B]` by DMDc from what the controller measured, and compare with the plant's own
//! model; and the mismatched plant's extra dynamics.

use hexa_model::{Dynamics, Input, State};
use hexa_scenario::{MismatchSpec, Scenario, WindSpec};
use hexa_sim::{Plant, SimResult, Wind, run_lockstep};
use hexa_sysid::{Dataset, Derivative, DmdcOptions, RankSelection, identify_dmdc};
use std::path::PathBuf;

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../deploy/scenarios/{name}.toml"));
    Scenario::load(&path).expect("scenario loads")
}

fn dataset(result: &SimResult) -> Dataset {
    Dataset::new(
        "run",
        result.ticks.iter().map(|t| t.t_s).collect(),
        result
            .ticks
            .iter()
            .map(|t| t.measured.fixed_rows::<4>(4).into_owned())
            .collect(),
        result.ticks.iter().map(|t| t.command).collect(),
    )
    .expect("valid data")
}

fn identify_error(name: &str, seed: u64, instrument: bool) -> (f64, SimResult) {
    let mut sc = scenario(name);
    sc.spec.run.seed = seed;
    let result = run_lockstep(&sc, |_| {}).expect("run");
    let fit = identify_dmdc(
        &dataset(&result),
        &DmdcOptions {
            rank: RankSelection::Auto,
            derivative: Derivative::Zoh,
            instrument,
        },
    )
    .expect("fit");
    let Dynamics::Dmdc(truth) = &sc.plant_model.dynamics else {
        panic!("the excitation scenarios fly the DMD plant")
    };
    (fit.relative_error(truth), result)
}

#[test]
fn a_100_s_excitation_identifies_the_paper_dmd_plant_within_1_and_5_percent() {
    for instrument in [false, true] {
        let (clean, _) = identify_error("sysid-excite-clean", 1, instrument);
        assert!(
            clean < 1e-6,
            "noise-free, IV {instrument}: {:.3e} %",
            100.0 * clean
        );
    }
    // The paper's least squares on the scenario's seed; instrumental variables on five seeds
    // (least squares ranges 2.0–5.4 % over seeds 1–5: the noise's bias on the fast poles).
    let (noisy, result) = identify_error("sysid-excite", 1, false);
    assert!(noisy < 0.05, "paper noise, LS: {:.3} %", 100.0 * noisy);
    for seed in 1..=5 {
        let (iv, _) = identify_error("sysid-excite", seed, true);
        assert!(
            iv < 0.03,
            "paper noise, IV, seed {seed}: {:.3} %",
            100.0 * iv
        );
    }
    // The flight obeyed the NMPC's limits and stayed in a box around the start pose.
    let sc = scenario("sysid-excite");
    let nmpc = &sc.spec.controller.nmpc;
    let mut last = Input::zeros();
    for t in &result.ticks {
        for c in 0..4 {
            assert!(t.command[c].abs() <= nmpc.input_max[c] + 1e-12);
            assert!((t.command[c] - last[c]).abs() <= nmpc.input_rate_max[c] + 1e-12);
        }
        last = t.command;
    }
    let start = sc.spec.initial.pose;
    for s in &result.trajectory {
        let d = ((s.x[0] - start[0]).powi(2) + (s.x[1] - start[1]).powi(2)).sqrt();
        assert!(
            d < 10.0 && (s.x[2] - start[2]).abs() < 3.0,
            "left the box at t = {}",
            s.t_s
        );
    }
    // Every channel was excited.
    let ds = dataset(&result);
    for c in 0..4 {
        let rms = (ds.u.iter().map(|u| u[c] * u[c]).sum::<f64>() / ds.len() as f64).sqrt();
        assert!(rms > 0.1, "channel {c}: rms {rms}");
    }
}

#[test]
fn the_validation_flight_flies_a_different_signal() {
    let a = run_lockstep(&scenario("sysid-excite"), |_| {}).expect("run");
    let b = run_lockstep(&scenario("sysid-validate"), |_| {}).expect("run");
    let diff: f64 = a
        .ticks
        .iter()
        .zip(&b.ticks)
        .map(|(x, y)| (x.command - y.command).norm_squared())
        .sum();
    assert!(diff > 10.0, "{diff}");
}

#[test]
fn actuator_lag_and_drag_change_the_plant_as_specified() {
    let model = scenario("sysid-excite").plant_model;
    let run = |m: MismatchSpec| {
        let mut p = Plant::new(
            model.clone(),
            0.01,
            Wind::new(WindSpec::default(), 0),
            State::zeros(),
        )
        .expect("plant")
        .with_mismatch(m);
        let u = Input::new(1.0, 0.0, 0.0, 0.0);
        let mut at_02 = 0.0;
        for k in 0..2000 {
            if k == 20 {
                at_02 = p.state()[4];
            }
            p.advance(&u, 1, |_| {});
        }
        (at_02, p.state()[4])
    };
    let (fast, steady) = run(MismatchSpec::default());
    // μ̇_l = −0.5827 μ_l + 0.8048 u ...: the steady state is about 1.38 m/s.
    let (lagged, steady_lag) = run(MismatchSpec {
        actuator_lag_s: 0.3,
        ..Default::default()
    });
    assert!(lagged < 0.6 * fast, "{lagged} vs {fast}");
    assert!((steady_lag - steady).abs() < 1e-3 * steady);
    let (_, steady_drag) = run(MismatchSpec {
        quadratic_drag: [0.2, 0.0, 0.0, 0.0],
        ..Default::default()
    });
    // Drag balances: 0.2 v² takes its share, so the speed drops.
    assert!(steady_drag < 0.85 * steady, "{steady_drag} vs {steady}");
}
