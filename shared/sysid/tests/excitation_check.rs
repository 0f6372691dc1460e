//! The excitation check on flights of the paper's DMD plant (`deploy/models/paper-dmd.toml`,
//! sampled exactly under a zero-order hold) driven by the crate's multisine, with and without
//! the paper's velocity noise (uniform ±0.01): what it accepts, what it refuses and what it
//! names.

use hexa_model::{DmdcDynamics, Dynamics, ModelFile};
use hexa_sysid::{
    Dataset, Derivative, DmdcOptions, Excitation, ExcitationError, ExcitationOptions,
    ExcitationSpec, InputLimits, RankSelection, check_excitation, excitation_report, identify_dmdc,
};
use nalgebra::{DMatrix, Matrix4, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

const DT: f64 = 0.1;
const N: usize = 1000;
const BOUNDS: [f64; 4] = [1.0, 1.0, 1.0, 1.5];
/// The paper's velocity noise: uniform on ±0.01.
const NOISE: f64 = 0.01;

fn paper_dmd() -> DmdcDynamics {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../deploy/models/paper-dmd.toml");
    match ModelFile::load(&path)
        .expect("the paper's model loads")
        .dynamics
    {
        Dynamics::Dmdc(d) => d,
        Dynamics::EulerLagrange(_) => panic!("paper-dmd.toml is a DMD model"),
    }
}

/// The default multisine (the one `sysid-excite.toml` flies) at each sample.
fn multisine() -> Vec<Vector4<f64>> {
    let limits = InputLimits {
        input_max: BOUNDS,
        rate_max: [0.05; 4],
        period_s: DT,
    };
    let ex = Excitation::new(
        ExcitationSpec::default(),
        limits,
        [0.0, 0.0, 10.0, 0.0],
        N as f64 * DT,
        1,
    );
    (0..N).map(|k| ex.signal(k as f64 * DT)).collect()
}

/// The plant's response to `u`, measured with uniform noise of half-width `noise`.
fn fly(sys: &DmdcDynamics, u: &[Vector4<f64>], noise: f64) -> Dataset {
    let mut aug = DMatrix::<f64>::zeros(8, 8);
    for i in 0..4 {
        for j in 0..4 {
            aug[(i, j)] = sys.a[(i, j)] * DT;
            aug[(i, j + 4)] = sys.b[(i, j)] * DT;
        }
    }
    let e = aug.exp();
    let (ad, bd) = (
        Matrix4::from_fn(|i, j| e[(i, j)]),
        Matrix4::from_fn(|i, j| e[(i, j + 4)]),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut mu = Vector4::zeros();
    let (mut t, mut measured) = (Vec::new(), Vec::new());
    for (k, uk) in u.iter().enumerate() {
        t.push(k as f64 * DT);
        measured.push(if noise > 0.0 {
            mu + Vector4::from_fn(|_, _| rng.random_range(-noise..noise))
        } else {
            mu
        });
        mu = ad * mu + bd * uk;
    }
    Dataset::new("flight", t, measured, u.to_vec()).expect("valid data")
}

fn options() -> ExcitationOptions {
    ExcitationOptions {
        input_max: Some(BOUNDS),
    }
}

/// The indices of the flat channels, or a panic naming what came instead.
fn flat_channels(r: Result<impl std::fmt::Debug, ExcitationError>) -> (Vec<usize>, String) {
    match r {
        Err(e @ ExcitationError::FlatChannels { .. }) => {
            let ExcitationError::FlatChannels { channels, .. } = &e else {
                unreachable!()
            };
            (channels.iter().map(|c| c.index).collect(), e.to_string())
        }
        other => panic!("expected flat channels, got {other:?}"),
    }
}

#[test]
fn a_multisine_on_every_channel_passes_with_and_without_noise() {
    let sys = paper_dmd();
    for noise in [NOISE, 0.0] {
        let data = fly(&sys, &multisine(), noise);
        let report = check_excitation(&data, &options()).expect("the multisine excites");
        assert_eq!((report.numerical_rank, report.rank_above_noise), (8, 8));
        assert!(report.condition < 100.0, "{}", report.condition);
        let smallest = report.singular_values[7];
        assert!(
            smallest > 2.0 * report.noise_threshold,
            "s₈ {smallest} against τ {}",
            report.noise_threshold
        );
        for c in &report.channels {
            assert!(c.snr() > 30.0, "noise {noise}: {c}");
        }
        assert!(report.summary().contains("8 of 8"), "{}", report.summary());
    }
    // With noise the per-channel threshold is λ*(8/999) ≈ 1.43 times the noise σ = 0.01/√3.
    let report = excitation_report(&fly(&sys, &multisine(), NOISE), &options());
    for c in &report.channels {
        let expected = 1.43 * NOISE / 3f64.sqrt();
        assert!(
            (c.threshold / expected - 1.0).abs() < 0.1,
            "{c}: threshold {} against {expected}",
            c.threshold
        );
    }
}

#[test]
fn a_constant_channel_is_refused_with_its_name_and_figure() {
    let sys = paper_dmd();
    for (level, noise) in [(0.0, NOISE), (0.3, NOISE), (0.3, 0.0)] {
        let mut u = multisine();
        for v in &mut u {
            v[2] = level;
        }
        let (flat, msg) = flat_channels(check_excitation(&fly(&sys, &u, noise), &options()));
        assert_eq!(flat, [2], "{msg}");
        for needle in [
            "data flight",
            "command channel u[2] (μ_n,ref) is not excited: σ = ",
            "0.00 % of its bound 1 m/s",
        ] {
            assert!(msg.contains(needle), "{needle}: {msg}");
        }
        // Held at 0 the deviation is exactly 0; held at 0.3, the rounding of its mean.
        let std = excitation_report(&fly(&sys, &u, noise), &options()).channels[2].std;
        assert!(std < 1e-13, "{std}");
        assert_eq!(msg.contains("σ = 0 m/s"), level == 0.0, "{msg}");
        // Without noise the floor is the rounding level; with noise, the noise.
        let why = if noise > 0.0 {
            "× the velocity noise"
        } else {
            "the rounding level"
        };
        assert!(msg.contains(why), "{why}: {msg}");
    }
}

#[test]
fn a_single_excited_channel_is_refused_naming_the_three_others() {
    let sys = paper_dmd();
    let mut u = multisine();
    for v in &mut u {
        for c in 1..4 {
            v[c] = 0.0;
        }
    }
    let data = fly(&sys, &u, NOISE);
    let (flat, msg) = flat_channels(check_excitation(&data, &ExcitationOptions::default()));
    assert_eq!(flat, [1, 2, 3], "{msg}");
    assert!(
        msg.contains(
            "command channels u[1] (μ_m,ref), u[2] (μ_n,ref), u[3] (ω_ref) are not excited"
        ),
        "{msg}"
    );
    // The bound is not known here: no percentage.
    assert!(!msg.contains("bound"), "{msg}");
    // What the check prevents: the fit (on the filtered derivative, which always converts)
    // runs, and is far off.
    let fit = identify_dmdc(
        &data,
        &DmdcOptions {
            rank: RankSelection::Auto,
            derivative: Derivative::Filter { lambda: 1.0 },
            instrument: false,
        },
    )
    .expect("the fit itself does not refuse");
    assert!(
        fit.relative_error(&sys) > 0.5,
        "{}",
        fit.relative_error(&sys)
    );
}

#[test]
fn collinear_commands_leave_the_regressor_rank_deficient() {
    let sys = paper_dmd();
    let mut u = multisine();
    for v in &mut u {
        v[1] = v[0];
    }
    for noise in [NOISE, 0.0] {
        match check_excitation(&fly(&sys, &u, noise), &options()) {
            Err(
                ref e @ ExcitationError::RankDeficient {
                    rank, ref channels, ..
                },
            ) => {
                assert_eq!(rank, 7, "{e}");
                assert_eq!(channels, &[0, 1], "{e}");
                let msg = e.to_string();
                for needle in ["rank 7 of 8", "μ_l,ref (0.71)", "μ_m,ref (0.71)"] {
                    assert!(msg.contains(needle), "{needle}: {msg}");
                }
            }
            other => panic!("noise {noise}: expected a rank deficiency, got {other:?}"),
        }
    }
}

#[test]
fn a_channel_near_the_noise_is_refused_with_noise_and_accepted_without() {
    let sys = paper_dmd();
    // ω_ref at three times the noise on ω: above the per-channel floor, but the direction it
    // adds to Ω is below the noise threshold.
    let mut u = multisine();
    let sd = {
        let v: Vec<f64> = u.iter().map(|v| v[3]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    for v in &mut u {
        v[3] *= 3.0 * NOISE / 3f64.sqrt() / sd;
    }
    let noisy = fly(&sys, &u, NOISE);
    match check_excitation(&noisy, &options()) {
        Err(
            ref e @ ExcitationError::BelowNoise {
                rank, ref channels, ..
            },
        ) => {
            assert_eq!((rank, channels.as_slice()), (7, &[3][..]), "{e}");
            assert!(
                e.to_string().contains("u[3] (ω_ref) is not excited enough"),
                "{e}"
            );
        }
        other => panic!("expected a direction below the noise, got {other:?}"),
    }
    let fit = identify_dmdc(&noisy, &DmdcOptions::default()).expect("fit");
    assert!(
        fit.relative_error(&sys) > 0.1,
        "{}",
        fit.relative_error(&sys)
    );
    // The same commands without noise identify the plant exactly, and pass.
    let clean = fly(&sys, &u, 0.0);
    check_excitation(&clean, &options()).expect("noise-free data is determined");
    let fit = identify_dmdc(&clean, &DmdcOptions::default()).expect("fit");
    assert!(
        fit.relative_error(&sys) < 1e-6,
        "{}",
        fit.relative_error(&sys)
    );
}
