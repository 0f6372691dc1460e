//! The multi-robot benchmarks as fleet scenario files, every vehicle flying a straight line
//! from its start to its goal at [`CRUISE_SPEED`], all leaving together after
//! [`HOLD_S`] of hover:
//!
//! * **swap** ([`SwapScenario`]): `N` on a circle, each to the antipodal point, so that all
//!   of them reach the centre at once (symmetric: it deadlocks without a tie-break);
//! * **crossing** ([`CrossingScenario`]): two streams of parallel lanes at right angles, the
//!   streams' lanes spaced alike so that pairs of vehicles reach each crossing point of the
//!   grid at the same instant;
//! * **random** ([`RandomFleetScenario`]): starts and goals drawn in a square and an altitude
//!   band, every start and every goal clear of the others, and static spheres on the way.
//!
//! Every controller has the fleet's obstacle slots ([`fleet_obstacle_slots`]: one for each
//! other vehicle and sphere, at least the default, at most 8), written into the file.
//!
//! The vehicles keep `2 r + r_safe` apart (their radius `r`, the controller's safety radius);
//! every generator refuses a request whose starts (or goals) are closer than that plus
//! [`START_CLEARANCE_M`].

use crate::fleet::{VehicleSpec, fleet_obstacle_slots};
use crate::generate::{Draw, MISMATCH_MODEL, PlantMismatch};
use crate::{
    ControllerSpec, InitialSpec, Motion, NoiseSpec, ObstacleSpec, PlantSpec, Reference, RunSpec,
    ScenarioFile, Waypoint,
};
use hexa_nmpc::NmpcSettings;
use std::path::Path;

/// Mixed into the seed for a mismatched fleet's draw (so it differs from the layout's).
const MISMATCH_STREAM: u64 = 0x6d69_736d_6174_6368;

/// Cruise speed of every benchmark's references \[m/s\].
pub const CRUISE_SPEED: f64 = 0.6;
/// The benchmarks' altitude (the middle of the random fleet's band) \[m\].
pub const ALTITUDE: f64 = 7.0;
/// Time every vehicle hovers at its start before it leaves \[s\].
pub const HOLD_S: f64 = 2.0;
/// Time the run goes on after the last reference reaches its goal \[s\].
pub const SETTLE_S: f64 = 15.0;
/// Starts (and goals) keep this much more than `2 r + r_safe` apart \[m\].
pub const START_CLEARANCE_M: f64 = 0.2;

/// What every fleet benchmark shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FleetOptions {
    /// How many vehicles.
    pub vehicles: usize,
    /// Each vehicle's own radius \[m\] (two keep `2 r + r_safe` apart).
    pub vehicle_radius_m: f64,
    /// The paper's measurement noise, or none.
    pub paper_noise: bool,
    /// Seed of the noise streams (and of the random fleet's draw).
    pub seed: u64,
    /// A plant unlike the controller's model, as `hexa scenario random --mismatch` draws it
    /// (lag, drag, dead time, wind: the same for every vehicle, drawn from the seed).
    pub mismatch: bool,
}

impl FleetOptions {
    /// Four vehicles of 0.2 m, the paper's noise, seed 0.
    pub fn new(vehicles: usize) -> Self {
        Self {
            vehicles,
            vehicle_radius_m: 0.2,
            paper_noise: true,
            seed: 0,
            mismatch: false,
        }
    }

