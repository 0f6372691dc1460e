//! Writing a report (figures, `metrics.json`, `report.md`) or a comparison of runs.

use crate::render::render;
use crate::run::Run;
use crate::{FIGURES, ReportError};
use hexa_sim::Metrics;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Draws every figure of `runs` (one run: a report; several: overlaid) into `dir`.
fn figures(runs: &[Run], dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let mut files = Vec::new();
    for (stem, _) in FIGURES {
        let pair = match stem {
            "path_3d" => render(&crate::fig_path::Isometric(runs), dir, stem)?,
            "path_top" => render(&crate::fig_path::TopView(runs), dir, stem)?,
            "tracking_error" => render(&crate::fig_tracking::Tracking(runs), dir, stem)?,
            "commands" => render(&crate::fig_commands::Commands(runs), dir, stem)?,
            "solve_time" => render(&crate::fig_solve::SolveTime(runs), dir, stem)?,
            "clearance" => render(&crate::fig_clearance::Clearance(runs), dir, stem)?,
            other => unreachable!("figure {other} has no drawing"),
        };
        files.extend(pair);
    }
    Ok(files)
}

fn write(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(ReportError::write(path))
}

/// The rows of the summary table: name, unit, and the value of each metric.
fn rows(m: &Metrics) -> Vec<(&'static str, String)> {
    let opt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3}"));
    vec![
        ("ticks", m.ticks.to_string()),
        ("simulated time [s]", format!("{:.1}", m.duration_s)),
        ("position RMSE [m]", format!("{:.4}", m.rmse_pos_m)),
        (
            "largest position error [m]",
            format!("{:.4}", m.max_pos_err_m),
        ),
        (
            "smallest clearance to an obstacle [m]",
            opt(m.min_clearance_m),
        ),
        (
            "safety radius r_safe [m]",
            format!("{:.2}", m.safety_radius_m),
        ),
        (
            "substeps inside r_safe (violations)",
            m.safety_violations.to_string(),
        ),
        ("tick time p50 [ms]", format!("{:.3}", m.solve_ms.p50)),
        ("tick time p99 [ms]", format!("{:.3}", m.solve_ms.p99)),
        ("tick time max [ms]", format!("{:.3}", m.solve_ms.max)),
        ("tick time mean [ms]", format!("{:.3}", m.solve_ms.mean)),
        ("converged ticks", m.converged_ticks.to_string()),
        ("iteration-limit ticks", m.iteration_limit_ticks.to_string()),
        ("time-limit ticks", m.time_limit_ticks.to_string()),
        ("solver failures", m.solver_failures.to_string()),
        ("fallback ticks", m.fallback_ticks.to_string()),
        ("hover ticks", m.hover_ticks.to_string()),
        ("refused states", m.rejected_states.to_string()),
        (
            "SQP iterations per tick (mean)",
            format!("{:.2}", m.sqp_iterations_mean),
        ),
        (
            "interior-point iterations per tick (mean)",
            format!("{:.1}", m.qp_iterations_mean),
        ),
        (
            "control-loop latency p50 [ms]",
            opt(m.control_loop_latency_ms.map(|l| l.p50)),
        ),
        (
            "control-loop latency p99 [ms]",
            opt(m.control_loop_latency_ms.map(|l| l.p99)),
        ),
        (
            "control-loop latency max [ms]",
            opt(m.control_loop_latency_ms.map(|l| l.max)),
        ),
    ]
}

fn figure_section(out: &mut String) {
    out.push_str("\n## Figures\n\nEach figure is also in SVG beside its PNG.\n");
    for (stem, what) in FIGURES {
        let _ = write!(out, "\n### {stem}\n\n{what}\n\n![{stem}]({stem}.png)\n");
    }
}

