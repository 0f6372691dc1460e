//! Seeded random processes: measurement noise and wind gusts. Each has its own ChaCha stream
//! derived from the scenario seed, so adding a draw to one never shifts the other.

use hexa_model::State;
use hexa_scenario::{Noise, NoiseSpec, WindSpec};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Stream numbers under one seed.
const NOISE_STREAM: u64 = 1;
const WIND_STREAM: u64 = 2;

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}

/// Adds the scenario's noise to a true state.
#[derive(Debug, Clone)]
pub struct MeasurementNoise {
    spec: NoiseSpec,
    rng: ChaCha8Rng,
}

impl MeasurementNoise {
    /// Noise with its own stream under `seed`.
    pub fn new(spec: NoiseSpec, seed: u64) -> Self {
        Self {
            spec,
            rng: stream(seed, NOISE_STREAM),
        }
    }

    /// `x + noise`, drawing in state order.
    pub fn measure(&mut self, x: &State) -> State {
        let mut m = *x;
        for i in 0..8 {
            let n = match i {
                0..=2 => self.spec.position,
                3 => self.spec.yaw,
                4..=6 => self.spec.velocity,
                _ => self.spec.yaw_rate,
            };
            m[i] += draw(&mut self.rng, n);
        }
        m
    }
}

fn draw(rng: &mut ChaCha8Rng, n: Noise) -> f64 {
    match n {
        Noise::None => 0.0,
        Noise::Uniform { half_width } => {
            if half_width > 0.0 {
                rng.random_range(-half_width..=half_width)
            } else {
                0.0
            }
        }
        Noise::Gaussian { std } => {
            let z: f64 = StandardNormal.sample(rng);
            std * z
        }
    }
}

/// Wind velocity `w(t) = mean + g(t)` with Gauss–Markov gusts, stepped exactly.
#[derive(Debug, Clone)]
pub struct Wind {
    spec: WindSpec,
    gust: Vector3<f64>,
    rng: ChaCha8Rng,
}

impl Wind {
    /// Wind with its own stream under `seed`; gusts start at a stationary draw.
    pub fn new(spec: WindSpec, seed: u64) -> Self {
        let mut rng = stream(seed, WIND_STREAM);
        let gust = if spec.gust_std > 0.0 {
            Vector3::from_fn(|_, _| {
                let z: f64 = StandardNormal.sample(&mut rng);
                spec.gust_std * z
            })
        } else {
            Vector3::zeros()
        };
        Self { spec, gust, rng }
    }

    /// The wind velocity now \[m/s\], inertial frame.
    pub fn velocity(&self) -> Vector3<f64> {
        Vector3::from(self.spec.mean_velocity) + self.gust
    }

    /// The body-frame acceleration disturbance `k Rᵀ(ψ) w` on `μ̇`.
    pub fn disturbance(&self, psi: f64) -> hexa_model::Disturbance {
        let w = self.velocity() * self.spec.coupling_per_s;
        let (s, c) = psi.sin_cos();
        hexa_model::Disturbance::new(c * w.x + s * w.y, -s * w.x + c * w.y, w.z, 0.0)
    }

    /// Advances the gusts by `dt` (exact discretisation of the Ornstein–Uhlenbeck process).
    pub fn advance(&mut self, dt: f64) {
        if self.spec.gust_std <= 0.0 {
            return;
        }
        let a = (-dt / self.spec.gust_time_constant_s).exp();
        let sd = self.spec.gust_std * (1.0 - a * a).sqrt();
        for i in 0..3 {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            self.gust[i] = a * self.gust[i] + sd * z;
        }
    }
}
