//! Tracking errors over time.

use crate::render::{self, DrawResult, Figure, legend, legend_line, styled_mesh};
use crate::run::Run;
use plotters::coord::Shift;
use plotters::prelude::*;

const MAX_POINTS: usize = 3000;

/// `a − b` wrapped to (−π, π].
fn angle_diff(a: f64, b: f64) -> f64 {
    hexa_model::wrap_angle(a - b)
}

/// Position and yaw errors.
pub(crate) struct Tracking<'a>(pub &'a [Run]);

impl Figure for Tracking<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let runs = self.0;
        let root = root.titled(
            &format!("Tracking error — {}", crate::fig_path::title_of(runs)),
            render::title(),
        )?;
        let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 * 3 / 5);
        let t_end = runs
            .iter()
            .filter_map(|r| r.path.last())
            .map(|s| s.t_s)
            .fold(0.0, f64::max);
        let window = runs[0].spec.run.metrics_from_s;
        let series: Vec<Vec<(f64, [f64; 5])>> = runs
            .iter()
            .map(|r| {
                r.path_decimated(MAX_POINTS)
                    .iter()
                    .map(|s| {
                        let e = [0, 1, 2].map(|i| s.p[i] - s.reference[i]);
                        let norm = e.iter().map(|v| v * v).sum::<f64>().sqrt();
                        (
                            s.t_s,
                            [e[0], e[1], e[2], norm, angle_diff(s.psi, s.reference[3])],
                        )
                    })
                    .collect()
            })
            .collect();
        // Position errors.
        let y = render::span(
            series.iter().flatten().flat_map(|(_, e)| e[..4].to_vec()),
            0.05,
        );
        let mut chart = ChartBuilder::on(&top)
            .caption("position error p − p_ref", render::panel_title())
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..t_end, y.clone())?;
        styled_mesh(&mut chart).y_desc("error [m]").draw()?;
        shade_before(&mut chart, window, &y)?;
        if runs.len() == 1 {
            let names = ["e_x", "e_y", "e_z", "‖e‖"];
            for (c, name) in names.iter().enumerate() {
                let color = render::series(c);
                chart
                    .draw_series(LineSeries::new(
                        series[0].iter().map(|(t, e)| (*t, e[c])),
                        color.stroke_width(if c == 3 { 3 } else { 2 }),
                    ))?
                    .label(*name)
                    .legend(legend_line(color, 2));
            }
        } else {
            for (i, run) in runs.iter().enumerate() {
                let color = render::series(i);
                chart
                    .draw_series(LineSeries::new(
                        series[i].iter().map(|(t, e)| (*t, e[3])),
                        color.stroke_width(2),
                    ))?
                    .label(format!("‖e‖ {}", run.label))
                    .legend(legend_line(color, 2));
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        // Yaw error.
        let y = render::span(series.iter().flatten().map(|(_, e)| e[4]), 0.05);
        let mut chart = ChartBuilder::on(&bottom)
            .caption("yaw error ψ − ψ_ref", render::panel_title())
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..t_end, y.clone())?;
        styled_mesh(&mut chart)
            .x_desc("t [s]")
            .y_desc("error [rad]")
            .draw()?;
        shade_before(&mut chart, window, &y)?;
        for (i, run) in runs.iter().enumerate() {
            let color = if runs.len() == 1 {
                render::series(4)
            } else {
                render::series(i)
            };
            chart
                .draw_series(LineSeries::new(
                    series[i].iter().map(|(t, e)| (*t, e[4])),
                    color.stroke_width(2),
                ))?
                .label(if runs.len() == 1 {
                    "e_ψ".to_string()
                } else {
                    run.label.clone()
                })
                .legend(legend_line(color, 2));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

/// Greys out `t < window` (before the metrics window starts).
pub(crate) fn shade_before<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    window: f64,
    y: &std::ops::Range<f64>,
) -> DrawResult<DB> {
    if window > 0.0 {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(0.0, y.start), (window, y.end)],
                BLACK.mix(0.07).filled(),
            )))?
            .label(format!("before the metrics window ({window} s)"))
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 24, y + 6)], BLACK.mix(0.1).filled())
            });
    }
    Ok(())
}
