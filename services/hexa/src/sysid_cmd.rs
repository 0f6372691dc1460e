//! `hexa sysid`: identify the velocity dynamics from a flight log or CSV, validate on held-out
//! data, write model files that `plant-sim`, `controller` and scenarios load as they are.

use anyhow::{Context, bail};
use hexa_model::{DmdcDynamics, Dynamics, Kinematics, ModelFile, VehicleModel};
use hexa_sysid::{
    Dataset, Derivative, DmdcFit, DmdcOptions, ElFit, ElOptions, ExcitationOptions,
    Identifiability, RankSelection, Validation, ZetaBound,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Which model family to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Dynamic mode decomposition with control: `μ̇ = A μ + B u`.
    Dmdc,
    /// Reduced Euler–Lagrange: `u = H(ζ) μ̇ + C(ζ, μ) μ`.
    El,
    /// Both, compared.
    Both,
}

/// Where DMDc's acceleration comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DerivativeArg {
    /// Exact: fit `μ_{k+1} = A_d μ_k + B_d u_k`, then `[A B]` from the matrix logarithm.
    Zoh,
    /// The paper's `λ/(s+λ)` filter on both sides; `μ̇ = λ(μ − Fμ)`.
    Filter,
}

/// Which logged state to identify from (MCAP logs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SourceArg {
    /// What the sensor reported (with noise): what a real flight gives.
    Measured,
    /// The simulator's exact state at the same instants (simulated logs only).
    True,
}

/// `hexa sysid` (DATA is documented on its argument).
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hexa sim deploy/scenarios/sysid-excite.toml --out runs/excite\n  \
    hexa sim deploy/scenarios/sysid-validate.toml --out runs/validate\n  \
    hexa sysid runs/excite/log.mcap --method both --validate runs/validate/log.mcap --compare --out runs/id.toml\n  \
    hexa sysid flight.csv --method dmdc --rank energy:0.999 --out dmd.toml")]
pub struct SysidArgs {
    /// Identification data: an MCAP log or a CSV file.
    ///
    /// MCAP: `hexa sim SCENARIO --out DIR` writes DIR/log.mcap (`hexa run` and the logger write
    /// the same topics); `state` gives μ at each control tick, the `command` answering that
    /// state gives u. CSV: a header row naming the columns (any order, extra columns ignored,
    /// `#` comment lines) `t_s, mu_l, mu_m, mu_n, omega, mu_l_ref, mu_m_ref, mu_n_ref,
    /// omega_ref` (or `u_l, u_m, u_n, u_omega`): time [s], body velocities [m/s, rad/s] and
    /// the references sent, uniformly sampled, each reference held until the next row.
    pub data: PathBuf,
    /// Model family.
    #[arg(long, value_enum, default_value_t = Method::Both)]
    pub method: Method,
    /// DMDc truncation of the SVD of Ω = [μ; u]: an integer r, `energy:F` (keep the fraction F
    /// of Σσ²), `auto` (Gavish–Donoho optimal hard threshold, noise estimated from the data) or
    /// `full`.
    #[arg(long, default_value = "auto")]
    pub rank: String,
    /// DMDc acceleration: exact zero-order-hold fit, or the paper's λ/(s+λ) filtering.
    #[arg(long, value_enum, default_value_t = DerivativeArg::Zoh)]
    pub derivative: DerivativeArg,
    /// DMDc by instrumental variables (`[μ_{k−1}; u_k]` as instruments; with --derivative zoh):
    /// removes the bias white measurement noise gives least squares.
    #[arg(long)]
    pub instrument: bool,
    /// λ of the λ/(s+λ) filter [1/s] (EL always; DMDc with --derivative filter).
    #[arg(long, default_value_t = 1.0)]
    pub lambda: f64,
    /// EL geometric parameter a [m] (given, not fitted).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub a: f64,
    /// EL geometric parameter b [m] (given, not fitted).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub b: f64,
    /// EL bound `I:LO:HI` on ζ_I (either side may be empty); repeatable; any bound makes the fit
    /// a QP solved by Clarabel.
    #[arg(
        long = "zeta-bound",
        value_name = "I:LO:HI",
        allow_hyphen_values = true
    )]
    pub zeta_bounds: Vec<String>,
    /// Write the identified model (TOML, the deploy/models format). With `--method both`,
    /// `-dmdc` and `-el` are inserted before the extension.
    #[arg(long, value_name = "MODEL.toml")]
    pub out: Option<PathBuf>,
    /// Held-out data (MCAP or CSV) to validate on; without it the identification data is used
    /// (in-sample, marked so).
    #[arg(long, value_name = "DATA2")]
    pub validate: Option<PathBuf>,
    /// Print both families side by side (implies --method both).
    #[arg(long)]
    pub compare: bool,
    /// A known model (TOML) to report the relative Frobenius error of the identified [A B] against.
    #[arg(long, value_name = "MODEL.toml")]
    pub truth: Option<PathBuf>,
    /// Use only the samples with FROM ≤ t − t₀ < TO [s] of DATA, e.g. `0:70`.
    #[arg(long, value_name = "FROM:TO")]
    pub window: Option<String>,
    /// Logged state to use (MCAP logs).
    #[arg(long, value_enum, default_value_t = SourceArg::Measured)]
    pub source: SourceArg,
    /// Write the validation series (t, measured μ, each model's simulated μ) as CSV.
    #[arg(long, value_name = "FILE")]
    pub series_csv: Option<PathBuf>,
    /// Draw measured against simulated velocities (the paper's Figs. 3 and 5) to
    /// DIR/sysid_validation.png and .svg.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Fly this scenario (lockstep, as `hexa sim`) with its own controller model and with each
    /// identified model in its place, and print the metrics side by side.
    #[arg(long, value_name = "SCENARIO")]
    pub fly: Option<PathBuf>,
    /// Seeds to fly `--fly` on (comma-separated, e.g. `1,2,3,4,5`); the scenario's own by default.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub fly_seeds: Vec<u64>,
    /// Fit even when the data does not excite every direction (a command channel that does
    /// not vary beyond the velocity noise, or a regressor Ω = [μ; u] short of full rank or
    /// below the noise threshold): a warning instead of a refusal. The model is then made up
    /// in the missing directions.
    #[arg(long)]
    pub allow_poor_excitation: bool,
    /// Fit from the readable part of a truncated MCAP log (no summary: the logger was killed
    /// or the file was cut) or of one with unreadable messages: a warning instead of a refusal.
    #[arg(long)]
    pub allow_truncated: bool,
}

