//! Excitation signals for identification flights: the plant is driven by a rich open-loop
//! signal per command channel instead of the NMPC, plus a weak proportional hold that keeps it
//! in a box around its start pose, within the same bounds and rate limits the NMPC obeys.
//!
//! `u(t) = sat_rate(sat(s(t) + k_p Rᵀ(ψ)(p₀ − p), k_ψ (ψ₀ − ψ)))`, where `s` is
//! * `multisine`: per channel a sum of equal-amplitude sines on the harmonics `j/T` of the run
//!   length `T` inside `band_hz`, channel `c` taking the harmonics `j ≡ c (mod 4)` (so channels
//!   are orthogonal over the run), with seeded random phases; scaled so that its peak is
//!   `amplitude_fraction · input_max` and its steepest step 80 % of the rate limit;
//! * `prbs`: per channel a random telegraph between `±amplitude_fraction · input_max`, switching
//!   with probability ½ every `min_hold_s`; the rate limit turns the switches into ramps;
//!
//! `sat` clamps to `±input_max`, `sat_rate` limits the step from the last command to the rate
//! limit. The hold gains are weak (default 0.2 1/s) so the hold is a slow drift correction, not a
//! controller: the data stays dominated by the excitation.

use nalgebra::Vector4;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The open-loop signal family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SignalKind {
    /// Sum of sines.
    #[default]
    Multisine,
    /// Random telegraph (pseudo-random binary sequence).
    Prbs,
}

/// `[excitation]` of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExcitationSpec {
    /// The signal family.
    pub signal: SignalKind,
    /// Peak of the signal as a fraction of each channel's input bound.
    pub amplitude_fraction: f64,
    /// Multisine band \[Hz\].
    pub band_hz: [f64; 2],
    /// PRBS slot length \[s\].
    pub min_hold_s: f64,
    /// Seed of the phases / switches; the run's seed when absent.
    pub seed: Option<u64>,
    /// Position hold gain \[1/s\] on the body-frame position error.
    pub position_hold_gain: f64,
    /// Yaw hold gain \[1/s\].
    pub yaw_hold_gain: f64,
}

impl Default for ExcitationSpec {
    fn default() -> Self {
        Self {
            signal: SignalKind::Multisine,
            amplitude_fraction: 0.6,
            band_hz: [0.01, 0.15],
            min_hold_s: 3.0,
            seed: None,
            position_hold_gain: 0.2,
            yaw_hold_gain: 0.2,
        }
    }
}

impl ExcitationSpec {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.amplitude_fraction > 0.0 && self.amplitude_fraction <= 1.0) {
            return Err("excitation.amplitude_fraction: must be in (0, 1]".into());
        }
        let [f0, f1] = self.band_hz;
        if !(f0.is_finite() && f1.is_finite() && f0 > 0.0 && f1 > f0) {
            return Err("excitation.band_hz: must be [low, high] with 0 < low < high".into());
        }
        if !(self.min_hold_s.is_finite() && self.min_hold_s > 0.0) {
            return Err("excitation.min_hold_s: must be a positive number".into());
        }
        for (name, g) in [
            ("position_hold_gain", self.position_hold_gain),
            ("yaw_hold_gain", self.yaw_hold_gain),
        ] {
            if !(g.is_finite() && g >= 0.0) {
                return Err(format!("excitation.{name}: must be finite and ≥ 0"));
            }
        }
        Ok(())
    }
}

/// The command limits the excitation obeys (the NMPC's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimits {
    /// `|u_i| ≤ input_max_i`.
    pub input_max: [f64; 4],
    /// `|u_i(k+1) − u_i(k)| ≤ rate_max_i` per period.
    pub rate_max: [f64; 4],
    /// The control period \[s\].
    pub period_s: f64,
}

/// A ready excitation signal for one run.
#[derive(Debug, Clone)]
pub struct Excitation {
    spec: ExcitationSpec,
    limits: InputLimits,
    center: [f64; 4],
    sines: [Vec<(f64, f64)>; 4],
    scale: [f64; 4],
    levels: [Vec<f64>; 4],
}

const EXCITATION_STREAM: u64 = 3;

