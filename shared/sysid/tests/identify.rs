//! DMDc and Euler–Lagrange identification on data whose truth is known.

use hexa_model::{DmdcDynamics, Dynamics, EulerLagrangeDynamics};
use hexa_sysid::{
    Dataset, Derivative, DmdcOptions, ElOptions, Identifiability, RankSelection, ZetaBound,
    identify_dmdc, identify_el,
};
use nalgebra::{DMatrix, Matrix4, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// A random stable `A` (spectral abscissa ≤ −0.3) and a random `B`.
fn random_system(rng: &mut ChaCha8Rng) -> DmdcDynamics {
    let mut n = || -> f64 { StandardNormal.sample(&mut *rng) };
    let r = Matrix4::from_fn(|_, _| n());
    let b = Matrix4::from_fn(|_, _| n());
    // ‖R‖₂ ≤ ‖R‖_F bounds every eigenvalue's real part.
    let a = r - Matrix4::identity() * (r.norm() + 0.3);
    DmdcDynamics { a, b }
}

/// Exact zero-order-hold samples of `μ̇ = Aμ + Bu` under random held inputs.
fn exact_data(
    sys: &DmdcDynamics,
    n: usize,
    dt: f64,
    rng: &mut ChaCha8Rng,
    zero_u4: bool,
) -> Dataset {
    let mut aug = DMatrix::<f64>::zeros(8, 8);
    for i in 0..4 {
        for j in 0..4 {
            aug[(i, j)] = sys.a[(i, j)] * dt;
            aug[(i, j + 4)] = sys.b[(i, j)] * dt;
        }
    }
    let e = aug.exp();
    let (ad, bd) = (
        Matrix4::from_fn(|i, j| e[(i, j)]),
        Matrix4::from_fn(|i, j| e[(i, j + 4)]),
    );
    let mut mu = Vector4::zeros();
    let (mut t, mut mus, mut us) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..n {
        let mut u = Vector4::from_fn(|_, _| rng.random_range(-1.0..1.0));
        if zero_u4 {
            u[3] = 0.0;
        }
        t.push(k as f64 * dt);
        mus.push(mu);
        us.push(u);
        mu = ad * mu + bd * u;
    }
    Dataset::new("exact", t, mus, us).expect("valid data")
}

fn rel(a: &Matrix4<f64>, b: &Matrix4<f64>, ta: &Matrix4<f64>, tb: &Matrix4<f64>) -> f64 {
    (((a - ta).norm_squared() + (b - tb).norm_squared()) / (ta.norm_squared() + tb.norm_squared()))
        .sqrt()
}

#[test]
fn dmdc_recovers_a_random_stable_system_exactly_from_noise_free_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for trial in 0..5 {
        let sys = random_system(&mut rng);
        let data = exact_data(&sys, 400, 0.1, &mut rng, false);
        for rank in [
            RankSelection::Auto,
            RankSelection::Full,
            RankSelection::Fixed(8),
        ] {
            let fit = identify_dmdc(
                &data,
                &DmdcOptions {
                    rank,
                    derivative: Derivative::Zoh,
                    instrument: false,
                },
            )
            .expect("fit");
            assert_eq!(fit.rank, 8, "trial {trial}, {rank}");
            let e = fit.relative_error(&sys);
            assert!(e < 1e-9, "trial {trial}, {rank}: relative error {e:e}");
        }
    }
}