/// Flies `scenario` with its own controller model, then with each of `models`, on each seed
/// (the scenario's own when `seeds` is empty); the metrics per model as a table, averaged over
/// the seeds when there are several.
fn fly(path: &Path, models: &[(&str, VehicleModel)], seeds: &[u64]) -> anyhow::Result<String> {
    let base = hexa_scenario::Scenario::load(path)?;
    let models: Vec<(String, VehicleModel)> = models
        .iter()
        .map(|(n, m)| (n.to_string(), m.clone()))
        .collect();
    let comparison = hexa_sim::compare_models(&base, &models, seeds)?;
    let seed_list: Vec<String> = comparison.seeds.iter().map(u64::to_string).collect();
    let mut s = format!(
        "closed loop: {} ({}), NMPC on each model, seed {}\n  {:<22}{:>11}{:>9}{:>11}{:>15}{:>11}{:>10}{:>10}{:>11}\n",
        base.spec.name,
        path.display(),
        seed_list.join(", "),
        "controller model",
        "rmse [m]",
        "± sd",
        "vs own",
        "max err [m]",
        "clear [m]",
        "viol.",
        "fallback",
        "p99 [ms]"
    );
    for r in &comparison.rows {
        let clear = r
            .min_clearance_m
            .map_or("—".to_string(), |c| format!("{c:.3}"));
        let _ = writeln!(
            s,
            "  {:<22}{:>11.4}{:>9.4}{:>10.1}%{:>15.4}{clear:>11}{:>10}{:>10}{:>11.2}",
            r.name,
            r.rmse_mean_m,
            r.rmse_sd_m,
            100.0 * r.rmse_vs_own,
            r.max_err_m,
            r.safety_violations,
            r.fallback_ticks,
            r.solve_p99_ms,
        );
    }
    if comparison.seeds.len() > 1 {
        s.push_str("  (rmse: mean and sd over the seeds; vs own: mean per-seed ratio; max err, clearance, p99: worst; violations, fallback: total)\n");
    }
    Ok(s)
}

