//! The 4×4 Cholesky factor of the Riccati recursion's `Huu` and its triangular solves.

use hexa_model::{Input, NU};
use nalgebra::SMatrix;

type Mat4 = SMatrix<f64, NU, NU>;

/// A lower Cholesky factor `L` with the inverses of its diagonal (the triangular solves then
/// multiply instead of divide).
#[derive(Debug, Clone, Copy)]
pub(super) struct Chol4 {
    pub(super) l: Mat4,
    inv_diag: Input,
}

impl Chol4 {
    pub(super) fn zeros() -> Self {
        Self {
            l: Mat4::zeros(),
            inv_diag: Input::zeros(),
        }
    }

    /// The factor of a symmetric 4×4 matrix, or `None` when a pivot is not positive.
    pub(super) fn new(a: &Mat4) -> Option<Self> {
        let mut l = Mat4::zeros();
        let mut inv_diag = Input::zeros();
        for j in 0..NU {
            let mut d = a[(j, j)];
            for p in 0..j {
                d -= l[(j, p)] * l[(j, p)];
            }
            if !d.is_finite() || d <= 0.0 {
                return None;
            }
            let d = d.sqrt();
            let inv = 1.0 / d;
            l[(j, j)] = d;
            inv_diag[j] = inv;
            for i in j + 1..NU {
                let mut v = a[(i, j)];
                for p in 0..j {
                    v -= l[(i, p)] * l[(j, p)];
                }
                l[(i, j)] = v * inv;
            }
        }
        Some(Self { l, inv_diag })
    }

    /// `X = L⁻¹ B`.
    pub(super) fn solve_lower<const C: usize>(
        &self,
        b: &SMatrix<f64, NU, C>,
    ) -> SMatrix<f64, NU, C> {
        let l = &self.l;
        let mut x = *b;
        for c in 0..C {
            for i in 0..NU {
                let mut v = x[(i, c)];
                for p in 0..i {
                    v -= l[(i, p)] * x[(p, c)];
                }
                x[(i, c)] = v * self.inv_diag[i];
            }
        }
        x
    }

    /// `X = L⁻ᵀ B`.
    pub(super) fn solve_upper<const C: usize>(
        &self,
        b: &SMatrix<f64, NU, C>,
    ) -> SMatrix<f64, NU, C> {
        let l = &self.l;
        let mut x = *b;
        for c in 0..C {
            for i in (0..NU).rev() {
                let mut v = x[(i, c)];
                for p in i + 1..NU {
                    v -= l[(p, i)] * x[(p, c)];
                }
                x[(i, c)] = v * self.inv_diag[i];
            }
        }
        x
    }

    /// `X = (L Lᵀ)⁻¹ B`.
    pub(super) fn solve<const C: usize>(&self, b: &SMatrix<f64, NU, C>) -> SMatrix<f64, NU, C> {
        self.solve_upper(&self.solve_lower(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_reproduces_the_matrix_and_refuses_indefinite_ones() {
        let m = Mat4::from_fn(|i, j| if i == j { 4.0 + i as f64 } else { 0.5 });
        let c = Chol4::new(&m).expect("positive definite");
        assert!((c.l * c.l.transpose() - m).amax() < 1e-14);
        let v = Input::new(1.0, -2.0, 0.5, 3.0);
        assert!((m * c.solve(&v) - v).amax() < 1e-13);
        assert!((c.l * c.solve_lower(&v) - v).amax() < 1e-13);
        assert!((c.l.transpose() * c.solve_upper(&v) - v).amax() < 1e-13);
        let mut bad = m;
        bad[(2, 2)] = -1.0;
        assert!(Chol4::new(&bad).is_none());
    }
}
