//! A fleet's figures as `hexa sim` and `hexa run` print and write them: one line per
//! vehicle, the least separation, the figures and the JSON.

use anyhow::Context;
use hexa_scenario::Scenario;
use hexa_sim::FleetResult;
use std::path::Path;

/// Prints every vehicle's figures and the least distance between two centres.
pub fn print(scenario: &Scenario, result: &FleetResult) {
    println!(
        "scenario {}: {} vehicles, {:.1} s simulated",
        scenario.spec.name,
        result.vehicles.len(),
        scenario.spec.run.duration_s
    );
    println!(
        "vehicle   rmse [m]  at goal [m]  obstacle clearance [m]  obstacle violations  solve p50 / p99 [ms]"
    );
    for v in &result.vehicles {
        let m = &v.metrics;
        println!(
            "{:<9} {:>8.4}  {:>11.3}  {:>22}  {:>19}  {:>8.3} / {:.3}",
            v.id,
            m.rmse_pos_m,
            v.goal_error_m,
            m.min_clearance_m
                .map_or_else(|| "-".to_string(), |c| format!("{c:.3}")),
            m.safety_violations,
            m.solve_ms.p50,
            m.solve_ms.p99
        );
    }
    println!(
        "separation  least {:.3} m between two centres (must keep {:.3} m: 2 r + r_safe)   violations {} substeps   plans refused {}",
        result.least_separation_m,
        result.required_separation_m,
        result.separation_violations,
        result.plans_refused
    );
}

/// Writes the top view and the separation over time into `dir` and names them.
pub fn write_figures(result: &FleetResult, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for path in hexa_report::write_fleet_figures(result, dir)? {
        println!("figure: {}", path.display());
    }
    Ok(())
}

/// Writes the figures as JSON to `path`.
pub fn write_json(scenario: &Scenario, result: &FleetResult, path: &Path) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(&hexa_report::fleet_json(&scenario.spec.name, result))?;
    std::fs::write(path, text + "\n")
        .with_context(|| format!("writing metrics to {}", path.display()))
}
