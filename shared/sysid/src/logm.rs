//! The principal matrix logarithm by inverse scaling and squaring: take square roots
//! (Denman–Beavers iteration) until `‖M − I‖_F ≤ 1/4`, then
//! `log M = 2 Σ_{k odd} Zᵏ/k` with `Z = (M − I)(M + I)⁻¹`, times `2^s` for `s` roots.
//! Used to turn a discrete-time fit `exp([[A, B], [0, 0]] Δt)` back into `[A B]`.

use nalgebra::DMatrix;

fn sqrtm(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = m.nrows();
    let mut y = m.clone();
    let mut z = DMatrix::<f64>::identity(n, n);
    for _ in 0..100 {
        let yi = y.clone().try_inverse()?;
        let zi = z.clone().try_inverse()?;
        let y1 = (&y + zi) * 0.5;
        let z1 = (&z + yi) * 0.5;
        let change = (&y1 - &y).norm();
        y = y1;
        z = z1;
        if change <= 1e-15 * y.norm() {
            return y.iter().all(|v| v.is_finite()).then_some(y);
        }
    }
    None
}

/// `log M`, or `None` when `M` has an eigenvalue on the closed negative real axis (no real
/// principal logarithm) or the iteration does not converge.
pub fn logm(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = m.nrows();
    if n != m.ncols() || m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let mut x = m.clone();
    let mut roots = 0;
    while (&x - &eye).norm() > 0.25 {
        x = sqrtm(&x)?;
        roots += 1;
        if roots > 40 {
            return None;
        }
    }
    let z = (&x - &eye) * (&x + &eye).try_inverse()?;
    let z2 = &z * &z;
    let mut term = z;
    let mut sum = DMatrix::<f64>::zeros(n, n);
    let mut k = 1.0;
    while k < 200.0 {
        sum += &term / k;
        term = &term * &z2;
        if term.norm() < 1e-18 {
            break;
        }
        k += 2.0;
    }
    let out = sum * (2.0 * 2f64.powi(roots));
    out.iter().all(|v| v.is_finite()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverts_the_exponential_and_refuses_negative_eigenvalues() {
        let a = DMatrix::from_row_slice(3, 3, &[-0.6, 0.1, 0.3, 0.02, -8.2, 0.5, 0.0, 0.4, -3.5]);
        for dt in [0.01, 0.1, 0.5] {
            let l = logm(&(&a * dt).exp()).map(|l| l / dt);
            assert!(
                l.as_ref()
                    .is_some_and(|l| (l - &a).norm() < 1e-9 * a.norm()),
                "{dt}: {l:?}"
            );
        }
        let neg = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 2.0]);
        assert!(logm(&neg).is_none());
    }
}