    /// `" --mismatch"` when asked for (for the scenario's description), else nothing.
    fn mismatch_flag(&self) -> &'static str {
        if self.mismatch { " --mismatch" } else { "" }
    }

    /// Checks the shared options; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        if !(2..=64).contains(&self.vehicles) {
            return Err(format!("--vehicles {}: must be 2 to 64", self.vehicles));
        }
        if !(self.vehicle_radius_m.is_finite() && (0.0..=2.0).contains(&self.vehicle_radius_m)) {
            return Err(format!(
                "--vehicle-radius {}: must be 0 to 2 m",
                self.vehicle_radius_m
            ));
        }
        Ok(())
    }

    /// The distance two vehicles' centres keep: `2 r + r_safe` \[m\].
    pub fn separation_m(&self) -> f64 {
        2.0 * self.vehicle_radius_m + NmpcSettings::default().safety_radius_m
    }

    /// The least distance between two starts (or goals) the generators accept \[m\].
    fn start_spacing_m(&self) -> f64 {
        self.separation_m() + START_CLEARANCE_M
    }

    fn noise_word(&self) -> &'static str {
        if self.paper_noise { "paper" } else { "none" }
    }
}

/// `hexa scenario swap`: `vehicles` on a circle of `radius_m`, each flying straight through
/// the centre to the antipodal point, all starting together.
#[derive(Debug, Clone, PartialEq)]
pub struct SwapScenario {
    /// Vehicles, radius, noise, seed.
    pub fleet: FleetOptions,
    /// The circle's radius \[m\].
    pub radius_m: f64,
}

impl SwapScenario {
    /// Checks the request; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        self.fleet.validate()?;
        if !(self.radius_m.is_finite() && (1.0..=100.0).contains(&self.radius_m)) {
            return Err(format!("--radius {}: must be 1 to 100 m", self.radius_m));
        }
        // Neighbours on the circle must start clear of each other.
        let n = self.fleet.vehicles as f64;
        let gap = 2.0 * self.radius_m * (std::f64::consts::PI / n).sin();
        let needed = self.fleet.start_spacing_m();
        if gap < needed {
            return Err(format!(
                "--radius {}: {} vehicles start {gap:.2} m apart, closer than {needed:.2} m",
                self.radius_m, self.fleet.vehicles
            ));
        }
        Ok(())
    }

    /// A radius that scales the swap with its fleet (for benchmarks): neighbours start twice
    /// the least start spacing apart, rounded up to 0.5 m and at least 4 m — the centre's
    /// crowd then grows with the fleet no faster than the room to pass it.
    pub fn radius_for(fleet: &FleetOptions) -> f64 {
        let n = fleet.vehicles.max(2) as f64;
        let least = 2.0 * fleet.start_spacing_m() / (2.0 * (std::f64::consts::PI / n).sin());
        ((least * 2.0).ceil() / 2.0).max(4.0)
    }

    /// The scenario file, its model paths under `models`.
    pub fn generate(&self, models: &Path) -> ScenarioFile {
        let n = self.fleet.vehicles;
        let legs: Vec<Leg> = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                let at = |a: f64| [self.radius_m * a.cos(), self.radius_m * a.sin(), ALTITUDE];
                Leg {
                    start: at(a),
                    goal: at(a + std::f64::consts::PI),
                }
            })
            .collect();
        let o = &self.fleet;
        fleet_file(
            models,
            o,
            format!("swap-{n}"),
            format!(
                "hexa scenario swap --vehicles {n} --radius {} --vehicle-radius {} --noise {} --seed {}{}",
                self.radius_m,
                o.vehicle_radius_m,
                o.noise_word(),
                o.seed,
                o.mismatch_flag()
            ),
            &legs,
            Vec::new(),
        )
    }
}

/// `hexa scenario crossing`: two streams at right angles, one along +x and one along +y,
/// each of parallel lanes `spacing_m` apart, centred on the origin; every vehicle flies
/// `length_m` through the crossing square. The streams' lanes sit at the same offsets, so
/// the vehicles of lane `i` of one stream and lane `j` of the other reach their crossing
/// point at the same instant when `i` and `j` mirror each other.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossingScenario {
    /// Vehicles (half in each stream, the +x stream one more when odd), radius, noise, seed.
    pub fleet: FleetOptions,
    /// Distance between neighbouring lanes of a stream \[m\].
    pub spacing_m: f64,
    /// Each vehicle's flight, start to goal \[m\].
    pub length_m: f64,
}

