//! A fleet's flight: every vehicle's path from above, to scale, and the least distance between
//! two vehicles over time against the distance they must keep.

use crate::ReportError;
use crate::render::{self, DrawResult, Figure, axis_desc, legend, legend_line};
use hexa_sim::FleetResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Top view (x–y) of every vehicle's path, to scale: a dot at the start, a cross at the end.
struct FleetTopView<'a>(&'a FleetResult);

impl Figure for FleetTopView<'_> {
    fn size(&self) -> (u32, u32) {
        (1100, 1000)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let fleet = self.0;
        let all = fleet.paths.iter().flatten();
        let x = render::span(all.clone().map(|p| p[0]), 0.08);
        let y = render::span(all.map(|p| p[1]), 0.08);
        // Equal scales: widen the narrower range.
        let (dx, dy) = (x.end - x.start, y.end - y.start);
        let (x, y) = if dx < dy {
            let g = (dy - dx) / 2.0;
            ((x.start - g)..(x.end + g), y)
        } else {
            let g = (dx - dy) / 2.0;
            (x, (y.start - g)..(y.end + g))
        };
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{} vehicles from above — least distance {:.3} m (must keep {:.3} m)",
                    fleet.vehicles.len(),
                    fleet.least_separation_m,
                    fleet.required_separation_m
                ),
                render::title(),
            )
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(70)
            .build_cartesian_2d(x, y)?;
        render::styled_mesh(&mut chart)
            .x_desc("x [m]")
            .y_desc("y [m]")
            .draw()?;
        for (i, (path, run)) in fleet.paths.iter().zip(&fleet.vehicles).enumerate() {
            let color = render::series(i);
            chart
                .draw_series(LineSeries::new(
                    path.iter().map(|p| (p[0], p[1])),
                    color.stroke_width(2),
                ))?
                .label(run.id.clone())
                .legend(legend_line(color, 3));
            if let (Some(first), Some(last)) = (path.first(), path.last()) {
                chart.draw_series(std::iter::once(Circle::new(
                    (first[0], first[1]),
                    5,
                    color.filled(),
                )))?;
                chart.draw_series(std::iter::once(Cross::new(
                    (last[0], last[1]),
                    7,
                    color.stroke_width(2),
                )))?;
            }
        }
        if fleet.vehicles.len() <= 16 {
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}

/// The least distance between two vehicles' centres at each control period.
struct Separation<'a>(&'a FleetResult);

impl Figure for Separation<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let fleet = self.0;
        let t = render::span(fleet.separation.iter().map(|s| s.0), 0.0);
        let shown = fleet
            .separation
            .iter()
            .map(|s| s.1)
            .filter(|d| d.is_finite())
            .chain([0.0, fleet.required_separation_m]);
        let mut d = render::span(shown, 0.05);
        d.start = 0.0;
        let mut chart = ChartBuilder::on(root)
            .caption(
                "least distance between two vehicles' centres",
                render::title(),
            )
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(70)
            .build_cartesian_2d(t.clone(), d)?;
        render::styled_mesh(&mut chart)
            .x_desc("t [s]")
            .y_desc("distance [m]")
            .axis_desc_style(axis_desc())
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                fleet.separation.iter().copied(),
                render::series(0).stroke_width(2),
            ))?
            .label("least distance (every 10 ms substep, per period)")
            .legend(legend_line(render::series(0), 3));
        chart
            .draw_series(LineSeries::new(
                [t.start, t.end].map(|x| (x, fleet.required_separation_m)),
                RED.stroke_width(2),
            ))?
            .label("2 r + r_safe")
            .legend(legend_line(RED, 3));
        legend(&mut chart, SeriesLabelPosition::LowerRight)
    }
}

/// Writes `fleet_top` and `separation` (PNG and SVG) into `dir`; returns their paths.
pub fn write_fleet_figures(fleet: &FleetResult, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    written.extend(render::render(&FleetTopView(fleet), dir, "fleet_top")?);
    written.extend(render::render(&Separation(fleet), dir, "separation")?);
    Ok(written)
}