/// Loads DATA: MCAP when the file starts with the MCAP magic, CSV otherwise. A truncated or
/// damaged log is refused (see [`load`] to accept it).
pub fn load_dataset(path: &Path, source: SourceArg) -> anyhow::Result<Dataset> {
    Ok(load(path, source, false)?.data)
}

/// Identification data and what its file says about the flight.
#[derive(Debug)]
pub struct Loaded {
    /// The samples.
    pub data: Dataset,
    /// The command bounds of the scenario a log recorded (`[controller.nmpc] input_max`).
    pub input_max: Option<[f64; 4]>,
}

/// Loads DATA as [`load_dataset`] does; with `allow_truncated` a truncated or damaged log is
/// fitted from its readable part, with a warning on stderr.
pub fn load(path: &Path, source: SourceArg, allow_truncated: bool) -> anyhow::Result<Loaded> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let origin = path.display().to_string();
    if bytes.starts_with(b"\x89MCAP") {
        return dataset_from_log(path, source, allow_truncated);
    }
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("{origin}: neither an MCAP log nor a UTF-8 CSV file"))?;
    Ok(Loaded {
        data: Dataset::from_csv(&text, &origin)?,
        input_max: None,
    })
}

/// What is wrong with a log the reader could not read whole, or `None` when it is intact.
fn damage(log: &hexa_log::Log) -> Option<String> {
    let total: u64 = log.counts.values().sum();
    let readable = format!(
        "{} messages were readable ({} states, {} commands)",
        total - log.unreadable.min(total),
        log.state.len(),
        log.command.len()
    );
    match (log.complete, log.unreadable) {
        (true, 0) => None,
        (false, 0) => Some(format!(
            "is truncated (it ends without its summary: the logger did not close it, or the \
             file was cut): {readable}"
        )),
        (true, u) => Some(format!(
            "is damaged: {u} of its {total} messages are unreadable"
        )),
        (false, u) => Some(format!(
            "is truncated (it ends without its summary: the logger did not close it, or the \
             file was cut) and damaged: {readable}, {u} were not"
        )),
    }
}

fn dataset_from_log(
    path: &Path,
    source: SourceArg,
    allow_truncated: bool,
) -> anyhow::Result<Loaded> {
    let log = hexa_log::read_log(path)?;
    if let Some(what) = damage(&log) {
        if allow_truncated {
            eprintln!(
                "hexa sysid: warning: log {} {what}; fitting from the readable part \
                 (--allow-truncated)",
                path.display()
            );
        } else if log.complete {
            bail!(
                "log {} {what}; pass --allow-truncated to fit from the readable messages",
                path.display()
            );
        } else {
            bail!(
                "log {} {what}; recover it with `hexa log recover {}` first, or pass \
                 --allow-truncated to fit from the readable part",
                path.display(),
                path.display()
            );
        }
    }
    // The bounds the flight obeyed, from the scenario it recorded (absent in older logs).
    let input_max = log.scenario().and_then(|(_, text)| {
        toml::from_str::<hexa_scenario::ScenarioFile>(text)
            .ok()
            .map(|s| s.controller.nmpc.input_max)
    });
    let source = match source {
        SourceArg::Measured => hexa_convert::StateSource::Measured,
        SourceArg::True => hexa_convert::StateSource::True,
    };
    let data = hexa_convert::dataset(
        &path.display().to_string(),
        &log.state,
        &log.true_state,
        &log.command,
        source,
    )?;
    Ok(Loaded { data, input_max })
}

fn window(d: Dataset, w: &Option<String>) -> anyhow::Result<Dataset> {
    let Some(w) = w else { return Ok(d) };
    let (a, b) = w
        .split_once(':')
        .ok_or_else(|| anyhow::anyhow!("option --window: `{w}`: expected FROM:TO in seconds"))?;
    let parse = |v: &str, inf: f64| -> anyhow::Result<f64> {
        if v.is_empty() {
            Ok(inf)
        } else {
            v.parse()
                .map_err(|_| anyhow::anyhow!("option --window: `{v}` is not a number"))
        }
    };
    Ok(d.window(parse(a, 0.0)?, parse(b, f64::INFINITY)?)?)
}

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy());
    let ext = path
        .extension()
        .map_or("toml".into(), |e| e.to_string_lossy());
    path.with_file_name(format!("{stem}-{suffix}.{ext}"))
}