#[test]
fn rank_selection_drops_an_unexcited_channel_and_truncates_on_request() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let sys = random_system(&mut rng);
    let data = exact_data(&sys, 400, 0.1, &mut rng, true);
    let opts = |rank| DmdcOptions {
        rank,
        derivative: Derivative::Zoh,
        instrument: false,
    };
    // u4 ≡ 0: Ω has rank 7, the optimal threshold finds it, and the minimum-norm solution
    // leaves B's fourth column at zero while the rest stays exact.
    let fit = identify_dmdc(&data, &opts(RankSelection::Auto)).expect("fit");
    assert_eq!(fit.rank, 7);
    assert!(fit.singular_values[7] < 1e-12 * fit.singular_values[0]);
    assert!(fit.b.column(3).norm() < 1e-9, "{}", fit.b);
    let mut truth = sys.clone();
    truth.b.column_mut(3).fill(0.0);
    assert!(fit.relative_error(&truth) < 1e-9);
    // Energy: the kept rank is the smallest reaching the fraction.
    // Truncated fits are taken on the filtered derivative: a heavily truncated discrete fit
    // can have an eigenvalue at 0 and no logarithm (the zoh path refuses it, checked below).
    let filt = |rank| DmdcOptions {
        rank,
        derivative: Derivative::Filter { lambda: 1.0 },
        instrument: false,
    };
    let fit = identify_dmdc(&data, &filt(RankSelection::Energy(0.9))).expect("fit");
    let s2: Vec<f64> = fit.singular_values.iter().map(|s| s * s).collect();
    let total: f64 = s2.iter().sum();
    let r = fit.rank;
    assert!(s2[..r].iter().sum::<f64>() >= 0.9 * total * (1.0 - 1e-12));
    assert!(s2[..r - 1].iter().sum::<f64>() < 0.9 * total);
    // A fixed low rank is honoured and fits worse than the full one.
    let low = identify_dmdc(&data, &filt(RankSelection::Fixed(6))).expect("fit");
    let full = identify_dmdc(&data, &filt(RankSelection::Full)).expect("fit");
    assert_eq!((low.rank, full.rank), (6, 7));
    assert!(
        rel(&low.a, &low.b, &truth.a, &truth.b) > 2.0 * rel(&full.a, &full.b, &truth.a, &truth.b)
    );
    let refused = identify_dmdc(&data, &opts(RankSelection::Fixed(2)));
    assert!(
        refused
            .as_ref()
            .err()
            .is_some_and(|e| e.to_string().contains("no continuous-time")),
        "{refused:?}"
    );
}

/// An EL model with a ≠ 0, b = 0 and moderate time constants.
fn el_truth() -> EulerLagrangeDynamics {
    let zeta = [
        1.25, 0.01, 1.17, 0.02, 0.28, 0.39, 0.1, 0.05, 0.123, 0.73, 0.3, 0.2, -0.3, 0.56, -0.05,
        1.0, 0.1, -0.01, 1.014,
    ];
    EulerLagrangeDynamics::new(zeta, 0.15, 0.0).expect("regular H")
}

