//! The paper's scenario flown in lockstep: zero safety violations, zero solver failures, the
//! tracking bar, and the same trajectory bit for bit on a second run (determinism) — with
//! each QP backend (`_clarabel` / `_riccati` variants of the closed-loop tests).
//! Over noise seeds 2–6 both backends stay safe and match in clearance and tracking.
//! Asserted on correctness only — solve times are measured by the benchmark, not here.

use hexa_nmpc::QpBackendKind;
use hexa_scenario::Scenario;
use hexa_sim::run_lockstep;
use std::path::PathBuf;

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../deploy/scenarios")
        .join(name);
    Scenario::load(&path).expect("scenario loads")
}

fn scenario_with(name: &str, backend: QpBackendKind) -> Scenario {
    let mut s = scenario(name);
    s.spec.controller.nmpc.qp.backend = backend;
    s
}

#[test]
fn paper_sim_lockstep_is_safe_deterministic_and_tracks_clarabel() {
    paper_sim_lockstep_is_safe_deterministic_and_tracks(QpBackendKind::Clarabel);
}

#[test]
fn paper_sim_lockstep_is_safe_deterministic_and_tracks_riccati() {
    paper_sim_lockstep_is_safe_deterministic_and_tracks(QpBackendKind::Riccati);
}

#[test]
fn clear_and_noise_only_meet_their_tracking_bars_clarabel() {
    clear_and_noise_only_meet_their_tracking_bars(QpBackendKind::Clarabel);
}

#[test]
fn clear_and_noise_only_meet_their_tracking_bars_riccati() {
    clear_and_noise_only_meet_their_tracking_bars(QpBackendKind::Riccati);
}

fn paper_sim_lockstep_is_safe_deterministic_and_tracks(backend: QpBackendKind) {
    let s = scenario_with("paper-sim.toml", backend);
    let a = run_lockstep(&s, |_| {}).expect("runs");
    let m = &a.metrics;
    assert_eq!(m.ticks, 1000);
    println!("{backend:?}: {}", m.summary());
    assert_eq!(m.safety_violations, 0, "{}", m.summary());
    assert_eq!(m.solver_failures, 0, "{}", m.summary());
    assert_eq!(m.rejected_states, 0);
    assert!(m.rmse_pos_m <= 0.25, "{}", m.summary());
    let clearance = m.min_clearance_m.expect("obstacles present");
    assert!(clearance >= m.safety_radius_m, "{}", m.summary());
    let b = run_lockstep(&s, |_| {}).expect("runs");
    assert_eq!(a.trajectory.len(), b.trajectory.len());
    assert!(
        a.trajectory.iter().zip(&b.trajectory).all(|(p, q)| p == q),
        "two lockstep runs of one seed give the same trajectory bit for bit"
    );
    assert_eq!(
        a.ticks.iter().map(|t| t.command).collect::<Vec<_>>(),
        b.ticks.iter().map(|t| t.command).collect::<Vec<_>>()
    );
}

fn clear_and_noise_only_meet_their_tracking_bars(backend: QpBackendKind) {
    let clear = run_lockstep(&scenario_with("clear.toml", backend), |_| {})
        .expect("runs")
        .metrics;
    assert!(clear.rmse_pos_m <= 0.002, "{}", clear.summary());
    assert_eq!(clear.min_clearance_m, None);
    let noisy = run_lockstep(&scenario_with("paper-noise.toml", backend), |_| {})
        .expect("runs")
        .metrics;
    assert!(noisy.rmse_pos_m <= 0.05, "{}", noisy.summary());
    assert_eq!(noisy.solver_failures, 0);
}

#[test]
fn another_seed_gives_another_noise_realisation() {
    let mut s = scenario("paper-noise.toml");
    s.spec.run.duration_s = 5.0;
    let a = run_lockstep(&s, |_| {}).expect("runs");
    s.spec.run.seed += 1;
    let b = run_lockstep(&s, |_| {}).expect("runs");
    assert_ne!(a.ticks[3].measured, b.ticks[3].measured);
}

#[test]
fn progress_is_reported_every_simulated_second() {
    let mut s = scenario("clear.toml");
    s.spec.run.duration_s = 3.0;
    let mut seen = Vec::new();
    let r = run_lockstep(&s, |p| seen.push(p.t_s)).expect("runs");
    assert_eq!(seen.len(), 3, "{seen:?}");
    assert_eq!(
        r.trajectory.len(),
        30 * 10 + 1,
        "every substep and the final state"
    );
}

#[test]
fn command_dead_time_delays_the_first_effect() {
    let mut s = scenario("clear.toml");
    s.spec.run.duration_s = 2.0;
    s.spec.plant.command_delay_s = 0.3;
    let r = run_lockstep(&s, |_| {}).expect("runs");
    // From rest, with no wind, the velocities stay exactly zero until the first command acts.
    for sample in &r.trajectory {
        let moving = sample.x.iter().skip(4).any(|v| *v != 0.0);
        if sample.t_s <= 0.3 + 1e-9 {
            assert!(
                !moving,
                "moving at t = {} before the dead time ended",
                sample.t_s
            );
        }
    }
    assert!(
        r.trajectory.iter().any(|s| s.t_s > 0.35 && s.x[4] != 0.0),
        "then it moves"
    );
    let none = {
        let mut s0 = scenario("clear.toml");
        s0.spec.run.duration_s = 2.0;
        run_lockstep(&s0, |_| {}).expect("runs")
    };
    assert!(
        none.trajectory
            .iter()
            .any(|s| s.t_s > 0.005 && s.t_s < 0.05 && s.x[4] != 0.0)
    );
}

/// The backends differ by QP tolerance-level details only, so over several noise seeds both
/// stay safe and their clearances and tracking match closely (evidence for the default).
#[test]
fn both_backends_are_equally_safe_and_track_alike_over_noise_seeds() {
    for seed in 2..=6 {
        let run = |backend| {
            let mut s = scenario_with("paper-sim.toml", backend);
            s.spec.run.seed = seed;
            run_lockstep(&s, |_| {}).expect("runs").metrics
        };
        let c = run(QpBackendKind::Clarabel);
        let r = run(QpBackendKind::Riccati);
        println!(
            "seed {seed}: clarabel rmse {:.4} clearance {:.3} | riccati rmse {:.4} clearance {:.3}",
            c.rmse_pos_m,
            c.min_clearance_m.unwrap_or(f64::NAN),
            r.rmse_pos_m,
            r.min_clearance_m.unwrap_or(f64::NAN)
        );
        for m in [&c, &r] {
            assert_eq!(m.safety_violations, 0, "{}", m.summary());
            assert_eq!(m.solver_failures, 0, "{}", m.summary());
            let clearance = m.min_clearance_m.expect("obstacles present");
            assert!(clearance >= m.safety_radius_m, "{}", m.summary());
        }
        let (cc, rc) = (
            c.min_clearance_m.expect("obstacles"),
            r.min_clearance_m.expect("obstacles"),
        );
        assert!((cc - rc).abs() <= 0.02, "seed {seed}: {cc} vs {rc}");
        assert!(
            (c.rmse_pos_m - r.rmse_pos_m).abs() <= 0.1 * c.rmse_pos_m,
            "seed {seed}: rmse {} vs {}",
            c.rmse_pos_m,
            r.rmse_pos_m
        );
    }
}
