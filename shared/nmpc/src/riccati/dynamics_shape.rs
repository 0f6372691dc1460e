//! The products with the dynamics' Jacobian `Aₖ`, dense or exploiting the paper models'
//! structure `Aₖ = [I₃ X; 0 Y]` (the position columns are unit vectors).

use hexa_model::{NU, NX, State, StateJacobian};
use nalgebra::SMatrix;

type Mat48 = SMatrix<f64, NU, NX>;
type Mat84 = SMatrix<f64, NX, NU>;
type Mat8 = SMatrix<f64, NX, NX>;

/// Leading state components no state depends on (the position: its columns of `Aₖ` are unit
/// vectors for the paper's models), and the rest.
const LEAD: usize = 3;
const REST: usize = NX - LEAD;

/// How the products with `Aₖ` are formed: the paper's models have `Aₖ = [I₃ X; 0 Y]`, which
/// halves `AᵀPA` (measured: ~20 % of the factorisation); any other `A` is used densely.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DynamicsShape {
    /// No structure assumed.
    Dense,
    /// The first `LEAD` columns of every `Aₖ` are exactly unit vectors.
    LeadingIdentity,
}

impl DynamicsShape {
    /// The shape of these `Aₖ` (checked exactly, entry by entry).
    pub(crate) fn of(a: &[StateJacobian]) -> Self {
        let unit = |ak: &StateJacobian| {
            (0..LEAD).all(|j| (0..NX).all(|i| ak[(i, j)] == if i == j { 1.0 } else { 0.0 }))
        };
        if a.iter().all(unit) {
            Self::LeadingIdentity
        } else {
            Self::Dense
        }
    }

    /// `Aᵀ P A` for a symmetric `P`.
    pub(super) fn at_p_a(self, a: &StateJacobian, p: &Mat8) -> Mat8 {
        match self {
            Self::Dense => a.tr_mul(&(p * a)),
            Self::LeadingIdentity => {
                let ar = a.fixed_columns::<REST>(LEAD);
                let par = p * ar;
                let top = par.fixed_rows::<LEAD>(0);
                let mut out = Mat8::zeros();
                out.fixed_view_mut::<LEAD, LEAD>(0, 0)
                    .copy_from(&p.fixed_view::<LEAD, LEAD>(0, 0));
                out.fixed_view_mut::<LEAD, REST>(0, LEAD).copy_from(&top);
                out.fixed_view_mut::<REST, LEAD>(LEAD, 0)
                    .copy_from(&top.transpose());
                // arᵀ (P ar), symmetric: the lower triangle, mirrored.
                for j in 0..REST {
                    for i in j..REST {
                        let v = ar.column(i).dot(&par.column(j));
                        out[(LEAD + i, LEAD + j)] = v;
                        out[(LEAD + j, LEAD + i)] = v;
                    }
                }
                out
            }
        }
    }

    /// `Mᵀ A`.
    pub(super) fn mt_a(self, m: &Mat84, a: &StateJacobian) -> Mat48 {
        match self {
            Self::Dense => m.tr_mul(a),
            Self::LeadingIdentity => {
                let mut out = Mat48::zeros();
                out.fixed_columns_mut::<LEAD>(0)
                    .copy_from(&m.fixed_rows::<LEAD>(0).transpose());
                out.fixed_columns_mut::<REST>(LEAD)
                    .copy_from(&m.tr_mul(&a.fixed_columns::<REST>(LEAD)));
                out
            }
        }
    }

    /// `Aᵀ v`.
    pub(super) fn at_v(self, a: &StateJacobian, v: &State) -> State {
        match self {
            Self::Dense => a.tr_mul(v),
            Self::LeadingIdentity => {
                let mut out = State::zeros();
                out.fixed_rows_mut::<LEAD>(0)
                    .copy_from(&v.fixed_rows::<LEAD>(0));
                out.fixed_rows_mut::<REST>(LEAD)
                    .copy_from(&a.fixed_columns::<REST>(LEAD).tr_mul(v));
                out
            }
        }
    }

    /// `A v`.
    pub(super) fn a_v(self, a: &StateJacobian, v: &State) -> State {
        match self {
            Self::Dense => a * v,
            Self::LeadingIdentity => {
                let mut out = a.fixed_columns::<REST>(LEAD) * v.fixed_rows::<REST>(LEAD);
                for i in 0..LEAD {
                    out[i] += v[i];
                }
                out
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn structured_products_equal_the_dense_ones() {
        let mut a = StateJacobian::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.3 - 0.4);
        for j in 0..LEAD {
            for i in 0..NX {
                a[(i, j)] = if i == j { 1.0 } else { 0.0 };
            }
        }
        assert_eq!(DynamicsShape::of(&[a]), DynamicsShape::LeadingIdentity);
        let q = Mat8::from_fn(|i, j| ((i + 2 * j) % 7) as f64 - 2.0);
        let p = q * q.transpose();
        let m = Mat84::from_fn(|i, j| (i as f64 - j as f64) * 0.25);
        let v = State::from_fn(|i, _| i as f64 - 3.5);
        let (d, s) = (DynamicsShape::Dense, DynamicsShape::LeadingIdentity);
        assert!((d.at_p_a(&a, &p) - s.at_p_a(&a, &p)).amax() < 1e-12);
        assert!((d.mt_a(&m, &a) - s.mt_a(&m, &a)).amax() < 1e-12);
        assert!((d.at_v(&a, &v) - s.at_v(&a, &v)).amax() < 1e-12);
        assert!((d.a_v(&a, &v) - s.a_v(&a, &v)).amax() < 1e-12);
        a[(4, 1)] = 1e-300;
        assert_eq!(DynamicsShape::of(&[a]), DynamicsShape::Dense);
    }
}
