//! NMPC solve-time benchmark: the closed loop of `paper-sim` on the lockstep clock for every
//! horizon N ∈ {10, 20, 40, 80} and obstacle count {0, 3, 10, 50}, printing the distribution
//! of whole-tick times and the cost per interior-point iteration, so growth in N and in the
//! number of obstacles is visible side by side in one run.
//!
//! `cargo bench -p hexa-sim --bench nmpc [-- --ticks 300 --n 10,20 --obstacles 0,3]`

use hexa_nmpc::ocp_qp::OcpQpDims;
use hexa_nmpc::{ClarabelBackend, QpSettings};
use hexa_scenario::{ObstacleSpec, Scenario};
use std::path::PathBuf;

fn arg_list(args: &[String], flag: &str, default: &[usize]) -> Vec<usize> {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1))
        .map(|v| v.split(',').filter_map(|s| s.parse().ok()).collect())
        .unwrap_or_else(|| default.to_vec())
}

/// The scenario's obstacles, then a seeded random field near the path, `count` in all.
fn field(scenario: &Scenario, count: usize) -> Vec<ObstacleSpec> {
    let mut out = scenario.spec.obstacles.clone();
    let extra = count.saturating_sub(out.len());
    out.extend(hexa_scenario::random_field(
        &scenario.spec.reference,
        extra,
        42,
        100,
    ));
    out.truncate(count);
    out
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ticks = arg_list(&args, "--ticks", &[300])[0];
    let horizons = arg_list(&args, "--n", &[10, 20, 40, 80]);
    let counts = arg_list(&args, "--obstacles", &[0, 3, 10, 50]);
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios/paper-sim.toml");
    let base = Scenario::load(&path).expect("paper-sim loads");
    println!(
        "NMPC tick time, closed loop of paper-sim ({ticks} ticks each, lockstep, Clarabel, {})",
        if cfg!(target_feature = "avx2") {
            "target-cpu with AVX2"
        } else {
            "default target-cpu"
        }
    );
    println!(
        "{:>4} {:>5} {:>6} {:>6} | {:>8} {:>8} {:>8} {:>8} | {:>6} {:>7} {:>10} {:>12}",
        "N",
        "obst",
        "vars",
        "rows",
        "p50 ms",
        "p99 ms",
        "max ms",
        "mean ms",
        "SQP/t",
        "IPM/t",
        "us/IPM-it",
        "us/IPM-it/N"
    );
    for &n in &horizons {
        for &count in &counts {
            let mut s = base.clone();
            s.spec.obstacles = field(&base, count);
            s.spec.run.duration_s = ticks as f64 * s.spec.run.period_s;
            s.spec.run.metrics_from_s = 0.0;
            let nmpc = &mut s.spec.controller.nmpc;
            nmpc.horizon = n;
            nmpc.obstacle_slots = count.max(1);
            let dims = OcpQpDims {
                horizon: n,
                soft_per_stage: nmpc.obstacle_slots,
                soft_columns: vec![0, 1, 2],
                jacobian_pattern: s.controller_model.discrete_jacobian_pattern(),
            };
            let (vars, n_eq, n_in) = ClarabelBackend::new(&dims, &QpSettings::default()).size();
            let r = hexa_sim::run_lockstep(&s, |_| {}).expect("runs");
            let m = &r.metrics;
            let per_iter_us = m.solve_ms.mean * 1e3 / m.qp_iterations_mean.max(1e-9);
            println!(
                "{:>4} {:>5} {:>6} {:>6} | {:>8.3} {:>8.3} {:>8.3} {:>8.3} | {:>6.2} {:>7.1} {:>10.1} {:>12.2}",
                n,
                count,
                vars,
                n_eq + n_in,
                m.solve_ms.p50,
                m.solve_ms.p99,
                m.solve_ms.max,
                m.solve_ms.mean,
                m.sqp_iterations_mean,
                m.qp_iterations_mean,
                per_iter_us,
                per_iter_us / n as f64,
            );
        }
    }
}