fn write_model(path: &Path, model: &VehicleModel, header: &str) -> anyhow::Result<()> {
    let body = toml::to_string(&ModelFile::from_model(model))
        .context("serialising the identified model")?;
    std::fs::write(path, format!("{header}{body}"))
        .with_context(|| format!("writing {}", path.display()))?;
    // The file must load back exactly as a model file does everywhere else.
    ModelFile::load(path)?;
    Ok(())
}

fn fmt_matrix(out: &mut String, name: &str, m: &nalgebra::Matrix4<f64>) {
    for i in 0..4 {
        let lead = if i == 0 {
            format!("{name} =")
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "  {lead:<4} [{:>9.4} {:>9.4} {:>9.4} {:>9.4} ]",
            m[(i, 0)],
            m[(i, 1)],
            m[(i, 2)],
            m[(i, 3)]
        );
    }
}

/// A percentage with three decimals, or in scientific notation when that would read 0.000.
fn percent(p: f64) -> String {
    if p.abs() >= 1e-3 {
        format!("{p:.3}")
    } else {
        format!("{p:.1e}")
    }
}

fn report_dmdc(fit: &DmdcFit, truth: Option<&DmdcDynamics>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "DMDc ({}{}), {} snapshots, rank {} → kept {} of {}",
        fit.options.derivative,
        if fit.options.instrument {
            ", instrumental variables"
        } else {
            ", least squares"
        },
        fit.snapshots,
        fit.options.rank,
        fit.rank,
        fit.singular_values.len()
    );
    let sv: Vec<String> = fit
        .singular_values
        .iter()
        .map(|v| format!("{v:.4e}"))
        .collect();
    let _ = writeln!(s, "  singular values of Ω: {}", sv.join(" "));
    let _ = write!(s, "  velocity noise σ̂ = {:.2e}", fit.noise_std);
    if let Some(t) = fit.threshold {
        let _ = write!(s, ", optimal hard threshold τ = {t:.3e}");
    }
    s.push('\n');
    fmt_matrix(&mut s, "A", &fit.a);
    fmt_matrix(&mut s, "B", &fit.b);
    if let Some(t) = truth {
        let _ = writeln!(
            s,
            "  ‖[A B] − [A₀ B₀]‖_F / ‖[A₀ B₀]‖_F = {} %",
            percent(100.0 * fit.relative_error(t))
        );
    }
    s
}

fn report_el(fit: &ElFit) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Euler–Lagrange (a = {}, b = {}{}), {} samples per channel; equation-error RMS {:.3e} {:.3e} {:.3e} {:.3e}",
        fit.a,
        fit.b,
        if fit.bounded {
            ", bounded QP (Clarabel)"
        } else {
            ""
        },
        fit.samples,
        fit.residual_rms[0],
        fit.residual_rms[1],
        fit.residual_rms[2],
        fit.residual_rms[3]
    );
    for p in &fit.params {
        let name = format!("ζ{}", p.index);
        let body = match &p.status {
            Identifiability::Identified => {
                let se = p.std_err.unwrap_or(f64::NAN);
                let flag = if p.value.abs() < 2.0 * se {
                    "   (not significant: |ζ| < 2 s.e.)"
                } else {
                    ""
                };
                let bound = if p.at_bound { "   (at its bound)" } else { "" };
                format!("{:>11.5} ± {:<9.2e}{flag}{bound}", p.value, se)
            }
            Identifiability::NotIdentifiable { reason } => {
                format!(
                    "{:>11}   not identifiable: {reason}; set to {}",
                    "—", p.value
                )
            }
            Identifiability::Combination { with } => {
                let w: Vec<String> = with.iter().map(|i| format!("ζ{i}")).collect();
                format!(
                    "{:>11.5}   only its combination with {} is identifiable (minimum-norm split)",
                    p.value,
                    w.join(", ")
                )
            }
        };
        let _ = writeln!(s, "  {name:<4} {:<12} {body}", p.regressor);
    }
    s
}

const CHANNELS: [&str; 4] = ["μ_l", "μ_m", "μ_n", "ω"];

