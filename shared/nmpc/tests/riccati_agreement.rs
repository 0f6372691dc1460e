//! The Riccati interior-point backend agrees with Clarabel run at tight tolerance on 1,000
//! random paper-sized QPs (N = 20, 3–4 soft rows per stage, bounds, rates and soft rows active)
//! and on N ∈ {10, 40, 80}: inputs within 1e-5, objective within 1e-9 relative, and the
//! multipliers the SQP's convergence test reads within 1e-4 of the multipliers' scale.
//!
//! **Why the tolerances are 1e-12…1e-14.** The inputs' weight is small (`R` = 0.002–0.02)
//! while the soft rows' multipliers reach `ρ` = 1000, and a row that is only weakly active (a
//! rate limit on the last input, whose sole effect on the cost is its own weight) leaves an
//! interior-point solution off by O(√μ) there: at 1e-10 both solvers' inputs stray ~1e-3 from
//! their own 1e-14 answers on such instances. So Riccati runs at 1e-14 (some instances end at
//! its reduced tolerance when f64 runs out, more at long horizons; they must agree all the same;
//! the outcome of these is sensitive to rounding, e.g. to the order of a matrix product) and
//! Clarabel at 1e-12, re-run at 1e-13 and 1e-14 on the ~1.5 % of instances where its inputs are
//! not yet within 1e-5 — Clarabel's own inputs move by up to ~8e-5 between those tolerances
//! there (`clarabel_self`, printed). The objectives agree to ~3e-11 at any of these tolerances.

mod random_qp;

use hexa_nmpc::ocp_qp::{OcpQp, OcpQpSolution, QpBackend};
use hexa_nmpc::{ClarabelBackend, QpSettings, RiccatiBackend};

const RICCATI_TOLERANCE: f64 = 1e-14;
const CLARABEL_TOLERANCES: [f64; 3] = [1e-12, 1e-13, 1e-14];

fn tight(tolerance: f64) -> QpSettings {
    QpSettings {
        tolerance: Some(tolerance),
        max_iterations: 200,
        iterative_refinement: true,
        ..QpSettings::default()
    }
}

/// The worst differences over a batch, and what it took.
#[derive(Default, Debug)]
struct Worst {
    input: f64,
    objective_rel: f64,
    reported_objective_rel: f64,
    dyn_multiplier_rel: f64,
    soft_multiplier_rel: f64,
    riccati_iterations: u32,
    clarabel_iterations: u32,
    riccati_reduced: u32,
    clarabel_escalated: u32,
    /// The largest change of Clarabel's inputs between its tolerances on one instance.
    clarabel_self: f64,
    instances: usize,
}

/// `½ xᵀQx + qᵀx + ½ uᵀRu + rᵀu + ρ Σ s` at a solution.
fn objective(qp: &OcpQp, sol: &OcpQpSolution) -> f64 {
    let mut f = 0.0;
    for (k, x) in sol.x.iter().enumerate() {
        f += (0.5 * qp.q_diag[k].component_mul(x) + qp.q[k]).dot(x);
    }
    for (k, u) in sol.u.iter().enumerate() {
        f += (0.5 * qp.r_diag[k].component_mul(u) + qp.r[k]).dot(u);
    }
    f + qp.slack_penalty * sol.slack.iter().flatten().sum::<f64>()
}

fn max_input_difference(a: &OcpQpSolution, b: &OcpQpSolution) -> f64 {
    a.u.iter()
        .zip(&b.u)
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
}

/// The backends for one set of dimensions.
struct Solvers {
    riccati: RiccatiBackend,
    /// At `CLARABEL_TOLERANCES`, tightest last.
    clarabel: Vec<ClarabelBackend>,
}