impl CrossingScenario {
    /// Lanes of the +x stream and of the +y stream.
    fn lanes(&self) -> (usize, usize) {
        let n = self.fleet.vehicles;
        (n.div_ceil(2), n / 2)
    }

    /// Checks the request; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        self.fleet.validate()?;
        let needed = self.fleet.start_spacing_m();
        if !(self.spacing_m.is_finite() && self.spacing_m >= needed && self.spacing_m <= 20.0) {
            return Err(format!(
                "--spacing {}: lanes must be {needed:.2} to 20 m apart",
                self.spacing_m
            ));
        }
        // Every start lies beyond the other stream's outermost lane, with room to pass it.
        let half_width = (self.lanes().0.max(1) - 1) as f64 * self.spacing_m / 2.0;
        let least = 2.0 * (half_width + needed);
        if !(self.length_m.is_finite() && self.length_m >= least && self.length_m <= 200.0) {
            return Err(format!(
                "--length {}: must be {least:.2} to 200 m (the starts clear of the other stream's lanes)",
                self.length_m
            ));
        }
        Ok(())
    }

    /// The least length for `fleet` at `spacing_m`, rounded up to 1 m and at least 8 m.
    pub fn length_for(fleet: &FleetOptions, spacing_m: f64) -> f64 {
        let half_width = (fleet.vehicles.div_ceil(2).max(1) - 1) as f64 * spacing_m / 2.0;
        (2.0 * (half_width + fleet.start_spacing_m()) + 2.0)
            .ceil()
            .max(8.0)
    }

    /// The scenario file, its model paths under `models`.
    pub fn generate(&self, models: &Path) -> ScenarioFile {
        let (along_x, along_y) = self.lanes();
        let offset =
            |i: usize, lanes: usize| (i as f64 - (lanes as f64 - 1.0) / 2.0) * self.spacing_m;
        let half = self.length_m / 2.0;
        let mut legs = Vec::new();
        for i in 0..along_x {
            let y = offset(i, along_x);
            legs.push(Leg {
                start: [-half, y, ALTITUDE],
                goal: [half, y, ALTITUDE],
            });
        }
        for j in 0..along_y {
            let x = offset(j, along_y);
            legs.push(Leg {
                start: [x, -half, ALTITUDE],
                goal: [x, half, ALTITUDE],
            });
        }
        let o = &self.fleet;
        fleet_file(
            models,
            o,
            format!("crossing-{}", o.vehicles),
            format!(
                "hexa scenario crossing --vehicles {} --spacing {} --length {} --vehicle-radius {} --noise {} --seed {}{}",
                o.vehicles,
                self.spacing_m,
                self.length_m,
                o.vehicle_radius_m,
                o.noise_word(),
                o.seed,
                o.mismatch_flag()
            ),
            &legs,
            Vec::new(),
        )
    }
}

/// `hexa scenario random-fleet`: starts and goals uniform in a square of side `area_m`
/// centred on the origin and in an altitude band of ±1 m about [`ALTITUDE`]; every two
/// starts, and every two goals, at least `2 r + r_safe` + [`START_CLEARANCE_M`] apart; and
/// `obstacles` static spheres, each on a vehicle's way (a random point between 30 % and 70 %
/// of a random vehicle's line, moved aside by up to its radius), clear of every start and
/// goal.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomFleetScenario {
    /// Vehicles, radius, noise; the seed also draws the layout.
    pub fleet: FleetOptions,
    /// Side of the square \[m\].
    pub area_m: f64,
    /// Static obstacles.
    pub obstacles: usize,
    /// Their radii, uniform in `[lo, hi]` \[m\].
    pub obstacle_radius_m: (f64, f64),
}

/// Draws before a random layout gives up on placing one more point.
const PLACEMENT_DRAWS: usize = 10_000;

