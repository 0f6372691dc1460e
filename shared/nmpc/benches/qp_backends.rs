//! QP-only benchmark: the same random paper-sized stage QPs (the generator of the agreement
//! tests) solved by Clarabel and by the Riccati backend at the paper's tolerance (1e-6), for
//! N ∈ {10, 20, 40, 80}, printing the time per solve, the interior-point iterations and the cost
//! per iteration (each instance timed as the fastest of a few repeats, so load on the machine
//! shows less) — the per-iteration cost of the Riccati backend grows linearly in N.
//!
//! `cargo bench -p hexa-nmpc --bench qp_backends [-- --n 20 --instances 50 --soft 4]`
//!
//! Native code generation is an opt-in: `RUSTFLAGS="-C target-cpu=native"` before the command.

#[path = "../tests/random_qp/mod.rs"]
mod random_qp;

use hexa_nmpc::ocp_qp::{OcpQp, OcpQpSolution, QpBackend};
use hexa_nmpc::{ClarabelBackend, QpSettings, RiccatiBackend};
use std::time::Instant;

fn arg(args: &[String], flag: &str) -> Option<String> {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1))
        .cloned()
}

/// Mean over instances of (fastest solve in µs, iterations). Each repeat is a pass over all
/// instances, so consecutive solves differ (a backend may warm-start a repeated QP).
fn measure(backend: &mut dyn QpBackend, instances: &[OcpQp], repeats: usize) -> (f64, f64) {
    let mut out = OcpQpSolution::new(&instances[0].dims);
    let mut best = vec![f64::INFINITY; instances.len()];
    let mut its = 0.0;
    for pass in 0..repeats {
        for (qp, best) in instances.iter().zip(best.iter_mut()) {
            let t = Instant::now();
            let stats = backend.solve(qp, &mut out).expect("solves");
            *best = best.min(t.elapsed().as_secs_f64() * 1e6);
            if pass == 0 {
                its += f64::from(stats.iterations);
            }
        }
    }
    let k = instances.len() as f64;
    (best.iter().sum::<f64>() / k, its / k)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let horizons: Vec<usize> = arg(&args, "--n")
        .map(|v| v.split(',').filter_map(|s| s.parse().ok()).collect())
        .unwrap_or_else(|| vec![10, 20, 40, 80]);
    let count: u64 = arg(&args, "--instances")
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let m: usize = arg(&args, "--soft")
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let model = random_qp::model();
    // One tolerance for both backends, so the times compare like with like.
    let settings = QpSettings {
        tolerance: Some(1e-6),
        ..QpSettings::default()
    };
    println!(
        "QP solve, {count} random instances per N, {m} soft rows per stage, tolerance {:e}, {}",
        settings.tolerance(),
        if cfg!(target_feature = "avx2") {
            "target-cpu with AVX2"
        } else {
            "default target-cpu"
        }
    );
    println!(
        "{:>4} | {:>12} {:>8} {:>10} | {:>12} {:>8} {:>10} {:>10} | {:>8} {:>8}",
        "N",
        "clarabel us",
        "its",
        "us/it",
        "riccati us",
        "its",
        "us/it",
        "us/it/N",
        "solve ×",
        "us/it ×"
    );
    for &n in &horizons {
        let dims = random_qp::dims(&model, n, m);
        let instances: Vec<_> = (0..count)
            .map(|i| random_qp::instance(&model, n, m, (i as usize) % (m + 1), 9000 + i))
            .collect();
        let (c_us, c_it) = measure(&mut ClarabelBackend::new(&dims, &settings), &instances, 3);
        let (r_us, r_it) = measure(&mut RiccatiBackend::new(&dims, &settings), &instances, 5);
        let (c_per, r_per) = (c_us / c_it, r_us / r_it);
        println!(
            "{:>4} | {:>12.1} {:>8.1} {:>10.2} | {:>12.1} {:>8.1} {:>10.2} {:>10.3} | {:>8.2} {:>8.2}",
            n,
            c_us,
            c_it,
            c_per,
            r_us,
            r_it,
            r_per,
            r_per / n as f64,
            c_us / r_us,
            c_per / r_per
        );
    }
}
