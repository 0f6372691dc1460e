//! Scenario files: what a run flies, against what, under which disturbances.
//!
//! A scenario (TOML, every table `deny_unknown_fields`) fixes the run length and control
//! period, the seed, the initial state, the plant model and the controller model with its
//! settings (they may differ: model mismatch is what identification is for), measurement
//! noise per state group, wind, the reference trajectory and the obstacles. Model paths are
//! relative to the scenario file. See `deploy/scenarios/paper-sim.toml`, which documents every
//! key.

#![warn(missing_docs)]

mod disturbances;
mod fleet;
mod fleet_benchmarks;
mod generate;
mod mismatch;
mod obstacles;
mod reference;

pub use disturbances::{Noise, NoiseSpec, WindSpec};
pub use fleet::{FLEET_SLOTS_MAX, VehicleSpec, fleet_obstacle_slots};
pub use fleet_benchmarks::{
    CRUISE_SPEED, CrossingScenario, FleetOptions, RandomFleetScenario, START_CLEARANCE_M,
    SwapScenario,
};
pub use generate::{Draw, MISMATCH_MODEL, PlantMismatch, RandomScenario};
pub use hexa_sysid::{ExcitationSpec, SignalKind};
pub use mismatch::MismatchSpec;
pub use obstacles::{Axis, Motion, ObstacleSpec, random_field};
pub use reference::{Reference, SineSum, SineTerm, Waypoint};

use hexa_model::{ModelError, ModelFile, State, VehicleModel};
use hexa_nmpc::NmpcSettings;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a scenario could not be used. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML does not match the schema (the message names the key and line).
    #[error("scenario {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A value is out of its domain.
    #[error("scenario {path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Names the field and what is wrong.
        message: String,
    },
    /// A model file it refers to is broken.
    #[error("scenario {path}: {source}")]
    Model {
        /// The scenario file.
        path: PathBuf,
        /// The model's error (names the model file and field).
        source: ModelError,
    },
}

/// `[run]`: length, period, seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated duration \[s\].
    pub duration_s: f64,
    /// Control period \[s\] (the controller's sample time by default).
    #[serde(default = "default_period")]
    pub period_s: f64,
    /// Plant integration substep \[s\]; the period must be a whole number of substeps.
    #[serde(default = "default_substep")]
    pub plant_substep_s: f64,
    /// Seed of every random stream (noise, wind).
    #[serde(default)]
    pub seed: u64,
    /// Tracking metrics are taken over `t ≥ metrics_from_s` \[s\].
    #[serde(default = "default_metrics_from")]
    pub metrics_from_s: f64,
}

fn default_period() -> f64 {
    0.1
}
fn default_substep() -> f64 {
    0.01
}
fn default_metrics_from() -> f64 {
    20.0
}

/// `[initial]`: the plant's state at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// `[x, y, z, ψ]` \[m, rad\].
    pub pose: [f64; 4],
    /// `[μ_l, μ_m, μ_n, ω]` \[m/s, rad/s\].
    #[serde(default)]
    pub velocity: [f64; 4],
}

/// `[plant]`: the simulated vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Model file, relative to the scenario.
    pub model: PathBuf,
    /// Dead time between a command's issue and its effect \[s\] (communication and autopilot
    /// latency); applied at plant-substep resolution.
    #[serde(default)]
    pub command_delay_s: f64,
    /// The vehicle's own radius \[m\]: what viewers draw and other vehicles keep clear of
    /// beyond `r_safe`. 0 by default: the paper folds the vehicle's size into `r_safe`.
    #[serde(default)]
    pub radius_m: f64,
    /// Unmodelled dynamics (actuator lag, drag); none by default.
    #[serde(default)]
    pub mismatch: MismatchSpec,
}

/// `[controller] mode`: what computes the commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerMode {
    /// The NMPC tracks the reference.
    #[default]
    Nmpc,
    /// The `[excitation]` signal drives the plant (identification flights); the NMPC's input
    /// bounds and rate limits still apply.
    Excitation,
}

/// `[controller]`: the NMPC's model and settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Model file, relative to the scenario.
    pub model: PathBuf,
    /// What computes the commands (default `nmpc`).
    #[serde(default)]
    pub mode: ControllerMode,
    /// NMPC settings; absent keys take the defaults (the paper's values, the horizon excepted).
    #[serde(default)]
    pub nmpc: NmpcSettings,
}

