//! The sparsity pattern of the discrete step's Jacobians, so a sparse QP stores only entries
//! that can be non-zero.
//!
//! The continuous Jacobian's pattern is probed at deterministic pseudo-random points (an entry
//! that is structurally non-zero is non-zero at almost every point); the discrete map
//! `Φ = I + h F + …` (any number of RK4 stages and substeps) can only couple what the
//! transitive closure of that pattern couples, and `Γ` follows `Φ · Fᵤ`.

use crate::{Input, NU, NX, State, VehicleModel};

/// Which entries of `∂x⁺/∂x` (`a`) and `∂x⁺/∂u` (`b`) may be non-zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JacobianPattern {
    /// `a[i][j]`: `∂x⁺ᵢ/∂xⱼ` may be non-zero.
    pub a: [[bool; NX]; NX],
    /// `b[i][j]`: `∂x⁺ᵢ/∂uⱼ` may be non-zero.
    pub b: [[bool; NU]; NX],
}

impl JacobianPattern {
    /// Every entry (no structure assumed).
    pub fn dense() -> Self {
        Self {
            a: [[true; NX]; NX],
            b: [[true; NU]; NX],
        }
    }

    /// Entries in the pattern.
    pub fn count(&self) -> usize {
        self.a.iter().flatten().filter(|v| **v).count()
            + self.b.iter().flatten().filter(|v| **v).count()
    }
}

impl VehicleModel {
    /// The pattern of the discrete step's Jacobians for this model.
    pub fn discrete_jacobian_pattern(&self) -> JacobianPattern {
        let mut fx = [[false; NX]; NX];
        let mut fu = [[false; NU]; NX];
        let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..16 {
            let x = State::from_fn(|_, _| next() * 3.0);
            let u = Input::from_fn(|_, _| next());
            let (jx, ju) = self.jacobians(&x, &u);
            for i in 0..NX {
                for j in 0..NX {
                    fx[i][j] |= jx[(i, j)] != 0.0;
                }
                for j in 0..NU {
                    fu[i][j] |= ju[(i, j)] != 0.0;
                }
            }
        }
        // Transitive closure with the identity: reach[i][j] = x_j influences x_i.
        let mut reach = fx;
        for (i, row) in reach.iter_mut().enumerate() {
            row[i] = true;
        }
        for k in 0..NX {
            for i in 0..NX {
                if reach[i][k] {
                    for j in 0..NX {
                        if reach[k][j] {
                            reach[i][j] = true;
                        }
                    }
                }
            }
        }
        let mut b = [[false; NU]; NX];
        for i in 0..NX {
            for k in 0..NX {
                if reach[i][k] {
                    for j in 0..NU {
                        b[i][j] |= fu[k][j];
                    }
                }
            }
        }
        JacobianPattern { a: reach, b }
    }
}