fn compare(qp: &OcpQp, s: &mut Solvers, w: &mut Worst) {
    let mut a = OcpQpSolution::new(&qp.dims);
    let mut b = OcpQpSolution::new(&qp.dims);
    let sa = s.riccati.solve(qp, &mut a).expect("riccati solves");
    let mut sb = s.clarabel[0].solve(qp, &mut b).expect("clarabel solves");
    assert!(!sb.reduced_accuracy);
    // Clarabel's own answers move by up to ~2e-5 between 1e-12 and 1e-14 on instances with a
    // weakly active row; climb its ladder until one agrees (and record how far it moved).
    for tighter in &mut s.clarabel[1..] {
        if max_input_difference(&a, &b) <= 1e-5 {
            break;
        }
        let mut c = OcpQpSolution::new(&qp.dims);
        let sc = tighter.solve(qp, &mut c).expect("clarabel solves");
        w.clarabel_self = w.clarabel_self.max(max_input_difference(&b, &c));
        w.clarabel_escalated += 1;
        b = c;
        sb = sc;
    }
    // Both objectives by one formula at each solver's point, and as reported.
    let (fa, fb) = (objective(qp, &a), objective(qp, &b));
    let objective_rel = (fa - fb).abs() / fb.abs().max(1.0);
    let reported_rel = (a.objective - b.objective).abs() / b.objective.abs().max(1.0);
    let scale = b
        .dyn_multiplier
        .iter()
        .map(|y| y.amax())
        .chain(b.soft_multiplier.iter().flatten().map(|v| v.abs()))
        .fold(1.0, f64::max);
    let dyn_rel = a
        .dyn_multiplier
        .iter()
        .zip(&b.dyn_multiplier)
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
        / scale;
    let soft_rel = a
        .soft_multiplier
        .iter()
        .flatten()
        .zip(b.soft_multiplier.iter().flatten())
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
        / scale;
    w.input = w.input.max(max_input_difference(&a, &b));
    w.objective_rel = w.objective_rel.max(objective_rel);
    w.reported_objective_rel = w.reported_objective_rel.max(reported_rel);
    w.dyn_multiplier_rel = w.dyn_multiplier_rel.max(dyn_rel);
    w.soft_multiplier_rel = w.soft_multiplier_rel.max(soft_rel);
    w.riccati_iterations = w.riccati_iterations.max(sa.iterations);
    w.clarabel_iterations = w.clarabel_iterations.max(sb.iterations);
    w.riccati_reduced += u32::from(sa.reduced_accuracy);
    w.instances += 1;
}

/// `count` instances per soft-row count in `soft`, seeds from `seed0`.
fn run(n: usize, soft: &[usize], count: u64, seed0: u64) -> Worst {
    let model = random_qp::model();
    let mut w = Worst::default();
    for &m in soft {
        let dims = random_qp::dims(&model, n, m);
        let mut solvers = Solvers {
            riccati: RiccatiBackend::new(&dims, &tight(RICCATI_TOLERANCE)),
            clarabel: CLARABEL_TOLERANCES
                .iter()
                .map(|&t| ClarabelBackend::new(&dims, &tight(t)))
                .collect(),
        };
        for i in 0..count {
            let seed = seed0 + 1000 * m as u64 + i;
            let obstacles = (i as usize) % (m + 1);
            let qp = random_qp::instance(&model, n, m, obstacles, seed);
            compare(&qp, &mut solvers, &mut w);
        }
    }
    w
}

fn check(w: &Worst) {
    println!("{w:?}");
    assert!(w.input <= 1e-5, "{w:?}");
    assert!(w.objective_rel <= 1e-9, "{w:?}");
    assert!(w.reported_objective_rel <= 1e-9, "{w:?}");
    assert!(w.dyn_multiplier_rel <= 1e-4, "{w:?}");
    assert!(w.soft_multiplier_rel <= 1e-4, "{w:?}");
    // Some instances end at the reduced tolerance (f64 exhausted before 1e-14: the factor
    // loses definiteness, the best iterate is returned); they must still agree, and stay a
    // minority. It rises with N (measured 0/60 at N = 10, 11/1000 at 20, 4/40 at 40, 5/20 at 80).
    assert!(w.riccati_reduced as usize * 3 <= w.instances, "{w:?}");
}

#[test]
fn agrees_with_clarabel_on_1000_paper_sized_instances() {
    let w = run(20, &[3, 4], 500, 1);
    assert_eq!(w.instances, 1000);
    check(&w);
}

#[test]
fn agrees_with_clarabel_on_short_and_long_horizons() {
    for (n, count) in [(10, 60), (40, 40), (80, 20)] {
        let w = run(n, &[3, 4], count / 2, 77 + n as u64);
        assert_eq!(w.instances, count as usize);
        check(&w);
    }
}
