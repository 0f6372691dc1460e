//! An extended Kalman filter on the controller's own model, cleaning the measured state
//! before the NMPC sees it and estimating what the model gets wrong.
//!
//! The filter's state is `[x; d]`: the vehicle's 8 states and a body-frame acceleration
//! disturbance `d` (4, on `μ̇`) modelled as a random walk — the offset-free form: wind, drag
//! and a wrong gain show up as a slowly varying `d`, which the NMPC's prediction then carries.
//! Predict with the applied command over one sample: `x⁻ = F(x̂, u, d̂)`, `d⁻ = d̂`,
//! `P⁻ = Φ P Φᵀ + Q` with `Φ = [[∂F/∂x, ∂F/∂d], [0, I]]` (`∂F/∂x` the exact RK4 Jacobian,
//! `∂F/∂d` by a forward difference). Update with the full-state measurement `z`:
//! `K = P⁻Hᵀ (H P⁻ Hᵀ + R)⁻¹`, `[x̂; d̂] = [x⁻; d⁻] + K (z − x⁻)` (yaw residual wrapped),
//! Joseph form for `P`. `Q` and `R` are diagonal, given as standard deviations per state group.
//! A measurement more than `gate_sigma` standard deviations off re-initialises the filter on
//! it (a reset or a teleport is believed rather than averaged away).
//!
//! **Noise actually seen.** Besides the filter, the innovations' mean square per state is
//! tracked over `noise_window` samples; `E[ν²] − P⁻` is the measurement noise variance the
//! sensor shows, and [`StateEstimator::position_std`] scales the filter's position standard
//! deviation by how it compares with the configured `R` (so a clean sensor gives a small
//! figure even under a noisy-sensor `R`). The NMPC's safety margin reads it.

use hexa_model::{Disturbance, Input, Rk4, State, VehicleModel, wrap_angle};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Standard deviations per state group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupStd {
    /// x, y, z \[m\].
    pub position: f64,
    /// ψ \[rad\].
    pub yaw: f64,
    /// μ_l, μ_m, μ_n \[m/s\].
    pub velocity: f64,
    /// ω \[rad/s\].
    pub yaw_rate: f64,
}

impl GroupStd {
    fn variances(&self) -> State {
        let g = [self.position, self.yaw, self.velocity, self.yaw_rate];
        State::from_fn(|i, _| {
            let s = g[match i {
                0..=2 => 0,
                3 => 1,
                4..=6 => 2,
                _ => 3,
            }];
            s * s
        })
    }

    fn is_valid(&self) -> bool {
        [self.position, self.yaw, self.velocity, self.yaw_rate]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0)
    }
}

/// Estimator settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSettings {
    /// Use the filter (otherwise the measurement goes straight to the NMPC).
    pub enabled: bool,
    /// Measurement noise (for the paper's uniform ±0.05 / ±0.01: half width / √3).
    pub measurement_std: GroupStd,
    /// Process noise per sample: model error and unmodelled disturbances.
    pub process_std: GroupStd,
    /// Innovation gate in standard deviations; beyond it the filter restarts on the measurement.
    pub gate_sigma: f64,
    /// Random-walk standard deviation per sample of the estimated disturbance `d` on
    /// `[μ̇_l, μ̇_m, μ̇_n, ω̇]` \[m/s², rad/s²\]; 0 turns the disturbance estimate off.
    pub disturbance_std: f64,
    /// Samples over which the innovations' mean square is averaged (the noise actually seen).
    pub noise_window: f64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            measurement_std: GroupStd {
                position: 0.03,
                yaw: 0.03,
                velocity: 0.006,
                yaw_rate: 0.006,
            },
            process_std: GroupStd {
                position: 0.005,
                yaw: 0.005,
                velocity: 0.01,
                yaw_rate: 0.01,
            },
            gate_sigma: 20.0,
            disturbance_std: 0.01,
            noise_window: 100.0,
        }
    }
}