impl RandomFleetScenario {
    /// Checks the request; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        self.fleet.validate()?;
        if !(self.area_m.is_finite() && (2.0..=200.0).contains(&self.area_m)) {
            return Err(format!("--area {}: must be 2 to 200 m", self.area_m));
        }
        // Random points at this spacing fill a square to about half its disc-packing density
        // before a draw fails; ask for no more than a third.
        let s = self.fleet.start_spacing_m();
        let fits = (self.area_m / s).powi(2) / 3.0;
        if self.fleet.vehicles as f64 > fits {
            return Err(format!(
                "--area {}: {} vehicles do not fit {:.2} m apart (at most {})",
                self.area_m,
                self.fleet.vehicles,
                s,
                fits.floor()
            ));
        }
        if self.obstacles > 32 {
            return Err(format!("--obstacles {}: at most 32", self.obstacles));
        }
        let (lo, hi) = self.obstacle_radius_m;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 2.0) {
            return Err(format!(
                "--obstacle-radius {lo}:{hi}: must be 0 ≤ LO ≤ HI ≤ 2 m"
            ));
        }
        Ok(())
    }

    /// The scenario file, its model paths under `models`; `Err` when the draw could not place
    /// every start, goal or obstacle (another seed or a larger area will).
    pub fn generate(&self, models: &Path) -> Result<ScenarioFile, String> {
        let o = &self.fleet;
        let mut draw = Draw::new(o.seed ^ 0x5EED_F1EE_7000_0000);
        let half = self.area_m / 2.0;
        let spacing = o.start_spacing_m();
        let mut point = |placed: &[[f64; 3]], what: &str| -> Result<[f64; 3], String> {
            for _ in 0..PLACEMENT_DRAWS {
                let p = [
                    draw.uniform(-half, half),
                    draw.uniform(-half, half),
                    draw.uniform(ALTITUDE - 1.0, ALTITUDE + 1.0),
                ];
                if placed.iter().all(|q| distance(p, *q) >= spacing) {
                    return Ok(p);
                }
            }
            Err(format!(
                "seed {}: no room for {what} {} in {} m (another seed or a larger --area)",
                o.seed,
                placed.len() + 1,
                self.area_m
            ))
        };
        let mut starts = Vec::with_capacity(o.vehicles);
        for _ in 0..o.vehicles {
            let p = point(&starts, "start")?;
            starts.push(p);
        }
        let mut goals = Vec::with_capacity(o.vehicles);
        for _ in 0..o.vehicles {
            let p = point(&goals, "goal")?;
            goals.push(p);
        }
        let legs: Vec<Leg> = starts
            .iter()
            .zip(&goals)
            .map(|(&start, &goal)| Leg { start, goal })
            .collect();
        let (lo, hi) = self.obstacle_radius_m;
        let mut obstacles = Vec::with_capacity(self.obstacles);
        'obstacle: for id in 0..self.obstacles {
            for _ in 0..PLACEMENT_DRAWS {
                let leg = legs[(draw.next_u64() % legs.len() as u64) as usize];
                let s = draw.uniform(0.3, 0.7);
                let radius = draw.uniform(lo, hi);
                let aside = draw.unit_vector();
                let centre: [f64; 3] = std::array::from_fn(|k| {
                    leg.start[k]
                        + s * (leg.goal[k] - leg.start[k])
                        + radius * draw.uniform(0.0, 1.0) * aside[k]
                });
                let keep = radius + o.separation_m() + START_CLEARANCE_M;
                if starts
                    .iter()
                    .chain(&goals)
                    .all(|p| distance(*p, centre) >= keep)
                {
                    obstacles.push(ObstacleSpec {
                        id: id as u32,
                        position: centre,
                        radius,
                        motion: Motion::Static,
                    });
                    continue 'obstacle;
                }
            }
            return Err(format!(
                "seed {}: no room for obstacle {} clear of the starts and goals (another seed or a larger --area)",
                o.seed,
                id + 1
            ));
        }
        Ok(fleet_file(
            models,
            o,
            format!("random-fleet-{}-{}", o.vehicles, o.seed),
            format!(
                "hexa scenario random-fleet --seed {} --vehicles {} --area {} --obstacles {} --obstacle-radius {lo}:{hi} --vehicle-radius {} --noise {}{}",
                o.seed,
                o.vehicles,
                self.area_m,
                self.obstacles,
                o.vehicle_radius_m,
                o.noise_word(),
                o.mismatch_flag()
            ),
            &legs,
            obstacles,
        ))
    }
}