/// The file form of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name shown in summaries.
    pub name: String,
    /// One line on what it is for.
    #[serde(default)]
    pub description: String,
    /// Length, period, seed.
    pub run: RunSpec,
    /// Initial state.
    pub initial: InitialSpec,
    /// The simulated vehicle.
    pub plant: PlantSpec,
    /// The controller.
    pub controller: ControllerSpec,
    /// Measurement noise.
    #[serde(default)]
    pub noise: NoiseSpec,
    /// Wind.
    #[serde(default)]
    pub wind: WindSpec,
    /// The reference trajectory.
    pub reference: Reference,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// The excitation signal, for `controller.mode = "excitation"` (defaults when absent).
    #[serde(default)]
    pub excitation: Option<ExcitationSpec>,
    /// A fleet: one vehicle per entry, each inheriting `[initial]` and `[reference]` unless it
    /// gives its own (empty: the one vehicle of `[initial]` and `[reference]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vehicles: Vec<VehicleSpec>,
}

/// A loaded, validated scenario with its models.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file's content.
    pub spec: ScenarioFile,
    /// Where it was read from.
    pub path: PathBuf,
    /// The plant's model.
    pub plant_model: VehicleModel,
    /// The controller's model.
    pub controller_model: VehicleModel,
}

impl Scenario {
    /// Reads, parses and validates a scenario and the models it names.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses scenario text; `path` names it in errors and anchors relative model paths. A
    /// fleet whose file names no `controller.nmpc.obstacle_slots` gets the fleet's count
    /// ([`fleet_obstacle_slots`]).
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let parse_error = |e: toml::de::Error| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let mut spec: ScenarioFile = toml::from_str(text).map_err(parse_error)?;
        if !spec.vehicles.is_empty() {
            let table: toml::Table = toml::from_str(text).map_err(parse_error)?;
            let slots_named = table
                .get("controller")
                .and_then(|c| c.get("nmpc"))
                .is_some_and(|n| n.get("obstacle_slots").is_some());
            if !slots_named {
                spec.controller.nmpc.obstacle_slots =
                    fleet_obstacle_slots(spec.vehicles.len(), spec.obstacles.len());
            }
        }
        Self::from_spec(spec, path)
    }

    /// Validates a scenario made in memory (a generated one) and loads its models; `path`
    /// names it in errors and anchors relative model paths.
    pub fn from_spec(spec: ScenarioFile, path: &Path) -> Result<Self, ScenarioError> {
        spec.validate().map_err(|message| ScenarioError::Invalid {
            path: path.to_path_buf(),
            message,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        let load = |p: &Path| {
            ModelFile::load(&base.join(p)).map_err(|source| ScenarioError::Model {
                path: path.to_path_buf(),
                source,
            })
        };
        Ok(Self {
            plant_model: load(&spec.plant.model)?,
            controller_model: load(&spec.controller.model)?,
            path: path.to_path_buf(),
            spec,
        })
    }

    /// The initial state `[pose; velocity]`.
    pub fn initial_state(&self) -> State {
        let i = &self.spec.initial;
        State::from_iterator(i.pose.iter().chain(&i.velocity).copied())
    }

    /// Number of control ticks in the run.
    pub fn ticks(&self) -> usize {
        (self.spec.run.duration_s / self.spec.run.period_s).round() as usize
    }

    /// Plant substeps per control period.
    pub fn substeps_per_period(&self) -> usize {
        (self.spec.run.period_s / self.spec.run.plant_substep_s).round() as usize
    }

    /// True when the scenario is a fleet (`[[vehicles]]`).
    pub fn is_fleet(&self) -> bool {
        !self.spec.vehicles.is_empty()
    }

    /// The scenario vehicle `id` flies: for a fleet, its entry's own scenario
    /// ([`Scenario::vehicles`]); a one-vehicle scenario is flown as it is, by any id.
    pub fn for_vehicle(&self, id: &str) -> Result<Scenario, UnknownVehicle> {
        if !self.is_fleet() {
            return Ok(self.clone());
        }
        self.vehicles()
            .into_iter()
            .find(|(v, _)| v == id)
            .map(|(_, s)| s)
            .ok_or_else(|| UnknownVehicle {
                id: id.to_owned(),
                known: self.spec.vehicles.iter().map(|v| v.id.clone()).collect(),
            })
    }

    /// Each vehicle of a fleet as a scenario of its own, with its id: its initial state and
    /// reference (inherited where it gives none), everything else shared; vehicle `i`'s noise
    /// streams are seeded `seed + i`, so the vehicles' sensors are independent.
    pub fn vehicles(&self) -> Vec<(String, Scenario)> {
        self.spec
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let mut one = self.clone();
                one.spec.vehicles.clear();
                one.spec.name = format!("{} {}", self.spec.name, v.id);
                if let Some(initial) = v.initial {
                    one.spec.initial = initial;
                }
                if let Some(reference) = &v.reference {
                    one.spec.reference = reference.clone();
                }
                one.spec.run.seed = self.spec.run.seed.wrapping_add(i as u64);
                (v.id.clone(), one)
            })
            .collect()
    }
}

