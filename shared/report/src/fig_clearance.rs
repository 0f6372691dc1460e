//! Distance to each obstacle against the safety radius.

use crate::render::{self, DrawResult, Figure, LIMIT, legend, legend_line, styled_mesh};
use crate::run::Run;
use plotters::coord::Shift;
use plotters::prelude::*;

const MAX_POINTS: usize = 3000;

/// A legend label, a colour and `(t, clearance)` points.
type Line = (String, RGBColor, Vec<(f64, f64)>);

/// Clearance to every obstacle's surface over time.
pub(crate) struct Clearance<'a>(pub &'a [Run]);

impl Figure for Clearance<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let runs = self.0;
        let r_safe = runs[0].spec.controller.nmpc.safety_radius_m;
        let t_end = runs
            .iter()
            .filter_map(|r| r.path.last())
            .map(|s| s.t_s)
            .fold(0.0, f64::max);
        let cap = 4.0; // distances beyond this say nothing about safety: clip the axis
        let lines: Vec<Line> = if runs.len() == 1 {
            let run = &runs[0];
            run.obstacles
                .iter()
                .enumerate()
                .map(|(k, o)| {
                    let pts = run
                        .path
                        .iter()
                        .zip(&o.clearance)
                        .map(|(s, d)| (s.t_s, *d))
                        .collect::<Vec<_>>();
                    (
                        format!(
                            "obstacle #{} (r = {:.2} m), min {:.3} m",
                            o.id,
                            o.radius,
                            o.clearance[o.closest()]
                        ),
                        render::series(k),
                        crate::run::decimate(&pts, MAX_POINTS),
                    )
                })
                .collect()
        } else {
            runs.iter()
                .enumerate()
                .map(|(i, run)| {
                    let pts = (0..run.path.len())
                        .map(|j| {
                            let d = run
                                .obstacles
                                .iter()
                                .map(|o| o.clearance[j])
                                .fold(f64::INFINITY, f64::min);
                            (run.path[j].t_s, d)
                        })
                        .collect::<Vec<_>>();
                    (
                        format!("{}: nearest obstacle", run.label),
                        render::series(i),
                        crate::run::decimate(&pts, MAX_POINTS),
                    )
                })
                .collect()
        };
        let lowest = lines
            .iter()
            .flat_map(|l| l.2.iter().map(|p| p.1))
            .fold(0.0, f64::min);
        let y = (lowest.min(0.0) - 0.1)..cap;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Clearance to obstacles — {}",
                    crate::fig_path::title_of(runs)
                ),
                render::title(),
            )
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..t_end, y.clone())?;
        styled_mesh(&mut chart)
            .x_desc("t [s]")
            .y_desc("‖p − p_i‖ − r_i [m] (clipped at 4 m)")
            .draw()?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(0.0, y.start), (t_end, r_safe)],
                LIMIT.mix(0.10).filled(),
            )))?
            .label(format!("inside the safety radius r_safe = {r_safe:.2} m"))
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 24, y + 6)], LIMIT.mix(0.2).filled())
            });
        chart.draw_series(LineSeries::new(
            [(0.0, r_safe), (t_end, r_safe)],
            LIMIT.stroke_width(2),
        ))?;
        if lines.is_empty() {
            chart.draw_series(std::iter::once(Text::new(
                "no obstacles in this scenario",
                (t_end * 0.35, cap / 2.0),
                render::panel_title(),
            )))?;
        }
        for (name, color, pts) in lines {
            chart
                .draw_series(LineSeries::new(
                    pts.into_iter().map(|(t, d)| (t, d.min(cap))),
                    color.stroke_width(2),
                ))?
                .label(name)
                .legend(legend_line(color, 2));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}
