//! `hexa report`, `hexa compare`, `hexa export`: figures, metrics and CSV from MCAP logs.

use anyhow::Context;
use hexa_report::{Run, RunSource};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `hexa report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The MCAP log (from `hexa run`, `hexa sim --out`, or the logger service); a fleet's log
    /// gets the fleet's figures (top view, separation over time), `fleet.md`, and a report
    /// per vehicle in `<out>/<vehicle>/`.
    pub log: PathBuf,
    /// Output folder (default: the log's folder).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The scenario the run flew, for logs that do not record it.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
}

/// `hexa compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Two or more MCAP logs; each is labelled by its folder (or file) name.
    #[arg(required = true, num_args = 2..)]
    pub logs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The scenario the runs flew, for logs that do not record it.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
}

/// `hexa export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The MCAP log.
    pub log: PathBuf,
    /// Output folder: one CSV per topic (state, true_state, command, obstacles, telemetry,
    /// health) and COLUMNS.md documenting every column; a fleet's log gets a folder per
    /// vehicle in it (DIR/<vehicle>/…).
    #[arg(long, value_name = "DIR")]
    pub csv: PathBuf,
}

fn source(scenario: &Option<PathBuf>) -> RunSource {
    scenario
        .clone()
        .map_or(RunSource::Embedded, RunSource::File)
}

/// Writes the report of `log` into `dir` and prints where it went.
pub fn report_into(log: &Path, dir: &Path, scenario: &Option<PathBuf>) -> anyhow::Result<()> {
    let run = Run::load(log, &source(scenario))?;
    let files = hexa_report::write_report(&run, dir)?;
    println!(
        "report: {} ({} files: figures as PNG and SVG, metrics.json)",
        dir.join("report.md").display(),
        files.len()
    );
    Ok(())
}

/// Runs `hexa report`.
pub fn report(a: &ReportArgs) -> anyhow::Result<ExitCode> {
    let dir = a.out.clone().unwrap_or_else(|| {
        a.log
            .parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
    });
    // A fleet's log: the fleet's figures and every vehicle's report.
    if let Some(fleet) = hexa_report::FleetRun::load(&a.log, &source(&a.scenario))? {
        crate::fleet_summary::print(&fleet.scenario, &fleet.fleet);
        hexa_report::write_fleet_report(&fleet, &dir)?;
        println!(
            "report: {} (and a report per vehicle in {}/<vehicle>/)",
            dir.join("fleet.md").display(),
            dir.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let run = Run::load(&a.log, &source(&a.scenario))?;
    println!("{}", run.metrics.summary());
    hexa_report::write_report(&run, &dir)?;
    println!("report: {}", dir.join("report.md").display());
    Ok(ExitCode::SUCCESS)
}

/// How one metric is shown in the comparison table.
type MetricCell = fn(&hexa_report::Metrics) -> String;

/// Runs `hexa compare`.
pub fn compare(a: &CompareArgs) -> anyhow::Result<ExitCode> {
    let mut runs = Vec::with_capacity(a.logs.len());
    for log in &a.logs {
        runs.push(
            Run::load(log, &source(&a.scenario))
                .with_context(|| format!("loading {}", log.display()))?,
        );
    }
    // Logs in folders of the same name (e.g. two `log.mcap` under `runs/x`) need distinct labels.
    for i in 0..runs.len() {
        if runs[..i].iter().any(|r| r.label == runs[i].label) {
            runs[i].label = format!("{} ({})", runs[i].label, i + 1);
        }
    }
    hexa_report::write_compare(&runs, &a.out)?;
    println!(
        "{:<44}{}",
        "metric",
        runs.iter()
            .map(|r| format!("{:>16}", r.label))
            .collect::<String>()
    );
    let rows: [(&str, MetricCell); 7] = [
        ("position RMSE [m]", |m| format!("{:.4}", m.rmse_pos_m)),
        ("smallest clearance [m]", |m| {
            m.min_clearance_m.map_or("—".into(), |v| format!("{v:.3}"))
        }),
        ("safety violations", |m| m.safety_violations.to_string()),
        ("tick p50 [ms]", |m| format!("{:.3}", m.solve_ms.p50)),
        ("tick p99 [ms]", |m| format!("{:.3}", m.solve_ms.p99)),
        ("fallback ticks", |m| m.fallback_ticks.to_string()),
        ("solver failures", |m| m.solver_failures.to_string()),
    ];
    for (name, f) in rows {
        println!(
            "{name:<44}{}",
            runs.iter()
                .map(|r| format!("{:>16}", f(&r.metrics)))
                .collect::<String>()
        );
    }
    println!("comparison: {}", a.out.join("compare.md").display());
    Ok(ExitCode::SUCCESS)
}

/// Runs `hexa export`.
pub fn export(a: &ExportArgs) -> anyhow::Result<ExitCode> {
    // A fleet's log (several vehicles' channels) is written one folder per vehicle.
    let by_vehicle = hexa_log::read_run_logs_by_vehicle(&a.log)?;
    let files = if by_vehicle.len() > 1 {
        let mut files = Vec::new();
        for (vehicle, log) in &by_vehicle {
            files.extend(hexa_report::export_csv(log, &a.csv.join(vehicle))?);
        }
        files
    } else {
        hexa_report::export_csv(&hexa_log::read_log(&a.log)?, &a.csv)?
    };
    for f in &files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
