//! A fleet's run read back from its log for `hexa report`: the scenario (recorded in the log
//! or given), every vehicle's [`Run`] (its own reference and the shared obstacles, so that
//! its report is a one-vehicle report), and the fleet's figures ([`fleet_from_logs`]) paired
//! as the run kept time — the log's `hexa.run` record; a log without one (a deployment's
//! logger is told no clock) is taken as real time at speed 1.
//!
//! [`write_fleet_report`] writes the fleet's top view and separation figures, `fleet.json`
//! and `fleet.md` into a folder, and each vehicle's report into a folder of its own in it.

use crate::fleet_log::{Pairing, fleet_from_logs};
use crate::markdown::write_report;
use crate::metrics::metrics_from_log;
use crate::run::{Run, RunSource, scenario};
use crate::{ReportError, write_fleet_figures};
use hexa_log::Log;
use hexa_scenario::Scenario;
use hexa_sim::FleetResult;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A fleet's flight from its log.
#[derive(Debug, Clone)]
pub struct FleetRun {
    /// The fleet scenario it flew.
    pub scenario: Scenario,
    /// Every vehicle that flew (labelled by its id), in the scenario's order.
    pub vehicles: Vec<Run>,
    /// Every vehicle's metrics and the separation between them.
    pub fleet: FleetResult,
    /// How the vehicles' states were paired in time.
    pub pairing: Pairing,
    /// The log file.
    pub log_path: PathBuf,
}

/// How the run at `log` kept time, as its logger recorded it.
pub fn pairing_of(log: &Log) -> Pairing {
    match log.clock() {
        Some(("lockstep", _)) => Pairing::SimulatedTime,
        Some((_, speed)) => Pairing::WallClock { speed },
        None => Pairing::WallClock { speed: 1.0 },
    }
}

impl FleetRun {
    /// Reads the log at `log_path` (and a restarted logger's files beside it); `None` when it
    /// is not a fleet's (one vehicle's topics, or a scenario without `[[vehicles]]`).
    pub fn load(log_path: &Path, source: &RunSource) -> Result<Option<Self>, ReportError> {
        let logs = hexa_log::read_run_logs_by_vehicle(log_path)?;
        let Some(any) = logs.values().next() else {
            return Ok(None);
        };
        if logs.len() < 2 {
            return Ok(None);
        }
        let spec = scenario(any, log_path, source)?;
        let (origin, path) = match source {
            RunSource::File(p) => (p.display().to_string(), p.clone()),
            RunSource::Embedded => {
                let recorded = any.scenario().map_or("", |(p, _)| p);
                (
                    format!("{recorded} (recorded in {})", log_path.display()),
                    PathBuf::from(recorded),
                )
            }
        };
        let scenario = Scenario::from_spec(spec, &path).map_err(|e| ReportError::Scenario {
            origin,
            message: e.to_string(),
        })?;
        if !scenario.is_fleet() {
            return Ok(None);
        }
        let pairing = pairing_of(any);
        let fleet = fleet_from_logs(&scenario, &logs, pairing);
        let vehicles = scenario
            .vehicles()
            .into_iter()
            .filter_map(|(id, own)| {
                let log = logs.get(&id).filter(|l| !l.true_state.is_empty())?;
                let metrics = metrics_from_log(&own.spec, log);
                let mut run = Run::from_log(log_path, own.spec, metrics, log);
                run.label = id;
                Some(run)
            })
            .collect();
        Ok(Some(Self {
            scenario,
            vehicles,
            fleet,
            pairing,
            log_path: log_path.to_path_buf(),
        }))
    }
}

/// Writes the fleet's report into `dir`: `fleet_top` and `separation` (PNG and SVG),
/// `fleet.json`, `fleet.md`, and every vehicle's report in `dir/<vehicle>/`.
pub fn write_fleet_report(run: &FleetRun, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(ReportError::write(dir))?;
    let mut files = write_fleet_figures(&run.fleet, dir)?;
    for v in &run.vehicles {
        files.extend(write_report(v, &dir.join(&v.label))?);
    }
    let json = dir.join("fleet.json");
    let text = serde_json::to_string_pretty(&fleet_json(&run.scenario.spec.name, &run.fleet))
        .map_err(|e| ReportError::Draw {
            path: json.clone(),
            message: e.to_string(),
        })?;
    std::fs::write(&json, text + "\n").map_err(ReportError::write(&json))?;
    files.push(json);
    let md_path = dir.join("fleet.md");
    std::fs::write(&md_path, fleet_markdown(run)).map_err(ReportError::write(&md_path))?;
    files.push(md_path);
    Ok(files)
}

/// A fleet's figures as JSON: the separation, and every vehicle's metrics and distance from
/// its goal (`fleet.json`, `hexa sim --json`, `hexa run --json`).
pub fn fleet_json(scenario: &str, f: &FleetResult) -> serde_json::Value {
    let vehicles: Vec<serde_json::Value> = f
        .vehicles
        .iter()
        .map(|v| {
            serde_json::json!({
                "id": v.id,
                "goal_error_m": v.goal_error_m,
                "metrics": v.metrics,
            })
        })
        .collect();
    serde_json::json!({
        "scenario": scenario,
        "least_separation_m": f.least_separation_m,
        "required_separation_m": f.required_separation_m,
        "separation_violations": f.separation_violations,
        "plans_refused": f.plans_refused,
        "vehicles": vehicles,
    })
}

fn fleet_markdown(run: &FleetRun) -> String {
    let f = &run.fleet;
    let spec = &run.scenario.spec;
    let mut md = String::new();
    let _ = writeln!(md, "# hexa fleet report — {}\n", spec.name);
    if !spec.description.is_empty() {
        let _ = writeln!(md, "{}\n", spec.description.trim());
    }
    let paired = match run.pairing {
        Pairing::SimulatedTime => "by simulated time (lockstep)".to_string(),
        Pairing::WallClock { speed } => format!("by the wall clock (real time, speed {speed})"),
    };
    let _ = writeln!(
        md,
        "Log: {} — {} vehicles, {:.1} s simulated; the vehicles' true states paired {paired}.\n",
        run.log_path.display(),
        f.vehicles.len(),
        spec.run.duration_s
    );
    let _ = writeln!(
        md,
        "**Separation**: least {:.3} m between two centres (they must keep {:.3} m: 2 r + r_safe); {} substeps closer; {} plans refused as malformed.\n",
        f.least_separation_m, f.required_separation_m, f.separation_violations, f.plans_refused
    );
    md.push_str("| vehicle | rmse [m] | at goal [m] | obstacle clearance [m] | obstacle violations | solve p50 / p99 [ms] | control loop p50 / p99 [ms] | report |\n|---|---:|---:|---:|---:|---:|---:|---|\n");
    for v in &f.vehicles {
        let m = &v.metrics;
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.3} | {} | {} | {:.3} / {:.3} | {} | [{}/report.md]({}/report.md) |",
            v.id,
            m.rmse_pos_m,
            v.goal_error_m,
            m.min_clearance_m
                .map_or_else(|| "—".to_string(), |c| format!("{c:.3}")),
            m.safety_violations,
            m.solve_ms.p50,
            m.solve_ms.p99,
            m.control_loop_latency_ms.map_or_else(
                || "—".to_string(),
                |l| format!("{:.3} / {:.3}", l.p50, l.p99)
            ),
            v.id,
            v.id
        );
    }
    md.push_str(
        "\n## Figures\n\n![every vehicle's path from above](fleet_top.png)\n\n![the least distance between two vehicles over time](separation.png)\n",
    );
    md
}