fn ise_table(rows: &[(&str, &Validation)]) -> String {
    let mut s = format!("  {:<8}", "ISE");
    for c in CHANNELS {
        let _ = write!(s, "{c:>12}");
    }
    s.push_str("      fit % per channel\n");
    for (name, v) in rows {
        let _ = write!(s, "  {name:<8}");
        for i in 0..4 {
            let _ = write!(s, "{:>12.4e}", v.ise[i]);
        }
        let fits: Vec<String> = v.fit_percent.iter().map(|f| format!("{f:.1}")).collect();
        let _ = writeln!(
            s,
            "      {}{}",
            fits.join(" / "),
            if v.finite { "" } else { "   (diverged)" }
        );
    }
    s
}

fn series_csv(rows: &[(&str, &Validation)]) -> String {
    let mut s = String::from("t_s,mu_l,mu_m,mu_n,omega");
    for (name, _) in rows {
        for c in ["mu_l", "mu_m", "mu_n", "omega"] {
            let _ = write!(s, ",{}_{c}", name.to_lowercase());
        }
    }
    s.push('\n');
    let Some((_, first)) = rows.first() else {
        return s;
    };
    for k in 0..first.t.len() {
        let _ = write!(s, "{}", first.t[k]);
        for v in first.measured[k].iter() {
            let _ = write!(s, ",{v}");
        }
        for (_, v) in rows {
            for x in v.simulated[k].iter() {
                let _ = write!(s, ",{x}");
            }
        }
        s.push('\n');
    }
    s
}

