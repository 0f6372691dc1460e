//! Reports from any hexa MCAP log — the figures of the paper's results section, the run's
//! metrics and a one-page summary — plus comparisons of several runs and CSV export.
//!
//! Contract:
//! * The input is a log as the logger service or `hexa sim --out` writes it; the scenario it
//!   flew comes from the log's `hexa.scenario` metadata (or is given explicitly), because the
//!   reference and the obstacles' true paths are the scenario's.
//! * [`metrics_from_log`] computes the same [`Metrics`] as `hexa sim`, sample for sample: on
//!   the logged true states (every plant substep), the scenario's true obstacle positions,
//!   and the controller's telemetry. For a `hexa sim` log it equals the printed metrics.
//! * Every figure is written as PNG and SVG with the same content, drawn with an embedded
//!   font (DejaVu Sans), so no system fonts or network are needed.
//!
//! Figures (`<stem>.png`, `<stem>.svg`): `path_3d`, `path_top`, `tracking_error`, `commands`,
//! `solve_time`, `clearance` — see [`FIGURES`].

#![warn(missing_docs)]

mod error;
mod export;
mod fig_clearance;
mod fig_commands;
mod fig_fleet;
mod fig_path;
mod fig_solve;
mod fig_sysid;
mod fig_tracking;
mod fleet_log;
mod fleet_run;
mod markdown;
mod metrics;
mod render;
mod run;
mod services;

pub use error::ReportError;
pub use export::{columns, export_csv};
pub use fig_fleet::write_fleet_figures;
pub use fig_sysid::{ModelSeries, ValidationPlot, write_validation_figure};
pub use fleet_log::{Pairing, fleet_from_logs};
pub use fleet_run::{FleetRun, fleet_json, pairing_of, write_fleet_report};
pub use hexa_sim::Metrics;
pub use markdown::{write_compare, write_report};
pub use metrics::{control_loop_latency, metrics_from_log};
pub use run::{Run, RunSource};

/// The figures of a report: file stem and what it shows.
pub const FIGURES: [(&str, &str); 6] = [
    (
        "path_3d",
        "Flown path against the reference in 3-D (isometric), with the obstacles' paths and their safety spheres at the closest approach.",
    ),
    (
        "path_top",
        "Top view (x–y) of the same, to scale: obstacle bodies and safety circles (r_i + r_safe) at the closest approach.",
    ),
    (
        "tracking_error",
        "Position error per axis and its norm, and the yaw error, over time; the metrics window is shaded out before it starts.",
    ),
    (
        "commands",
        "The four velocity commands against their bounds, and their per-sample changes against the rate limits; non-tracking ticks marked.",
    ),
    (
        "solve_time",
        "NMPC tick time per tick against the sample time (log scale), coloured by SQP iterations, fallback ticks marked; SQP and interior-point iterations below.",
    ),
    (
        "clearance",
        "Distance from the vehicle to each obstacle's surface against the safety radius.",
    ),
];
