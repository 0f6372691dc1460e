//! NMPC solve-time benchmark: the closed loop of `paper-sim` on the lockstep clock for every
//! horizon N ∈ {10, 20, 40, 80} and obstacle count {0, 3, 10, 50}, with each QP backend
//! (Clarabel, Riccati) on the same problems, printing the distribution of whole-tick times,
//! the interior-point iterations and the cost per iteration, and the Riccati backend's speed-up
//! over Clarabel — so growth in N and in the number of obstacles is visible side by side.
//!
//! `cargo bench -p hexa-sim --bench nmpc [-- --ticks 300 --n 10,20 --obstacles 0,3 --backends riccati]`
//!
//! The last two columns are this thread's CPU time per tick (plant and metrics included) and
//! the share of the run it spent queued for a CPU (Linux `schedstat`): on a shared machine the
//! tick percentiles include that queueing, the CPU time does not.
//!
//! The default build targets the baseline x86-64 CPU. Native code generation is an opt-in:
//! `RUSTFLAGS="-C target-cpu=native" cargo bench -p hexa-sim --bench nmpc` (the header line
//! says which was used; it builds into the same `target/`, so expect a full rebuild).

use hexa_nmpc::ocp_qp::OcpQpDims;
use hexa_nmpc::{ClarabelBackend, QpBackendKind, QpSettings};
use hexa_scenario::{ObstacleSpec, Scenario};
use hexa_sim::Metrics;
use std::path::PathBuf;

fn arg_list(args: &[String], flag: &str, default: &[usize]) -> Vec<usize> {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1))
        .map(|v| v.split(',').filter_map(|s| s.parse().ok()).collect())
        .unwrap_or_else(|| default.to_vec())
}

fn backends(args: &[String]) -> Vec<QpBackendKind> {
    let all = [QpBackendKind::Clarabel, QpBackendKind::Riccati];
    let Some(list) = args
        .iter()
        .position(|a| a == "--backends")
        .and_then(|i| args.get(i + 1))
    else {
        return all.to_vec();
    };
    all.into_iter()
        .filter(|b| list.split(',').any(|name| name == backend_name(*b)))
        .collect()
}

fn backend_name(b: QpBackendKind) -> &'static str {
    match b {
        QpBackendKind::Clarabel => "clarabel",
        QpBackendKind::Riccati => "riccati",
    }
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

/// This thread's time on a CPU and waiting for one \[ns\] (Linux `schedstat`), so a run on a
/// shared machine shows how much of its wall time was spent queued behind other work.
fn schedstat() -> Option<(u64, u64)> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let mut fields = text.split_whitespace().map(|f| f.parse::<u64>().ok());
    Some((fields.next()??, fields.next()??))
}

fn per_iteration_us(m: &Metrics) -> f64 {
    m.solve_ms.mean * 1e3 / m.qp_iterations_mean.max(1e-9)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ticks = arg_list(&args, "--ticks", &[300])[0];
    let horizons = arg_list(&args, "--n", &[10, 20, 40, 80]);
    let counts = arg_list(&args, "--obstacles", &[0, 3, 10, 50]);
    let backends = backends(&args);
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios/paper-sim.toml");
    let base = Scenario::load(&path).expect("paper-sim loads");
    println!(
        "NMPC tick time, closed loop of paper-sim ({ticks} ticks each, lockstep, {})",
        if cfg!(target_feature = "avx2") {
            "target-cpu with AVX2"
        } else {
            "default target-cpu"
        }
    );
    println!(
        "{:>4} {:>5} {:>6} {:>6} {:>9} | {:>8} {:>8} {:>8} {:>8} | {:>6} {:>7} {:>10} {:>12} | {:>9} {:>9} | {:>9} {:>7}",
        "N",
        "obst",
        "vars",
        "rows",
        "backend",
        "p50 ms",
        "p99 ms",
        "max ms",
        "mean ms",
        "SQP/t",
        "IPM/t",
        "us/IPM-it",
        "us/IPM-it/N",
        "p50 ×",
        "us/it ×",
        "cpu ms/t",
        "queued%"
    );
    for &n in &horizons {
        for &count in &counts {
            let mut clarabel: Option<Metrics> = None;
            for &backend in &backends {
                let mut s = base.clone();
                s.spec.obstacles = field(&base, count);
                s.spec.run.duration_s = ticks as f64 * s.spec.run.period_s;
                s.spec.run.metrics_from_s = 0.0;
                let nmpc = &mut s.spec.controller.nmpc;
                nmpc.horizon = n;
                nmpc.obstacle_slots = count.max(1);
                nmpc.qp.backend = backend;
                let dims = OcpQpDims {
                    horizon: n,
                    soft_per_stage: nmpc.obstacle_slots,
                    soft_columns: vec![0, 1, 2],
                    jacobian_pattern: s.controller_model.discrete_jacobian_pattern(),
                };
                let (vars, n_eq, n_in) = ClarabelBackend::new(&dims, &QpSettings::default()).size();
                let before = schedstat();
                let r = hexa_sim::run_lockstep(&s, |_| {}).expect("runs");
                let m = r.metrics;
                // CPU time per tick (plant and metrics included) and the share of the run
                // spent waiting for a CPU.
                let (cpu, queued) = match (before, schedstat()) {
                    (Some((c0, w0)), Some((c1, w1))) => {
                        let (c, w) = ((c1 - c0) as f64, (w1 - w0) as f64);
                        (
                            format!("{:.3}", c * 1e-6 / m.ticks as f64),
                            format!("{:.0}", 100.0 * w / (c + w).max(1.0)),
                        )
                    }
                    _ => ("-".to_string(), "-".to_string()),
                };
                let per_iter_us = per_iteration_us(&m);
                // Speed-up of this backend over Clarabel on the same problems (Clarabel = 1).
                let (p50_x, it_x) = match &clarabel {
                    Some(c) => (
                        format!("{:.2}", c.solve_ms.p50 / m.solve_ms.p50),
                        format!("{:.2}", per_iteration_us(c) / per_iter_us),
                    ),
                    None => ("-".to_string(), "-".to_string()),
                };
                println!(
                    "{:>4} {:>5} {:>6} {:>6} {:>9} | {:>8.3} {:>8.3} {:>8.3} {:>8.3} | {:>6.2} {:>7.1} {:>10.1} {:>12.2} | {:>9} {:>9} | {:>9} {:>7}",
                    n,
                    count,
                    vars,
                    n_eq + n_in,
                    backend_name(backend),
                    m.solve_ms.p50,
                    m.solve_ms.p99,
                    m.solve_ms.max,
                    m.solve_ms.mean,
                    m.sqp_iterations_mean,
                    m.qp_iterations_mean,
                    per_iter_us,
                    per_iter_us / n as f64,
                    p50_x,
                    it_x,
                    cpu,
                    queued,
                );
                if backend == QpBackendKind::Clarabel {
                    clarabel = Some(m);
                }
            }
        }
    }
}
