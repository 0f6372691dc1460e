//! Random scenarios for benchmarks and for tests on layouts nobody tuned for: a smooth random
//! reference, obstacles on or near it at random times (some crossing it while the vehicle is
//! there), the paper's noise or none, and optionally a plant that differs from the
//! controller's model (actuator lag, dead time, drag, wind).
//!
//! Everything is drawn from one seed with SplitMix64, so a seed names a scenario on any
//! machine. The reference is `c + Σ aᵢ sin(ωᵢ t + φᵢ)` per axis with the speed along it below
//! `MAX_SPEED` (so the input bounds can follow it); obstacle `i` is placed at the reference
//! position at a time `tᵢ` drawn in `[FIRST_ENCOUNTER_S, duration − 5 s]`, offset from it by at
//! most `NEAR_M`; a moving one passes that point at `tᵢ` (constant velocity or a sinusoidal
//! motion along one axis).

use crate::obstacles::Axis;
use crate::{
    ControllerSpec, InitialSpec, MismatchSpec, Motion, NoiseSpec, ObstacleSpec, PlantSpec,
    Reference, RunSpec, ScenarioFile, SineSum, SineTerm, WindSpec,
};
use hexa_nmpc::NmpcSettings;
use std::path::Path;

/// Largest speed along a generated reference \[m/s\] (the horizontal input bound is 1 m/s).
pub const MAX_SPEED: f64 = 0.9;
/// No obstacle is met before this time \[s\] (the vehicle first reaches the reference).
pub const FIRST_ENCOUNTER_S: f64 = 10.0;
/// Largest offset of an obstacle from the reference at its time \[m\].
pub const NEAR_M: f64 = 0.3;
/// Over the first `START_CLEAR_S` seconds every obstacle stays this far \[m\] beyond its
/// radius from the initial position (the reference may come back near its start, and a
/// vehicle that starts inside a sphere measures the generator, not the controller).
pub const START_CLEAR_M: f64 = 1.5;
/// See [`START_CLEAR_M`] \[s\].
pub const START_CLEAR_S: f64 = 5.0;

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomScenario {
    /// The seed.
    pub seed: u64,
    /// Obstacles in all.
    pub obstacles: usize,
    /// How many of them move.
    pub moving: usize,
    /// Obstacle radii are drawn uniformly in `[radius.0, radius.1]` \[m\].
    pub radius: (f64, f64),
    /// The paper's measurement noise (uniform ±0.05 on pose, ±0.01 on velocities).
    pub paper_noise: bool,
    /// A plant unlike the controller's model.
    pub mismatch: bool,
    /// Simulated duration \[s\].
    pub duration_s: f64,
}

impl Default for RandomScenario {
    fn default() -> Self {
        Self {
            seed: 0,
            obstacles: 3,
            moving: 1,
            radius: (0.0, 0.5),
            paper_noise: true,
            mismatch: false,
            duration_s: 60.0,
        }
    }
}

/// SplitMix64: small, fast, and the same numbers everywhere (seeded generators of scenarios
/// and of solver test instances draw from it).
#[derive(Debug, Clone)]
pub struct Draw(u64);

impl Draw {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// +1 or −1, even odds.
    pub fn sign(&mut self) -> f64 {
        if self.next_u64() & 1 == 0 { 1.0 } else { -1.0 }
    }

    /// A direction, uniform on the sphere.
    pub fn unit_vector(&mut self) -> [f64; 3] {
        loop {
            let v = [
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            ];
            let n = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if (0.1..=1.0).contains(&n) {
                return v.map(|a| a / n);
            }
        }
    }
}