impl Excitation {
    /// The signal for a run of `duration_s` starting at pose `center` (held around), seeded by
    /// the spec's seed or else `run_seed`.
    pub fn new(
        spec: ExcitationSpec,
        limits: InputLimits,
        center: [f64; 4],
        duration_s: f64,
        run_seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed.unwrap_or(run_seed));
        rng.set_stream(EXCITATION_STREAM);
        let duration = duration_s.max(limits.period_s);
        let df = 1.0 / duration;
        let (j0, j1) = (
            (spec.band_hz[0] / df).ceil().max(1.0) as usize,
            (spec.band_hz[1] / df).floor() as usize,
        );
        let mut sines: [Vec<(f64, f64)>; 4] = Default::default();
        for j in j0..=j1.max(j0) {
            let phase = rng.random_range(0.0..std::f64::consts::TAU);
            sines[j % 4].push((std::f64::consts::TAU * j as f64 * df, phase));
        }
        // Channels left without a harmonic (narrow band) get the nearest one above.
        for (c, s) in sines.iter_mut().enumerate() {
            if s.is_empty() {
                let j = j0 + c;
                s.push((std::f64::consts::TAU * j as f64 * df, 0.0));
            }
        }
        let slots = (duration / spec.min_hold_s).ceil() as usize + 1;
        let mut levels: [Vec<f64>; 4] = Default::default();
        for l in levels.iter_mut() {
            let mut v = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            for _ in 0..slots {
                l.push(v);
                if rng.random_bool(0.5) {
                    v = -v;
                }
            }
        }
        let mut ex = Self {
            spec,
            limits,
            center,
            sines,
            scale: [1.0; 4],
            levels,
        };
        // Scale each multisine to its peak and to 80 % of the rate limit, measured on the grid.
        let n = (duration / limits.period_s).round() as usize;
        for c in 0..4 {
            let raw: Vec<f64> = (0..=n)
                .map(|k| ex.raw_sine(c, k as f64 * limits.period_s))
                .collect();
            let peak = raw.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let step = raw
                .windows(2)
                .fold(0.0f64, |m, w| m.max((w[1] - w[0]).abs()));
            let amp = spec.amplitude_fraction * limits.input_max[c];
            let mut s = if peak > 0.0 { amp / peak } else { 0.0 };
            if step * s > 0.8 * limits.rate_max[c] {
                s = 0.8 * limits.rate_max[c] / step;
            }
            ex.scale[c] = s;
        }
        ex
    }

    fn raw_sine(&self, c: usize, t: f64) -> f64 {
        self.sines[c].iter().map(|(w, p)| (w * t + p).sin()).sum()
    }

    /// The open-loop signal `s(t)`.
    pub fn signal(&self, t: f64) -> Vector4<f64> {
        Vector4::from_fn(|c, _| match self.spec.signal {
            SignalKind::Multisine => self.scale[c] * self.raw_sine(c, t),
            SignalKind::Prbs => {
                let slot = ((t / self.spec.min_hold_s).floor().max(0.0) as usize)
                    .min(self.levels[c].len() - 1);
                self.spec.amplitude_fraction * self.limits.input_max[c] * self.levels[c][slot]
            }
        })
    }

    /// The command at `t` from the measured state `x = [x, y, z, ψ, μ…]` and the last command.
    pub fn command(&self, t: f64, x: &[f64; 8], last: &Vector4<f64>) -> Vector4<f64> {
        let s = self.signal(t);
        let (kp, ky) = (self.spec.position_hold_gain, self.spec.yaw_hold_gain);
        let (ex, ey, ez) = (
            self.center[0] - x[0],
            self.center[1] - x[1],
            self.center[2] - x[2],
        );
        let (sn, cs) = x[3].sin_cos();
        // Into [−π, π): not `hexa_model::wrap_angle`'s (−π, π], whose rounding differs by an
        // ulp and which turns the other way at exactly π; unifying them changes every
        // excitation flight, so it waits for a change that may alter behaviour.
        let dpsi = {
            let d = self.center[3] - x[3];
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        };
        let hold = Vector4::new(
            kp * (cs * ex + sn * ey),
            kp * (-sn * ex + cs * ey),
            kp * ez,
            ky * dpsi,
        );
        let last = if last.iter().all(|v| v.is_finite()) {
            *last
        } else {
            Vector4::zeros()
        };
        Vector4::from_fn(|c, _| {
            let (umax, rate) = (self.limits.input_max[c], self.limits.rate_max[c]);
            let want = (s[c] + hold[c]).clamp(-umax, umax);
            (last[c] + (want - last[c]).clamp(-rate, rate)).clamp(-umax, umax)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> InputLimits {
        InputLimits {
            input_max: [1.0, 1.0, 1.0, 1.5],
            rate_max: [0.05; 4],
            period_s: 0.1,
        }
    }

    #[test]
    fn stays_within_bounds_and_rate_and_differs_by_seed() {
        for signal in [SignalKind::Multisine, SignalKind::Prbs] {
            let spec = ExcitationSpec {
                signal,
                ..ExcitationSpec::default()
            };
            let ex = Excitation::new(spec, limits(), [0.0, 0.0, 5.0, 0.0], 100.0, 1);
            let other = Excitation::new(spec, limits(), [0.0, 0.0, 5.0, 0.0], 100.0, 2);
            let mut last = Vector4::zeros();
            let mut energy = [0.0; 4];
            let mut differs = false;
            for k in 0..1000 {
                let t = k as f64 * 0.1;
                // A state far from the centre: the hold saturates, the limits must still hold.
                let x = [30.0, -30.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0];
                let u = ex.command(t, &x, &last);
                for c in 0..4 {
                    assert!(u[c].abs() <= limits().input_max[c] + 1e-12);
                    assert!((u[c] - last[c]).abs() <= 0.05 + 1e-12);
                    energy[c] += ex.signal(t)[c].powi(2);
                }
                differs |= (ex.signal(t) - other.signal(t)).norm() > 1e-3;
                last = u;
            }
            assert!(energy.iter().all(|e| *e > 1.0), "{signal:?}: {energy:?}");
            assert!(differs, "{signal:?}: seeds 1 and 2 gave the same signal");
        }
    }
}
