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
}

/// `hexa scenario swap`.
#[derive(Debug, clap::Args)]
pub struct SwapArgs {
    /// How many vehicles.
    #[arg(long, default_value_t = 4)]
    pub vehicles: usize,
    /// The circle's radius \[m\].
    #[arg(long, default_value_t = 4.0)]
    pub radius: f64,
    /// Each vehicle's own radius \[m\] (two keep 2 r + r_safe apart).
    #[arg(long, default_value_t = 0.2)]
    pub vehicle_radius: f64,
    /// Measurement noise: the paper's or none.
    #[arg(long, value_enum, default_value_t = NoiseChoice::Paper)]
    pub noise: NoiseChoice,
    /// Seed of the noise streams.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder of the model files the scenario names.
    #[arg(long, value_name = "DIR", default_value = "deploy/models")]
    pub models: PathBuf,
    /// Write it here (default: stdout).
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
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
        std::fs::canonicalize(&self.models).with_context(|| {
            format!(
                "--models {}: no such folder (run from the repository, or name it)",
                self.models.display()
            )
        })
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
            let request = hexa_scenario::SwapScenario {
                vehicles: args.vehicles,
                radius_m: args.radius,
                vehicle_radius_m: args.vehicle_radius,
                paper_noise: args.noise == NoiseChoice::Paper,
                seed: args.seed,
            };
            request.validate().map_err(anyhow::Error::msg)?;
            let models = std::fs::canonicalize(&args.models).with_context(|| {
                format!(
                    "--models {}: no such folder (run from the repository, or name it)",
                    args.models.display()
                )
            })?;
            (request.generate(&models), &args.out, "swap.toml")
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