impl RandomScenario {
    /// Checks the request; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        if self.moving > self.obstacles {
            return Err(format!(
                "--moving {} exceeds --obstacles {}",
                self.moving, self.obstacles
            ));
        }
        let (lo, hi) = self.radius;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 5.0) {
            return Err(format!(
                "--radius {lo}:{hi}: needs 0 <= LO <= HI <= 5 (metres)"
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s >= FIRST_ENCOUNTER_S + 10.0) {
            return Err(format!(
                "--duration {}: must be at least {} s",
                self.duration_s,
                FIRST_ENCOUNTER_S + 10.0
            ));
        }
        Ok(())
    }

    /// The scenario file, its model paths under `models` (absolute or relative to where the
    /// file will be read from).
    pub fn generate(&self, models: &Path) -> ScenarioFile {
        let mut draw = Draw(self.seed ^ 0x6865_7861_2d72_6e64);
        let reference = random_reference(&mut draw);
        let start = reference.pose_at(0.0);
        let initial = InitialSpec {
            pose: [
                start[0] + draw.uniform(-1.0, 1.0),
                start[1] + draw.uniform(-1.0, 1.0),
                start[2] + draw.uniform(-1.0, 1.0),
                draw.uniform(-0.5, 0.5),
            ],
            velocity: [0.0; 4],
        };
        let mut obstacles = Vec::with_capacity(self.obstacles);
        let clear_of_start = |o: &ObstacleSpec| {
            (0..=(START_CLEAR_S * 10.0) as usize).all(|i| {
                let (p, _) = o.state_at(i as f64 * 0.1);
                let d = (0..3)
                    .map(|a| (p[a] - initial.pose[a]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                d >= o.radius + START_CLEAR_M
            })
        };
        for i in 0..self.obstacles {
            // Redrawn (deterministically) until it keeps clear of the start.
            let mut attempt = 0;
            let obstacle = loop {
                let o = self.draw_obstacle(&mut draw, &reference, i);
                attempt += 1;
                if clear_of_start(&o) || attempt >= 100 {
                    break o;
                }
            };
            obstacles.push(obstacle);
        }
        let nominal = models.join(if self.mismatch {
            MISMATCH_MODEL
        } else {
            "paper-dmd.toml"
        });
        let PlantMismatch {
            mismatch,
            command_delay_s: delay,
            wind,
        } = if self.mismatch {
            PlantMismatch::draw(&mut draw)
        } else {
            PlantMismatch::none()
        };
        let noise = if self.paper_noise {
            NoiseSpec::paper()
        } else {
            NoiseSpec::default()
        };
        ScenarioFile {
            name: format!("random-{}", self.seed),
            description: format!(
                "hexa scenario random --seed {} --obstacles {} --moving {} --radius {}:{} --noise {}{}",
                self.seed,
                self.obstacles,
                self.moving,
                self.radius.0,
                self.radius.1,
                if self.paper_noise { "paper" } else { "none" },
                if self.mismatch { " --mismatch" } else { "" }
            ),
            run: RunSpec {
                duration_s: self.duration_s,
                period_s: 0.1,
                plant_substep_s: 0.01,
                seed: self.seed,
                metrics_from_s: FIRST_ENCOUNTER_S,
            },
            initial,
            plant: PlantSpec {
                model: nominal.clone(),
                command_delay_s: delay,
                radius_m: 0.0,
                mismatch,
            },
            controller: ControllerSpec {
                model: nominal,
                mode: crate::ControllerMode::Nmpc,
                nmpc: NmpcSettings::default(),
            },
            noise,
            wind,
            reference,
            obstacles,
            excitation: None,
            vehicles: Vec::new(),
        }
    }
}

/// What `--mismatch` puts between the plant and the controller's model (both on
/// [`MISMATCH_MODEL`]): actuator lag, drag, a command dead time and wind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantMismatch {
    /// Actuator lag and drag.
    pub mismatch: MismatchSpec,
    /// Command dead time \[s\].
    pub command_delay_s: f64,
    /// Mean wind and gusts.
    pub wind: WindSpec,
}

/// The nominal model file of a mismatched scenario (plant and controller).
pub const MISMATCH_MODEL: &str = "mismatch-el.toml";

impl PlantMismatch {
    /// None: the plant is the controller's model.
    pub fn none() -> Self {
        Self {
            mismatch: MismatchSpec::default(),
            command_delay_s: 0.0,
            wind: WindSpec::default(),
        }
    }

    /// Drawn from `draw`: lag 0–0.15 s, drag 0–0.1, wind 0–1.8 m/s from any heading with
    /// gusts of 0–0.5 m/s, and a dead time of 0.1 s half the time.
    pub fn draw(draw: &mut Draw) -> Self {
        let lag = draw.uniform(0.0, 0.15);
        let drag = draw.uniform(0.0, 0.1);
        let speed = draw.uniform(0.0, 1.8);
        let heading = draw.uniform(0.0, std::f64::consts::TAU);
        Self {
            mismatch: MismatchSpec {
                actuator_lag_s: lag,
                quadratic_drag: [drag, drag, 0.0, 0.0],
            },
            command_delay_s: if draw.next_u64() & 1 == 0 { 0.1 } else { 0.0 },
            wind: WindSpec {
                mean_velocity: [speed * heading.cos(), speed * heading.sin(), 0.0],
                gust_std: draw.uniform(0.0, 0.5),
                ..WindSpec::default()
            },
        }
    }
}

impl RandomScenario {
    /// One obstacle near the reference at a random time (id `i + 1`).
    fn draw_obstacle(&self, draw: &mut Draw, reference: &Reference, i: usize) -> ObstacleSpec {
        let t = draw.uniform(FIRST_ENCOUNTER_S, self.duration_s - 5.0);
        let on_path = reference.pose_at(t);
        let offset = draw.unit_vector().map(|c| c * draw.uniform(0.0, NEAR_M));
        let target = [0, 1, 2].map(|a| on_path[a] + offset[a]);
        let radius = draw.uniform(self.radius.0, self.radius.1);
        let moving = i < self.moving;
        let (position, motion) = if !moving {
            (target, Motion::Static)
        } else if draw.next_u64() & 1 == 0 {
            let dir = draw.unit_vector();
            let speed = draw.uniform(0.1, 0.4);
            let velocity = [dir[0] * speed, dir[1] * speed, dir[2] * speed * 0.3];
            (
                [0, 1, 2].map(|a| target[a] - velocity[a] * t),
                Motion::ConstantVelocity { velocity },
            )
        } else {
            let axis = [Axis::X, Axis::Y, Axis::Z][(draw.next_u64() % 3) as usize];
            let amplitude = draw.uniform(0.1, 0.6) * draw.sign();
            let omega = draw.uniform(0.1, 0.4);
            let a = match axis {
                Axis::X => 0,
                Axis::Y => 1,
                Axis::Z => 2,
            };
            let mut p = target;
            p[a] -= amplitude / omega * (omega * t).sin();
            (
                p,
                Motion::Sinusoidal {
                    axis,
                    amplitude,
                    omega,
                },
            )
        };
        ObstacleSpec {
            id: i as u32 + 1,
            position,
            radius,
            motion,
        }
    }
}

/// A smooth reference around `(0, 0, 7)`: per horizontal axis two sinusoids, vertically one,
/// scaled so the speed stays below [`MAX_SPEED`]; yaw held at 0.
fn random_reference(draw: &mut Draw) -> Reference {
    let mut axis = |terms: usize, amplitude: (f64, f64), offset: f64| SineSum {
        offset,
        terms: (0..terms)
            .map(|_| SineTerm {
                amplitude: draw.uniform(amplitude.0, amplitude.1),
                omega: draw.uniform(0.05, 0.25),
                phase: draw.uniform(0.0, std::f64::consts::TAU),
            })
            .collect(),
    };
    let mut x = axis(2, (1.0, 5.0), 0.0);
    let mut y = axis(2, (1.0, 5.0), 0.0);
    let mut z = axis(1, (0.1, 0.6), 7.0);
    // |v| ≤ Σ|a ω| per axis; scale the horizontal amplitudes so the bound meets MAX_SPEED.
    let bound = |s: &SineSum| {
        s.terms
            .iter()
            .map(|t| (t.amplitude * t.omega).abs())
            .sum::<f64>()
    };
    let speed = (bound(&x).powi(2) + bound(&y).powi(2) + bound(&z).powi(2)).sqrt();
    if speed > MAX_SPEED {
        let k = MAX_SPEED / speed;
        for s in [&mut x, &mut y, &mut z] {
            for t in &mut s.terms {
                t.amplitude *= k;
            }
        }
    }
    Reference::Sinusoids {
        x,
        y,
        z,
        yaw: SineSum::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_names_one_valid_scenario() {
        let spec = RandomScenario {
            seed: 7,
            obstacles: 6,
            moving: 3,
            mismatch: true,
            ..RandomScenario::default()
        };
        let a = spec.generate(Path::new("/models"));
        let b = spec.generate(Path::new("/models"));
        assert_eq!(a, b);
        a.validate().expect("valid scenario");
        assert_eq!(a.obstacles.len(), 6);
        assert_eq!(
            a.obstacles
                .iter()
                .filter(|o| o.motion != Motion::Static)
                .count(),
            3
        );
        let other = RandomScenario { seed: 8, ..spec }.generate(Path::new("/models"));
        assert_ne!(a.obstacles, other.obstacles);
    }

    #[test]
    fn every_obstacle_is_near_the_reference_at_its_time() {
        for seed in 0..50 {
            let spec = RandomScenario {
                seed,
                obstacles: 4,
                moving: 2,
                ..RandomScenario::default()
            };
            let s = spec.generate(Path::new("/m"));
            for o in &s.obstacles {
                let near = (0..600).any(|i| {
                    let t = i as f64 * 0.1;
                    let (p, _) = o.state_at(t);
                    let r = s.reference.pose_at(t);
                    let d = (0..3).map(|a| (p[a] - r[a]).powi(2)).sum::<f64>().sqrt();
                    d <= NEAR_M + 1e-9
                });
                assert!(near, "seed {seed}: obstacle {} never near the path", o.id);
            }
        }
    }

    #[test]
    fn bad_requests_name_the_option() {
        let e = RandomScenario {
            moving: 4,
            obstacles: 3,
            ..RandomScenario::default()
        }
        .validate()
        .expect_err("must be refused");
        assert!(e.contains("--moving"), "{e}");
        let e = RandomScenario {
            radius: (0.5, 0.1),
            ..RandomScenario::default()
        }
        .validate()
        .expect_err("must be refused");
        assert!(e.contains("--radius"), "{e}");
    }
}