/// A vehicle id that a fleet scenario does not list.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("vehicle {id:?} is not one of the scenario's [[vehicles]] ({})", known.join(", "))]
pub struct UnknownVehicle {
    /// The id asked for.
    pub id: String,
    /// The scenario's vehicles.
    pub known: Vec<String>,
}

impl ScenarioFile {
    /// Checks every value's domain; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let r = &self.run;
        if !(r.duration_s.is_finite() && r.duration_s > 0.0) {
            return Err("run.duration_s: must be a positive number".into());
        }
        if !(r.period_s.is_finite() && r.period_s > 0.0) {
            return Err("run.period_s: must be a positive number".into());
        }
        if !(r.plant_substep_s.is_finite() && r.plant_substep_s > 0.0) {
            return Err("run.plant_substep_s: must be a positive number".into());
        }
        let ratio = r.period_s / r.plant_substep_s;
        if (ratio - ratio.round()).abs() > 1e-9 || ratio.round() < 1.0 {
            return Err(
                "run.plant_substep_s: run.period_s must be a whole number of substeps".into(),
            );
        }
        let d = self.plant.command_delay_s;
        if !(d.is_finite() && (0.0..=2.0).contains(&d)) {
            return Err("plant.command_delay_s: must be in [0, 2] s".into());
        }
        let radius = self.plant.radius_m;
        if !(radius.is_finite() && (0.0..=10.0).contains(&radius)) {
            return Err("plant.radius_m: must be in [0, 10] m".into());
        }
        if !r.metrics_from_s.is_finite() {
            return Err("run.metrics_from_s: must be finite".into());
        }
        if !self
            .initial
            .pose
            .iter()
            .chain(&self.initial.velocity)
            .all(|v| v.is_finite())
        {
            return Err("initial: pose and velocity must be finite".into());
        }
        self.controller
            .nmpc
            .validate()
            .map_err(|e| format!("controller.nmpc.{}: {}", e.field, e.reason))?;
        self.plant.mismatch.validate()?;
        match (&self.controller.mode, &self.excitation) {
            (ControllerMode::Nmpc, Some(_)) => {
                return Err(
                    "excitation: given, but controller.mode is \"nmpc\" (set it to \"excitation\")"
                        .into(),
                );
            }
            (_, Some(e)) => e.validate()?,
            _ => {}
        }
        self.noise.validate()?;
        self.wind.validate()?;
        self.reference.validate()?;
        for (i, o) in self.obstacles.iter().enumerate() {
            o.validate(i)?;
        }
        let mut ids: Vec<u32> = self.obstacles.iter().map(|o| o.id).collect();
        ids.sort_unstable();
        if ids.windows(2).any(|w| w[0] == w[1]) {
            return Err("obstacles: ids must be unique".into());
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            v.validate(i)?;
        }
        let mut names: Vec<&str> = self.vehicles.iter().map(|v| v.id.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("vehicles: id {:?} is given twice", w[0]));
        }
        if !self.vehicles.is_empty() && self.controller.mode != ControllerMode::Nmpc {
            return Err("vehicles: a fleet flies with controller.mode = \"nmpc\"".into());
        }
        Ok(())
    }
}
