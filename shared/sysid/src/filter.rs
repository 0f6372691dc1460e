//! The paper's first-order filter `F(s) = λ/(s + λ)`, discretised exactly for the way each
//! signal is sampled, and the filtered derivative `s F(s) x = λ (x − F x)`.
//!
//! * Commands are held between samples (zero-order hold), so
//!   `y_{k+1} = e y_k + (1 − e) u_k`, `e = exp(−λ Δt)`, is exact.
//! * Measured signals are continuous; between samples they are taken as linear (first-order
//!   hold): `y_{k+1} = e y_k + (1 − e) x_k + (1 − (1 − e)/(λ Δt)) (x_{k+1} − x_k)`.
//!
//! Each filter starts at its first sample (`y_0 = x_0`); the mismatch of that start decays as
//! `exp(−λ t)`, so fits drop the first [`settle_time_s`] seconds.

/// Seconds after which a start-up mismatch has decayed below `exp(−8)` ≈ 3·10⁻⁴.
pub fn settle_time_s(lambda: f64) -> f64 {
    8.0 / lambda
}

/// `F x` of a zero-order-held signal.
pub fn lowpass_zoh(x: &[f64], lambda: f64, dt: f64) -> Vec<f64> {
    let e = (-lambda * dt).exp();
    let mut y = Vec::with_capacity(x.len());
    let mut s = x.first().copied().unwrap_or(0.0);
    for &v in x {
        y.push(s);
        s = e * s + (1.0 - e) * v;
    }
    y
}

/// `F x` of a continuous signal, linear between samples.
pub fn lowpass_foh(x: &[f64], lambda: f64, dt: f64) -> Vec<f64> {
    let e = (-lambda * dt).exp();
    let c = 1.0 - (1.0 - e) / (lambda * dt);
    let mut y = Vec::with_capacity(x.len());
    let mut s = x.first().copied().unwrap_or(0.0);
    for k in 0..x.len() {
        y.push(s);
        if k + 1 < x.len() {
            s = e * s + (1.0 - e) * x[k] + c * (x[k + 1] - x[k]);
        }
    }
    y
}

/// `s F(s) x = λ (x − F x)`: the filtered derivative, without differentiating `x`.
pub fn filtered_derivative(x: &[f64], fx: &[f64], lambda: f64) -> Vec<f64> {
    x.iter().zip(fx).map(|(a, b)| lambda * (a - b)).collect()
}

/// Checks a filter constant `λ` of `λ/(s+λ)` \[1/s\]: finite and positive (the one check
/// every option holding a `λ` goes through).
pub fn check_lambda(lambda: f64) -> Result<(), crate::SysidError> {
    if lambda.is_finite() && lambda > 0.0 {
        Ok(())
    } else {
        Err(crate::SysidError::Option {
            option: "lambda".into(),
            reason: format!("{lambda}: must be a positive number"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn foh_is_exact_on_a_ramp_and_zoh_on_a_step() {
        // x = t: F x = t − (1 − e^{−λt})/λ from y(0) = 0.
        let (lambda, dt) = (1.0, 0.1);
        let x: Vec<f64> = (0..100).map(|k| k as f64 * dt).collect();
        let y = lowpass_foh(&x, lambda, dt);
        for (k, v) in y.iter().enumerate() {
            let t = k as f64 * dt;
            assert!((v - (t - (1.0 - (-lambda * t).exp()) / lambda)).abs() < 1e-12);
        }
        // A held 1 from y(0) = 0... the filter starts at x_0 = 1, so stays at 1.
        let y = lowpass_zoh(&[1.0; 10], lambda, dt);
        assert!(y.iter().all(|v| (v - 1.0).abs() < 1e-15));
        let mut step = vec![0.0; 50];
        step[1..].iter_mut().for_each(|v| *v = 1.0);
        let y = lowpass_zoh(&step, 2.0, dt);
        // u = 1 held from t = 0.1: y(t) = 1 − e^{−2 (t − 0.1)}.
        for (k, v) in y.iter().enumerate().skip(1) {
            let t = k as f64 * dt;
            assert!((v - (1.0 - (-2.0 * (t - 0.1)).exp())).abs() < 1e-12);
        }
    }
}
