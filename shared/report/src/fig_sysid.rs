//! System identification: measured velocities against each identified model simulated from
//! the measured commands (`hexa sysid`, the paper's Figs. 3 and 5).

use crate::ReportError;
use crate::render::{self, DrawResult, Figure, REFERENCE, legend_line};
use nalgebra::Vector4;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const NAMES: [(&str, &str); 4] = [
    ("μ_l (forward)", "m/s"),
    ("μ_m (lateral)", "m/s"),
    ("μ_n (vertical)", "m/s"),
    ("ω (yaw rate)", "rad/s"),
];

/// One model's curve: its name, ISE per channel and simulated `μ̂`.
#[derive(Debug, Clone)]
pub struct ModelSeries<'a> {
    /// Legend name.
    pub name: &'a str,
    /// ISE per channel (shown in the legend).
    pub ise: [f64; 4],
    /// Simulated `μ̂` at the sample times.
    pub simulated: &'a [Vector4<f64>],
}

/// Measured and simulated velocity series on one validation dataset.
#[derive(Debug, Clone)]
pub struct ValidationPlot<'a> {
    /// Figure title (the dataset).
    pub title: String,
    /// Sample times \[s\].
    pub t: &'a [f64],
    /// Measured `μ`.
    pub measured: &'a [Vector4<f64>],
    /// The models' curves.
    pub models: Vec<ModelSeries<'a>>,
}

impl Figure for ValidationPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (1600, 1400)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let root = root.titled(&self.title, render::title())?;
        let panels = root.split_evenly((4, 1));
        let t0 = self.t.first().copied().unwrap_or(0.0);
        let t1 = self.t.last().copied().unwrap_or(1.0).max(t0 + 1e-3);
        for (c, area) in panels.iter().enumerate() {
            let (name, unit) = NAMES[c];
            let finite = |v: &Vector4<f64>| v[c].is_finite().then_some(v[c]);
            let y = render::span(
                self.measured.iter().filter_map(finite).chain(
                    self.models
                        .iter()
                        .flat_map(|m| m.simulated.iter().filter_map(finite)),
                ),
                0.08,
            );
            let mut chart = ChartBuilder::on(area)
                .caption(name, render::panel_title())
                .margin(10)
                .x_label_area_size(if c == 3 { 45 } else { 25 })
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, y)?;
            let mut mesh = render::styled_mesh(&mut chart);
            mesh.y_desc(format!("[{unit}]"));
            if c == 3 {
                mesh.x_desc("t [s]");
            }
            mesh.draw()?;
            chart
                .draw_series(LineSeries::new(
                    self.t.iter().zip(self.measured).map(|(t, v)| (*t, v[c])),
                    // A wide light band under the models' lines, so both stay visible where
                    // they coincide.
                    REFERENCE.mix(0.3).stroke_width(5),
                ))?
                .label("measured")
                .legend(legend_line(REFERENCE.mix(0.3), 5));
            for (i, m) in self.models.iter().enumerate() {
                let color = render::series(i);
                chart
                    .draw_series(LineSeries::new(
                        self.t
                            .iter()
                            .zip(m.simulated.iter())
                            .filter(|(_, v)| v[c].is_finite())
                            .map(|(t, v)| (*t, v[c])),
                        color.stroke_width(2),
                    ))?
                    .label(format!("{} (ISE {:.3e})", m.name, m.ise[c]))
                    .legend(legend_line(color, 2));
            }
            render::legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// Writes `dir/stem.png` and `dir/stem.svg`.
pub fn write_validation_figure(
    plot: &ValidationPlot<'_>,
    dir: &Path,
    stem: &str,
) -> Result<[PathBuf; 2], ReportError> {
    render::render(plot, dir, stem)
}