impl EstimatorSettings {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !self.measurement_std.is_valid() {
            return Err(("estimator.measurement_std", "must be finite and > 0".into()));
        }
        if !self.process_std.is_valid() {
            return Err(("estimator.process_std", "must be finite and > 0".into()));
        }
        if !(self.gate_sigma.is_finite() && self.gate_sigma > 0.0) {
            return Err(("estimator.gate_sigma", "must be finite and > 0".into()));
        }
        if !(self.disturbance_std.is_finite() && self.disturbance_std >= 0.0) {
            return Err(("estimator.disturbance_std", "must be finite and ≥ 0".into()));
        }
        if !(self.noise_window.is_finite() && self.noise_window >= 1.0) {
            return Err(("estimator.noise_window", "must be finite and ≥ 1".into()));
        }
        Ok(())
    }
}

/// States of the filter: the vehicle's 8 and the disturbance's 4.
const NA: usize = 12;
type Augmented = SVector<f64, NA>;
type Covariance = SMatrix<f64, NA, NA>;
type Gain = SMatrix<f64, NA, 8>;

/// The filter.
#[derive(Debug, Clone)]
pub struct StateEstimator {
    settings: EstimatorSettings,
    q: Augmented,
    r: State,
    x: State,
    d: Disturbance,
    p: Covariance,
    /// Mean square of the innovations (per state), over `noise_window` samples.
    innovation_ms: State,
    /// `P⁻` of the last update (per state).
    prior_var: State,
    t_s: f64,
    initialised: bool,
}

impl StateEstimator {
    /// A filter that initialises on its first measurement.
    pub fn new(settings: EstimatorSettings) -> Self {
        let q8 = settings.process_std.variances();
        let dq = settings.disturbance_std * settings.disturbance_std;
        let r = settings.measurement_std.variances();
        Self {
            q: Augmented::from_fn(|i, _| if i < 8 { q8[i] } else { dq }),
            r,
            settings,
            x: State::zeros(),
            d: Disturbance::zeros(),
            p: Covariance::identity(),
            innovation_ms: r,
            prior_var: State::zeros(),
            t_s: 0.0,
            initialised: false,
        }
    }

    /// Forgets the estimate.
    pub fn reset(&mut self) {
        self.initialised = false;
    }

    /// The estimated disturbance `d` on `μ̇` (zero while it is not estimated).
    pub fn disturbance(&self) -> Disturbance {
        if self.settings.enabled {
            self.d
        } else {
            Disturbance::zeros()
        }
    }

    /// Standard deviation of the position estimate \[m\]: the filter's largest position
    /// standard deviation times `√(min(1, R̂/R))`, `R̂ = E[ν²] − P⁻` the noise the sensor
    /// shows over the window against the configured `R` (worst axis). Without the filter, the
    /// noise seen on the raw measurement is not known: the configured `R` is used.
    pub fn position_std(&self) -> f64 {
        if !self.settings.enabled || !self.initialised {
            return self.settings.measurement_std.position;
        }
        let mut worst: f64 = 0.0;
        for i in 0..3 {
            let seen = (self.innovation_ms[i] - self.prior_var[i]).max(0.0);
            let ratio = (seen / self.r[i]).min(1.0);
            worst = worst.max(self.p[(i, i)].max(0.0) * ratio);
        }
        worst.sqrt()
    }

