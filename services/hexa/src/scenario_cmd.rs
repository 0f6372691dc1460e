//! `hexa scenario`: write scenario files (random ones for benchmarks and tests).

use anyhow::Context;
use hexa_scenario::RandomScenario;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `hexa scenario`.
#[derive(Debug, clap::Subcommand)]
pub enum ScenarioCommand {
    /// Write a random scenario: a smooth reference, obstacles on or near it at random times
    /// (moving ones crossing it while the vehicle is there), the paper's noise or none, and
    /// with --mismatch a plant unlike the controller's model (lag, dead time, drag, wind).
    Random(RandomArgs),
    /// Write an antipodal swap: N vehicles on a circle, each flying straight through the
    /// centre to the opposite point, all at once (the standard multi-robot benchmark).
    Swap(SwapArgs),
    /// Write a crossing: two streams of parallel lanes at right angles through one square,
    /// pairs of vehicles reaching each crossing point at the same instant.
    Crossing(CrossingArgs),
    /// Write a random fleet: starts and goals drawn in a square (clear of each other) and
    /// static spheres on the vehicles' way.
    RandomFleet(RandomFleetArgs),
}

/// What every fleet benchmark takes.
#[derive(Debug, clap::Args)]
pub struct FleetArgs {
    /// How many vehicles.
    #[arg(long, default_value_t = 4)]
    pub vehicles: usize,
    /// Each vehicle's own radius \[m\] (two keep 2 r + r_safe apart).
    #[arg(long, default_value_t = 0.2)]
    pub vehicle_radius: f64,
    /// Measurement noise: the paper's or none.
    #[arg(long, value_enum, default_value_t = NoiseChoice::Paper)]
    pub noise: NoiseChoice,
    /// Seed of the noise streams (and of a random fleet's layout).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A plant unlike the controller's model: lag, drag, dead time and wind, drawn from the
    /// seed, the same for every vehicle (as `hexa scenario random --mismatch`).
    #[arg(long)]
    pub mismatch: bool,
    /// Folder of the model files the scenario names.
    #[arg(long, value_name = "DIR", default_value = "deploy/models")]
    pub models: PathBuf,
    /// Write it here (default: stdout).
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

impl FleetArgs {
    fn options(&self) -> hexa_scenario::FleetOptions {
        hexa_scenario::FleetOptions {
            vehicles: self.vehicles,
            vehicle_radius_m: self.vehicle_radius,
            paper_noise: self.noise == NoiseChoice::Paper,
            seed: self.seed,
            mismatch: self.mismatch,
        }
    }
}

/// `hexa scenario swap`.
#[derive(Debug, clap::Args)]
pub struct SwapArgs {
    /// Vehicles, their radius, noise, seed, models, output.
    #[command(flatten)]
    pub fleet: FleetArgs,
    /// The circle's radius \[m\] (default: neighbours start twice the least spacing apart,
    /// at least 4 m).
    #[arg(long)]
    pub radius: Option<f64>,
}

/// `hexa scenario crossing`.
#[derive(Debug, clap::Args)]
pub struct CrossingArgs {
    /// Vehicles (half in each stream), their radius, noise, seed, models, output.
    #[command(flatten)]
    pub fleet: FleetArgs,
    /// Distance between a stream's neighbouring lanes \[m\].
    #[arg(long, default_value_t = 1.5)]
    pub spacing: f64,
    /// Each vehicle's flight \[m\] (default: the least that starts every vehicle clear of
    /// the other stream, at least 8 m).
    #[arg(long)]
    pub length: Option<f64>,
}

/// `hexa scenario random-fleet`.
#[derive(Debug, clap::Args)]
pub struct RandomFleetArgs {
    /// Vehicles, their radius, noise, the seed of noise and layout, models, output.
    #[command(flatten)]
    pub fleet: FleetArgs,
    /// Side of the square the starts and goals are drawn in \[m\].
    #[arg(long, default_value_t = 8.0)]
    pub area: f64,
    /// Static spheres, each on some vehicle's way.
    #[arg(long, default_value_t = 3)]
    pub obstacles: usize,
    /// Their radii, drawn uniformly in LO:HI \[m\].
    #[arg(long, value_name = "LO:HI", default_value = "0.2:0.5", value_parser = parse_range)]
    pub obstacle_radius: (f64, f64),
}

/// What a random scenario holds; shared with `hexa bench-control`.
#[derive(Debug, Clone, clap::Args)]
pub struct RandomOptions {
    /// Obstacles in all.
    #[arg(long, default_value_t = 3)]
    pub obstacles: usize,
    /// How many of them move.
    #[arg(long, default_value_t = 1)]
    pub moving: usize,
    /// Obstacle radii, drawn uniformly in LO:HI \[m\].
    #[arg(long, value_name = "LO:HI", default_value = "0:0.5", value_parser = parse_range)]
    pub radius: (f64, f64),
    /// Measurement noise: the paper's (uniform ±0.05 pose, ±0.01 velocities) or none.
    #[arg(long, value_enum, default_value_t = NoiseChoice::Paper)]
    pub noise: NoiseChoice,
    /// A plant unlike the controller's model: actuator lag, dead time, drag and wind.
    #[arg(long)]
    pub mismatch: bool,
    /// Simulated duration \[s\].
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Folder of the model files the scenario names.
    #[arg(long, value_name = "DIR", default_value = "deploy/models")]
    pub models: PathBuf,
}

/// `--noise`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum NoiseChoice {
    /// The paper's.
    Paper,
    /// None.
    None,
}

