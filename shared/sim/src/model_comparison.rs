//! The same scenario flown with the controller on different prediction models (its own, and
//! identified ones), on several seeds: how much each model costs in tracking and safety.

use crate::{Metrics, SimError, run_lockstep};
use hexa_model::VehicleModel;
use hexa_scenario::Scenario;

/// One controller model's figures over the seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelRow {
    /// The model's label (`own (<name>)` for the scenario's own).
    pub name: String,
    /// Tracking RMSE: mean over the seeds \[m\].
    pub rmse_mean_m: f64,
    /// Tracking RMSE: population standard deviation over the seeds \[m\].
    pub rmse_sd_m: f64,
    /// Mean over the seeds of the per-seed RMSE ratio to the own model, minus 1.
    pub rmse_vs_own: f64,
    /// Largest position error over the seeds \[m\].
    pub max_err_m: f64,
    /// Smallest clearance over the seeds \[m\] (`None` without obstacles).
    pub min_clearance_m: Option<f64>,
    /// Safety violations, all seeds.
    pub safety_violations: u64,
    /// Fallback ticks, all seeds.
    pub fallback_ticks: u64,
    /// Worst per-seed solve-time p99 \[ms\].
    pub solve_p99_ms: f64,
}

/// Every model's row, the scenario's own model first.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelComparison {
    /// The seeds flown.
    pub seeds: Vec<u64>,
    /// One row per model.
    pub rows: Vec<ModelRow>,
}

/// Flies `base` (lockstep) with its own controller model, then with each of `models`, on each
/// of `seeds` (the scenario's own seed when empty).
pub fn compare_models(
    base: &Scenario,
    models: &[(String, VehicleModel)],
    seeds: &[u64],
) -> Result<ModelComparison, SimError> {
    let seeds: Vec<u64> = if seeds.is_empty() {
        vec![base.spec.run.seed]
    } else {
        seeds.to_vec()
    };
    let mut controllers: Vec<(String, VehicleModel)> = vec![(
        format!("own ({})", base.controller_model.name),
        base.controller_model.clone(),
    )];
    controllers.extend(models.iter().cloned());
    // metrics[model][seed]
    let mut metrics: Vec<Vec<Metrics>> = vec![Vec::new(); controllers.len()];
    for &seed in &seeds {
        for (i, (_, model)) in controllers.iter().enumerate() {
            let mut sc = base.clone();
            sc.spec.run.seed = seed;
            sc.controller_model = model.clone();
            metrics[i].push(run_lockstep(&sc, |_| {})?.metrics);
        }
    }
    let n = seeds.len() as f64;
    let rows = controllers
        .iter()
        .zip(&metrics)
        .map(|((name, _), ms)| {
            let rmse: Vec<f64> = ms.iter().map(|m| m.rmse_pos_m).collect();
            let mean = rmse.iter().sum::<f64>() / n;
            let sd = (rmse.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
            let ratio = ms
                .iter()
                .zip(&metrics[0])
                .map(|(m, o)| m.rmse_pos_m / o.rmse_pos_m)
                .sum::<f64>()
                / n;
            ModelRow {
                name: name.clone(),
                rmse_mean_m: mean,
                rmse_sd_m: sd,
                rmse_vs_own: ratio - 1.0,
                max_err_m: ms.iter().map(|m| m.max_pos_err_m).fold(0.0, f64::max),
                min_clearance_m: ms.iter().filter_map(|m| m.min_clearance_m).reduce(f64::min),
                safety_violations: ms.iter().map(|m| m.safety_violations).sum(),
                fallback_ticks: ms.iter().map(|m| m.fallback_ticks).sum(),
                solve_p99_ms: ms.iter().map(|m| m.solve_ms.p99).fold(0.0, f64::max),
            }
        })
        .collect();
    Ok(ModelComparison { seeds, rows })
}