fn log_line(run: &Run) -> String {
    let counts = run
        .counts
        .iter()
        .map(|(t, n)| format!("{} {n}", t.rsplit('/').next().unwrap_or(t)))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "`{}`{} — messages: {counts}",
        run.log_path.display(),
        if run.truncated {
            " (truncated: its writer was stopped before closing it)"
        } else {
            ""
        }
    )
}

/// Writes the report of `run` into `dir`: six figures as PNG and SVG, `metrics.json` (the
/// fields of `hexa sim --json`) and `report.md`. Returns the files written.
pub fn write_report(run: &Run, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(ReportError::write(dir))?;
    let mut files = figures(std::slice::from_ref(run), dir)?;
    let json = dir.join("metrics.json");
    let text = serde_json::to_string_pretty(&run.metrics).map_err(|e| ReportError::Draw {
        path: json.clone(),
        message: e.to_string(),
    })?;
    write(&json, &(text + "\n"))?;
    files.push(json);
    let mut md = String::new();
    let _ = writeln!(md, "# hexa report — {}\n", run.spec.name);
    if !run.spec.description.is_empty() {
        let _ = writeln!(md, "{}\n", run.spec.description.trim());
    }
    let _ = writeln!(md, "Log: {}\n", log_line(run));
    md.push_str("## Summary\n\n| metric | value |\n|---|---:|\n");
    for (name, value) in rows(&run.metrics) {
        let _ = writeln!(md, "| {name} | {value} |");
    }
    let _ = writeln!(
        md,
        "\nTracking is measured from t = {} s; clearance and violations over the whole run, on the true state at every plant substep.",
        run.spec.run.metrics_from_s
    );
    if !run.health.is_empty() {
        md.push_str(
            "\n## Services\n\nThe last heartbeat of each service process: what its subscriptions received, refused as malformed and missed (gaps, per publisher), what it published, and the vehicle's command gate (refused values, clamped commands, commands from a source not in control), and the readers its lossless publishers gave up waiting for (lockstep runs).\n\n",
        );
        md.push_str(&crate::services::services_table(&run.health));
    }
    figure_section(&mut md);
    let path = dir.join("report.md");
    write(&path, &md)?;
    files.push(path);
    Ok(files)
}

/// Writes the comparison of `runs` into `dir`: the figures with every run overlaid,
/// `compare.json` (each run's metrics, in order) and `compare.md` (the metrics side by side).
pub fn write_compare(runs: &[Run], dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(ReportError::write(dir))?;
    let mut files = figures(runs, dir)?;
    let json = dir.join("compare.json");
    let all: Vec<serde_json::Value> = runs
        .iter()
        .map(|r| serde_json::json!({ "label": r.label, "log": r.log_path, "metrics": r.metrics }))
        .collect();
    let text = serde_json::to_string_pretty(&all).map_err(|e| ReportError::Draw {
        path: json.clone(),
        message: e.to_string(),
    })?;
    write(&json, &(text + "\n"))?;
    files.push(json);
    let mut md = String::from("# hexa comparison\n\n");
    for (i, r) in runs.iter().enumerate() {
        let _ = writeln!(
            md,
            "{}. **{}** ({}): {}",
            i + 1,
            r.label,
            r.spec.name,
            log_line(r)
        );
    }
    md.push_str("\n## Metrics\n\n| metric |");
    for r in runs {
        let _ = write!(md, " {} |", r.label);
    }
    md.push_str("\n|---|");
    md.push_str(&"---:|".repeat(runs.len()));
    md.push('\n');
    let table: Vec<Vec<(&str, String)>> = runs.iter().map(|r| rows(&r.metrics)).collect();
    for (k, (name, _)) in table[0].iter().enumerate() {
        let _ = write!(md, "| {name} |");
        for t in &table {
            let _ = write!(md, " {} |", t[k].1);
        }
        md.push('\n');
    }
    figure_section(&mut md);
    let path = dir.join("compare.md");
    write(&path, &md)?;
    files.push(path);
    Ok(files)
}