/// Finely simulated EL data, sampled at `dt`, from smooth inputs held over each sample (so the
/// filter's linear interpolation of μ between samples is accurate).
fn el_data(model: &EulerLagrangeDynamics, dt: f64, n: usize) -> Dataset {
    let dynamics = Dynamics::EulerLagrange(model.clone());
    let freqs = [[0.11, 0.37], [0.13, 0.29], [0.17, 0.41], [0.07, 0.23]];
    let u_at = |t: f64| {
        Vector4::from_fn(|c, _| {
            0.5 * (freqs[c][0] * t).sin() + 0.3 * (freqs[c][1] * t + c as f64).sin()
        })
    };
    let h = dt / 20.0;
    let mut mu = Vector4::zeros();
    let (mut ts, mut mus, mut us) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..n {
        let t = k as f64 * dt;
        ts.push(t);
        mus.push(mu);
        us.push(u_at(t));
        for _ in 0..20 {
            let u = u_at(t);
            let f = |m: &Vector4<f64>| dynamics.accel(m, &u);
            let k1 = f(&mu);
            let k2 = f(&(mu + k1 * (0.5 * h)));
            let k3 = f(&(mu + k2 * (0.5 * h)));
            let k4 = f(&(mu + k3 * h));
            mu += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
    }
    Dataset::new("el", ts, mus, us).expect("valid data")
}

#[test]
fn el_reports_what_the_data_cannot_identify_and_fits_the_rest() {
    let truth = el_truth();
    let data = el_data(&truth, 0.01, 12_000);
    let fit = identify_el(
        &data,
        &ElOptions {
            a: 0.15,
            b: 0.0,
            ..ElOptions::default()
        },
    )
    .expect("fit");
    let status = |i: usize| &fit.params[i - 1].status;
    // b = 0: ζ6, ζ15, ζ18 multiply b.
    for i in [6, 15, 18] {
        assert!(
            matches!(status(i), Identifiability::NotIdentifiable { reason } if reason.contains("b = 0")),
            "ζ{i}: {:?}",
            status(i)
        );
        assert_eq!(fit.zeta[i - 1], 0.0);
    }
    // a² ζ8 + ζ9 is seen, not each.
    assert!(matches!(status(8), Identifiability::Combination { with } if with == &vec![9]));
    assert!(matches!(status(9), Identifiability::Combination { with } if with == &vec![8]));
    let h44 = 0.15f64.powi(2) * fit.zeta[7] + fit.zeta[8];
    let h44_true = 0.15f64.powi(2) * truth.zeta[7] + truth.zeta[8];
    assert!(
        (h44 - h44_true).abs() < 0.02 * h44_true,
        "{h44} vs {h44_true}"
    );
    // The identified parameters come back within 3 % (or 0.01 absolute).
    for i in [1, 2, 3, 4, 5, 7, 10, 11, 12, 13, 14, 16, 17, 19] {
        let (got, want) = (fit.zeta[i - 1], truth.zeta[i - 1]);
        assert!(
            matches!(status(i), Identifiability::Identified),
            "ζ{i}: {:?}",
            status(i)
        );
        assert!(
            (got - want).abs() < 0.03 * want.abs() + 0.01,
            "ζ{i}: {got} vs {want}"
        );
    }
    // With a = b = 0 seven parameters are reported, each naming its factor.
    let fit0 = identify_el(&data, &ElOptions::default()).expect("fit");
    let unident: Vec<usize> = fit0
        .params
        .iter()
        .filter(|p| matches!(p.status, Identifiability::NotIdentifiable { .. }))
        .map(|p| p.index)
        .collect();
    assert_eq!(unident, vec![6, 7, 8, 12, 15, 17, 18]);
}

#[test]
fn el_bounds_are_enforced_by_clarabel() {
    let truth = el_truth();
    let data = el_data(&truth, 0.01, 6_000);
    let base = ElOptions {
        a: 0.15,
        ..ElOptions::default()
    };
    let free = identify_el(&data, &base).expect("fit");
    // Bound ζ10 (≈ 0.73) and ζ1 (≈ 1.25) below their estimates: both must sit on their bounds;
    // an inactive bound changes nothing.
    let bounds: Vec<ZetaBound> = ["10::0.5", "1::1.2", "16:-5:5"]
        .iter()
        .map(|s| s.parse().expect("bound"))
        .collect();
    let fit = identify_el(&data, &ElOptions { bounds, ..base }).expect("fit");
    assert!(fit.bounded);
    assert!(
        (fit.zeta[9] - 0.5).abs() < 1e-6 && fit.params[9].at_bound,
        "{}",
        fit.zeta[9]
    );
    assert!(
        (fit.zeta[0] - 1.2).abs() < 1e-6 && fit.params[0].at_bound,
        "{}",
        fit.zeta[0]
    );
    assert!((fit.zeta[15] - free.zeta[15]).abs() < 1e-4 && !fit.params[15].at_bound);
    // Constraining ζ1, ζ10 costs equation error on u_l only.
    assert!(fit.residual_rms[0] > free.residual_rms[0]);
    for bad in ["0:1:2", "20::", "3:2:1", "1:x:", "1:2"] {
        assert!(bad.parse::<ZetaBound>().is_err(), "{bad}");
    }
}

#[test]
fn the_dead_time_scan_finds_a_delay_of_two_samples() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let sys = random_system(&mut rng);
    let data = exact_data(&sys, 400, 0.1, &mut rng, false);
    // Delay the commands' effect by two samples: the logged command at k acts from k + 2.
    let mut delayed = data.clone();
    for k in 0..data.len() {
        delayed.u[k] = data.u[(k + 2).min(data.len() - 1)];
    }
    let scan = hexa_sysid::dead_time_scan(&delayed, 4);
    let best = scan.iter().min_by(|a, b| a.1.total_cmp(&b.1)).map(|b| b.0);
    assert_eq!(best, Some(2), "{scan:?}");
    assert!(scan[2].1 < 1e-9 && scan[0].1 > 1e-3, "{scan:?}");
}