/// Runs `hexa sysid`.
pub fn run(args: &SysidArgs) -> anyhow::Result<ExitCode> {
    let method = if args.compare {
        Method::Both
    } else {
        args.method
    };
    let rank: RankSelection = args.rank.parse()?;
    let bounds: Vec<ZetaBound> = args
        .zeta_bounds
        .iter()
        .map(|b| b.parse())
        .collect::<Result<_, _>>()?;
    let dmdc_options = DmdcOptions {
        rank,
        derivative: match args.derivative {
            DerivativeArg::Zoh => Derivative::Zoh,
            DerivativeArg::Filter => Derivative::Filter {
                lambda: args.lambda,
            },
        },
        instrument: args.instrument,
    };
    let el_options = ElOptions {
        a: args.a,
        b: args.b,
        lambda: args.lambda,
        bounds,
    };
    // The options the library will use, checked before any data is read.
    if matches!(method, Method::Dmdc | Method::Both) {
        dmdc_options.validate()?;
    }
    if matches!(method, Method::El | Method::Both) {
        el_options.validate()?;
    }
    let loaded = load(&args.data, args.source, args.allow_truncated)?;
    let data = window(loaded.data, &args.window)?;
    let val = match &args.validate {
        Some(p) => Some(load(p, args.source, args.allow_truncated)?.data),
        None => None,
    };
    let truth = match &args.truth {
        Some(p) => match ModelFile::load(p)?.dynamics {
            Dynamics::Dmdc(d) => Some(d),
            Dynamics::EulerLagrange(_) => {
                bail!("--truth {}: an [A B] error needs a dmdc model", p.display())
            }
        },
        None => None,
    };
    println!(
        "data {}: {} samples, Δt = {:.4} s, {:.1} s",
        data.origin,
        data.len(),
        data.dt(),
        data.len() as f64 * data.dt()
    );
    // Before any fit: data that does not excite every direction gives a model made up there.
    let excitation = hexa_sysid::excitation_report(
        &data,
        &ExcitationOptions {
            input_max: loaded.input_max,
        },
    );
    match excitation.check() {
        Ok(()) => println!("{}", excitation.summary()),
        Err(e) if args.allow_poor_excitation => {
            eprintln!(
                "hexa sysid: warning: {e}\n  fitting anyway (--allow-poor-excitation): the model \
                 is not determined by the data in that direction"
            );
            println!("{}", excitation.summary());
        }
        Err(e) => bail!(
            "{e}\n  fly an excitation that drives every channel (e.g. \
             deploy/scenarios/sysid-excite.toml), or pass --allow-poor-excitation to fit anyway"
        ),
    }
    let source = args.data.display().to_string();
    let mut models: Vec<(&str, VehicleModel)> = Vec::new();
    if matches!(method, Method::Dmdc | Method::Both) {
        let fit = hexa_sysid::identify_dmdc(&data, &dmdc_options)?;
        print!("\n{}", report_dmdc(&fit, truth.as_ref()));
        let scan = hexa_sysid::dead_time_scan(&data, 5);
        let best = scan
            .iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(0, |b| b.0);
        let cells: Vec<String> = scan.iter().map(|(d, r)| format!("{d}: {r:.3e}")).collect();
        println!(
            "  dead-time scan (one-step residual by input shift, samples): {}\n  \
             → the data fits best with a dead time of {best} samples ({:.2} s){}",
            cells.join("  "),
            best as f64 * data.dt(),
            if best > 0 {
                "; model files hold none, so it is left in the poles"
            } else {
                ""
            }
        );
        models.push((
            "DMDc",
            VehicleModel {
                name: "identified-dmdc".into(),
                kinematics: Kinematics::default(),
                dynamics: Dynamics::Dmdc(fit.dynamics()),
            },
        ));
    }
    if matches!(method, Method::El | Method::Both) {
        let fit = hexa_sysid::identify_el(&data, &el_options)?;
        print!("\n{}", report_el(&fit));
        let dynamics = fit.dynamics().ok_or_else(|| {
            anyhow::anyhow!(
                "the identified H(ζ, a, b) is singular: the data does not determine the inertia \
                 terms (excite every channel, or bound ζ1, ζ3, ζ5, ζ9 away from 0 with --zeta-bound)"
            )
        })?;
        models.push((
            "EL",
            VehicleModel {
                name: "identified-el".into(),
                kinematics: Kinematics::default(),
                dynamics: Dynamics::EulerLagrange(dynamics),
            },
        ));
    }
    let (vdata, label) = match &val {
        Some(v) => (v, "held-out"),
        None => (&data, "in-sample (no --validate given)"),
    };
    let results: Vec<(&str, Validation)> = models
        .iter()
        .map(|(n, m)| (*n, hexa_sysid::validate(&m.dynamics, vdata)))
        .collect();
    let rows: Vec<(&str, &Validation)> = results.iter().map(|(n, v)| (*n, v)).collect();
    println!(
        "\nvalidation on {} ({label}): {} samples, simulated from the measured commands\n{}",
        vdata.origin,
        vdata.len(),
        ise_table(&rows)
    );
    if args.compare {
        let better: Vec<String> = (0..4)
            .map(|i| {
                let (d, e) = (rows[0].1.ise[i], rows[1].1.ise[i]);
                format!("{} {}", CHANNELS[i], if d <= e { "DMDc" } else { "EL" })
            })
            .collect();
        println!(
            "  lower ISE: {}   (paper, Fig. 6: EL 1.26 / 0.35 / 0.0104 / 0.104, DMD 0.56 / 0.16 / 0.0100 / 0.038)",
            better.join(", ")
        );
    }
    if let Some(path) = &args.fly {
        println!("\n{}", fly(path, &models, &args.fly_seeds)?);
    }
    if let Some(dir) = &args.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let plot = hexa_report::ValidationPlot {
            title: format!("Validation ({label}) — {}", vdata.origin),
            t: &vdata.t,
            measured: &vdata.mu,
            models: rows
                .iter()
                .map(|(n, v)| hexa_report::ModelSeries {
                    name: n,
                    ise: v.ise,
                    simulated: &v.simulated,
                })
                .collect(),
        };
        let [png, svg] = hexa_report::write_validation_figure(&plot, dir, "sysid_validation")?;
        println!("wrote {} and {}", png.display(), svg.display());
    }
    if let Some(path) = &args.series_csv {
        std::fs::write(path, series_csv(&rows))
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote validation series {}", path.display());
    }
    if let Some(out) = &args.out {
        for (name, model) in &models {
            let path = if models.len() > 1 {
                with_suffix(out, &name.to_lowercase())
            } else {
                out.clone()
            };
            let header = format!(
                "# Identified by `hexa sysid` ({name}) from {source}.\n\
                 # mu = [mu_l, mu_m, mu_n, omega], u = mu_ref; see deploy/models/paper-dmd.toml.\n"
            );
            write_model(&path, model, &header)?;
            println!("wrote {name} model {}", path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