/// One vehicle's straight flight.
#[derive(Debug, Clone, Copy)]
struct Leg {
    start: [f64; 3],
    goal: [f64; 3],
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// The scenario file of `legs` (vehicle `uav<i>` flies leg `i`, hovering [`HOLD_S`] first,
/// then at [`CRUISE_SPEED`], heading 0), the run lasting until the longest leg is flown plus
/// [`SETTLE_S`].
fn fleet_file(
    models: &Path,
    o: &FleetOptions,
    name: String,
    description: String,
    legs: &[Leg],
    obstacles: Vec<ObstacleSpec>,
) -> ScenarioFile {
    let pose = |p: [f64; 3]| [p[0], p[1], p[2], 0.0];
    let mut longest_s: f64 = 0.0;
    let vehicles: Vec<VehicleSpec> = legs
        .iter()
        .enumerate()
        .map(|(i, leg)| {
            let flight_s = distance(leg.start, leg.goal) / CRUISE_SPEED;
            longest_s = longest_s.max(flight_s);
            VehicleSpec {
                id: format!("uav{i}"),
                initial: Some(InitialSpec {
                    pose: pose(leg.start),
                    velocity: [0.0; 4],
                }),
                reference: Some(Reference::Waypoints {
                    points: vec![
                        Waypoint {
                            t_s: 0.0,
                            pose: pose(leg.start),
                        },
                        Waypoint {
                            t_s: HOLD_S,
                            pose: pose(leg.start),
                        },
                        Waypoint {
                            t_s: HOLD_S + flight_s,
                            pose: pose(leg.goal),
                        },
                    ],
                }),
            }
        })
        .collect();
    let first = &vehicles[0];
    let plant = if o.mismatch {
        PlantMismatch::draw(&mut Draw::new(o.seed ^ MISMATCH_STREAM))
    } else {
        PlantMismatch::none()
    };
    let model = models.join(if o.mismatch {
        MISMATCH_MODEL
    } else {
        "paper-dmd.toml"
    });
    ScenarioFile {
        name,
        description,
        run: RunSpec {
            duration_s: HOLD_S + longest_s + SETTLE_S,
            period_s: 0.1,
            plant_substep_s: 0.01,
            seed: o.seed,
            metrics_from_s: 0.0,
        },
        initial: first.initial.unwrap_or(InitialSpec {
            pose: [0.0, 0.0, ALTITUDE, 0.0],
            velocity: [0.0; 4],
        }),
        plant: PlantSpec {
            model: model.clone(),
            command_delay_s: plant.command_delay_s,
            radius_m: o.vehicle_radius_m,
            mismatch: plant.mismatch,
        },
        controller: ControllerSpec {
            model,
            mode: crate::ControllerMode::Nmpc,
            nmpc: NmpcSettings {
                obstacle_slots: fleet_obstacle_slots(legs.len(), obstacles.len()),
                ..NmpcSettings::default()
            },
        },
        noise: if o.paper_noise {
            NoiseSpec::paper()
        } else {
            NoiseSpec::default()
        },
        wind: plant.wind,
        reference: first
            .reference
            .clone()
            .unwrap_or(Reference::Waypoints { points: Vec::new() }),
        obstacles,
        excitation: None,
        vehicles,
    }
}
