//! Solve time per tick against the sample time, with the SQP and interior-point iterations.

use crate::render::{self, DrawResult, FALLBACK, Figure, LIMIT, legend_line, styled_mesh};
use crate::run::Run;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Solve time and iterations per tick.
pub(crate) struct SolveTime<'a>(pub &'a [Run]);

impl Figure for SolveTime<'_> {
    fn size(&self) -> (u32, u32) {
        (1400, 1100)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let runs = self.0;
        let period_ms = runs[0].spec.run.period_s * 1e3;
        let stats = runs
            .iter()
            .map(|r| {
                let s = r.metrics.solve_ms;
                format!(
                    "{}: p50 {:.2} / p99 {:.2} / max {:.2} ms",
                    r.label, s.p50, s.p99, s.max
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        let root = root.titled(&format!("NMPC tick time — {stats}"), render::panel_title())?;
        let h = root.dim_in_pixel().1;
        let (top, rest) = root.split_vertically(h * 11 / 20);
        let (mid, bottom) = rest.split_vertically(h * 9 / 40);
        let t_end = runs
            .iter()
            .filter_map(|r| r.ticks.last())
            .map(|s| s.t_s)
            .fold(0.0, f64::max)
            .max(1e-3);
        let (mut lo, mut hi) = (f64::INFINITY, period_ms);
        for t in runs.iter().flat_map(|r| &r.ticks) {
            if t.solve_ms > 0.0 {
                lo = lo.min(t.solve_ms);
                hi = hi.max(t.solve_ms);
            }
        }
        let lo = if lo.is_finite() { lo * 0.7 } else { 0.01 };
        let mut chart = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..t_end, (lo..hi * 1.5).log_scale())?;
        styled_mesh(&mut chart)
            .y_desc("tick time [ms] (log)")
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, period_ms), (t_end, period_ms)],
                LIMIT.stroke_width(2),
            ))?
            .label(format!("sample time {period_ms:.0} ms"))
            .legend(legend_line(LIMIT, 2));
        let max_sqp = runs
            .iter()
            .flat_map(|r| &r.ticks)
            .map(|t| t.sqp_iterations)
            .max()
            .unwrap_or(1)
            .max(1);
        for (i, run) in runs.iter().enumerate() {
            if runs.len() == 1 {
                for it in 0..=max_sqp {
                    let pts: Vec<_> = run
                        .ticks
                        .iter()
                        .filter(|t| t.sqp_iterations == it && t.solve_ms > 0.0)
                        .collect();
                    if pts.is_empty() {
                        continue;
                    }
                    let color = render::series(it as usize);
                    chart
                        .draw_series(
                            pts.iter()
                                .map(|t| Circle::new((t.t_s, t.solve_ms), 3, color.filled())),
                        )?
                        .label(format!(
                            "{it} SQP iteration{}",
                            if it == 1 { "" } else { "s" }
                        ))
                        .legend(move |(x, y)| Circle::new((x + 12, y), 4, color.filled()));
                }
            } else {
                let color = render::series(i);
                chart
                    .draw_series(
                        run.ticks
                            .iter()
                            .filter(|t| t.solve_ms > 0.0)
                            .map(|t| Circle::new((t.t_s, t.solve_ms), 2, color.filled())),
                    )?
                    .label(run.label.clone())
                    .legend(move |(x, y)| Circle::new((x + 12, y), 4, color.filled()));
            }
            let fallback: Vec<_> = run.ticks.iter().filter(|t| t.not_tracking).collect();
            if !fallback.is_empty() {
                chart
                    .draw_series(fallback.iter().map(|t| {
                        Cross::new((t.t_s, t.solve_ms.max(lo)), 6, FALLBACK.stroke_width(2))
                    }))?
                    .label(format!(
                        "{}: not tracking (fallback / hover / refused)",
                        run.label
                    ))
                    .legend(|(x, y)| Cross::new((x + 12, y), 5, FALLBACK.stroke_width(2)));
            }
        }
        render::legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        for (panel, name, get) in [
            (
                &mid,
                "SQP iterations",
                (|t: &crate::run::TickSample| f64::from(t.sqp_iterations))
                    as fn(&crate::run::TickSample) -> f64,
            ),
            (&bottom, "interior-point iterations", |t| {
                f64::from(t.qp_iterations)
            }),
        ] {
            let top_v = runs
                .iter()
                .flat_map(|r| &r.ticks)
                .map(get)
                .fold(1.0, f64::max);
            let mut chart = ChartBuilder::on(panel)
                .margin(12)
                .x_label_area_size(if name.starts_with("SQP") { 30 } else { 50 })
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..t_end, 0.0..top_v * 1.1)?;
            let mut mesh = styled_mesh(&mut chart);
            mesh.y_desc(name);
            if !name.starts_with("SQP") {
                mesh.x_desc("t [s]");
            }
            mesh.draw()?;
            for (i, run) in runs.iter().enumerate() {
                let color = render::series(i);
                chart.draw_series(LineSeries::new(
                    run.ticks.iter().map(|t| (t.t_s, get(t))),
                    color.stroke_width(1),
                ))?;
            }
        }
        Ok(())
    }
}