impl RandomOptions {
    /// The generator's request for `seed`.
    pub fn request(&self, seed: u64) -> anyhow::Result<RandomScenario> {
        let request = RandomScenario {
            seed,
            obstacles: self.obstacles,
            moving: self.moving,
            radius: self.radius,
            paper_noise: self.noise == NoiseChoice::Paper,
            mismatch: self.mismatch,
            duration_s: self.duration,
        };
        request.validate().map_err(anyhow::Error::msg)?;
        Ok(request)
    }

    /// The models folder as an absolute path (so a scenario written anywhere finds them).
    pub fn models_dir(&self) -> anyhow::Result<PathBuf> {
        models_dir(&self.models)
    }
}

/// `hexa scenario random`.
#[derive(Debug, clap::Args)]
pub struct RandomArgs {
    /// The seed (names the scenario: same seed, same file).
    #[arg(long)]
    pub seed: u64,
    /// What it holds.
    #[command(flatten)]
    pub options: RandomOptions,
    /// Write it here (default: stdout).
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// `--models` as an absolute path (so a scenario written anywhere finds its models).
fn models_dir(models: &Path) -> anyhow::Result<PathBuf> {
    std::fs::canonicalize(models).with_context(|| {
        format!(
            "--models {}: no such folder (run from the repository, or name it)",
            models.display()
        )
    })
}

fn parse_range(text: &str) -> Result<(f64, f64), String> {
    split_pair(text, ":", "LO:HI, e.g. 0:0.5")
}

/// `A<sep>B` as two numbers; `form` shows the expected spelling in the error.
fn split_pair<T: std::str::FromStr>(text: &str, sep: &str, form: &str) -> Result<(T, T), String>
where
    T::Err: std::fmt::Display,
{
    let (a, b) = text
        .split_once(sep)
        .ok_or_else(|| format!("`{text}`: expected {form}"))?;
    let num = |s: &str| {
        s.trim()
            .parse::<T>()
            .map_err(|e| format!("`{s}` in `{text}`: {e}"))
    };
    Ok((num(a)?, num(b)?))
}

/// Runs `hexa scenario`.
pub fn run(cmd: &ScenarioCommand) -> anyhow::Result<ExitCode> {
    let (file, out, default_name) = match cmd {
        ScenarioCommand::Random(args) => (
            args.options
                .request(args.seed)?
                .generate(&args.options.models_dir()?),
            &args.out,
            "random.toml",
        ),
        ScenarioCommand::Swap(args) => {
            let fleet = args.fleet.options();
            let request = hexa_scenario::SwapScenario {
                fleet,
                radius_m: args
                    .radius
                    .unwrap_or_else(|| hexa_scenario::SwapScenario::radius_for(&fleet)),
            };
            request.validate().map_err(anyhow::Error::msg)?;
            let file = request.generate(&models_dir(&args.fleet.models)?);
            (file, &args.fleet.out, "swap.toml")
        }
        ScenarioCommand::Crossing(args) => {
            let fleet = args.fleet.options();
            let request = hexa_scenario::CrossingScenario {
                fleet,
                spacing_m: args.spacing,
                length_m: args.length.unwrap_or_else(|| {
                    hexa_scenario::CrossingScenario::length_for(&fleet, args.spacing)
                }),
            };
            request.validate().map_err(anyhow::Error::msg)?;
            let file = request.generate(&models_dir(&args.fleet.models)?);
            (file, &args.fleet.out, "crossing.toml")
        }
        ScenarioCommand::RandomFleet(args) => {
            let request = hexa_scenario::RandomFleetScenario {
                fleet: args.fleet.options(),
                area_m: args.area,
                obstacles: args.obstacles,
                obstacle_radius_m: args.obstacle_radius,
            };
            request.validate().map_err(anyhow::Error::msg)?;
            let file = request
                .generate(&models_dir(&args.fleet.models)?)
                .map_err(anyhow::Error::msg)?;
            (file, &args.fleet.out, "random-fleet.toml")
        }
    };
    let text = format!(
        "# {}\n# Generated: models by absolute path.\n{}",
        file.description,
        toml::to_string_pretty(&file)?
    );
    // Parse back what is written, so a file that cannot be flown is never produced.
    let path = out.as_deref().unwrap_or(Path::new(default_name));
    hexa_scenario::Scenario::parse(&text, path)?;
    match out {
        Some(out) => {
            std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        None => print!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}

/// Parses `A..B` (B excluded) into the seeds it names.
pub fn parse_seeds(text: &str) -> Result<std::ops::Range<u64>, String> {
    let (a, b) = split_pair(text, "..", "A..B, e.g. 0..100")?;
    if a >= b {
        return Err(format!("`{text}`: empty range"));
    }
    Ok(a..b)
}