    /// Fuses the measurement `z` taken at `t_s`, given the command `u` applied since the last
    /// call; returns the estimate. `rk` integrates one sample of the model.
    pub fn update(
        &mut self,
        model: &VehicleModel,
        rk: &Rk4,
        t_s: f64,
        z: &State,
        u: &Input,
    ) -> State {
        if !self.settings.enabled {
            return *z;
        }
        let samples = ((t_s - self.t_s) / rk.dt()).round();
        if !self.initialised || !(1.0..=10.0).contains(&samples) {
            return self.restart(t_s, z);
        }
        // Predict (once per elapsed sample, with the same held command).
        let estimate_d = self.settings.disturbance_std > 0.0;
        for _ in 0..samples as usize {
            let (next, j) = rk.step_with_jacobians(model, &self.x, u, &self.d);
            let mut phi = Covariance::identity();
            phi.fixed_view_mut::<8, 8>(0, 0).copy_from(&j.a);
            if estimate_d {
                for c in 0..4 {
                    let h = 1e-4;
                    let mut dh = self.d;
                    dh[c] += h;
                    let col = (rk.step(model, &self.x, u, &dh) - next) / h;
                    phi.fixed_view_mut::<8, 1>(0, 8 + c).copy_from(&col);
                }
            }
            self.x = next;
            self.p = phi * self.p * phi.transpose() + Covariance::from_diagonal(&self.q);
        }
        // Update.
        let mut innovation = z - self.x;
        innovation[3] = wrap_angle(innovation[3]);
        let p_xx = self.p.fixed_view::<8, 8>(0, 0).into_owned();
        let s = p_xx + SMatrix::<f64, 8, 8>::from_diagonal(&self.r);
        let Some(s_inv) = s.try_inverse() else {
            return self.restart(t_s, z);
        };
        let nis = (innovation.transpose() * s_inv * innovation)[0];
        if !nis.is_finite() || nis.sqrt() > self.settings.gate_sigma * (8f64).sqrt() {
            return self.restart(t_s, z);
        }
        let beta = 1.0 / self.settings.noise_window;
        for i in 0..8 {
            self.innovation_ms[i] += beta * (innovation[i] * innovation[i] - self.innovation_ms[i]);
            self.prior_var[i] = p_xx[(i, i)];
        }
        let p_xz = self.p.fixed_view::<NA, 8>(0, 0).into_owned();
        let mut k: Gain = p_xz * s_inv;
        if !estimate_d {
            k.fixed_rows_mut::<4>(8).fill(0.0);
        }
        let correction = k * innovation;
        self.x += correction.fixed_rows::<8>(0);
        self.d += correction.fixed_rows::<4>(8);
        // Joseph form keeps P symmetric and positive definite: (I − KH) P (I − KH)ᵀ + K R Kᵀ.
        let mut i_kh = Covariance::identity();
        let mut kh = i_kh.fixed_view_mut::<NA, 8>(0, 0);
        kh -= &k;
        self.p = i_kh * self.p * i_kh.transpose()
            + k * SMatrix::<f64, 8, 8>::from_diagonal(&self.r) * k.transpose();
        self.t_s = t_s;
        if self.x.iter().chain(self.d.iter()).all(|v| v.is_finite()) {
            self.x
        } else {
            self.restart(t_s, z)
        }
    }

    fn restart(&mut self, t_s: f64, z: &State) -> State {
        self.x = *z;
        self.d = Disturbance::zeros();
        let q_d = self.q.fixed_rows::<4>(8).into_owned();
        self.p = Covariance::from_fn(|i, j| match (i == j, i < 8) {
            (false, _) => 0.0,
            (true, true) => self.r[i],
            // A disturbance of a few random-walk steps' size is plausible at first.
            (true, false) => 100.0 * q_d[i - 8],
        });
        self.t_s = t_s;
        self.initialised = true;
        *z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_model::ModelFile;

    fn model() -> VehicleModel {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../deploy/models/paper-dmd.toml");
        ModelFile::load(&path).expect("model loads")
    }

    /// Flies the model with a constant disturbance `d` and a fixed command; returns the
    /// filter after `seconds`, fed exact measurements.
    fn fly(d: Disturbance, seconds: f64) -> StateEstimator {
        let m = model();
        let rk = Rk4::new(0.1, 1).expect("valid step");
        let mut est = StateEstimator::new(EstimatorSettings::default());
        let u = Input::new(0.3, -0.2, 0.1, 0.0);
        let mut x = State::zeros();
        x[2] = 7.0;
        for k in 0..(seconds / 0.1) as usize {
            est.update(&m, &rk, k as f64 * 0.1, &x, &u);
            x = rk.step(&m, &x, &u, &d);
        }
        est
    }

    #[test]
    fn a_constant_disturbance_is_estimated() {
        let d = Disturbance::new(0.15, -0.1, 0.05, 0.0);
        let est = fly(d, 40.0);
        let err = (est.disturbance() - d).amax();
        assert!(err < 0.01, "estimated {:?}, true {d:?}", est.disturbance());
    }

    #[test]
    fn a_clean_sensor_shows_little_position_noise() {
        let est = fly(Disturbance::zeros(), 30.0);
        let configured = EstimatorSettings::default().measurement_std.position;
        assert!(
            est.position_std() < 0.2 * configured,
            "{} vs configured {configured}",
            est.position_std()
        );
    }
}
