//! The commands against their bounds and rate limits.

use crate::render::{self, DrawResult, FALLBACK, Figure, LIMIT, legend_line, styled_mesh};
use crate::run::Run;
use plotters::coord::Shift;
use plotters::prelude::*;

const NAMES: [(&str, &str); 4] = [
    ("u_l (forward)", "m/s"),
    ("u_m (lateral)", "m/s"),
    ("u_n (vertical)", "m/s"),
    ("u_ω (yaw rate)", "rad/s"),
];

/// Commands and their per-sample changes.
pub(crate) struct Commands<'a>(pub &'a [Run]);

impl Figure for Commands<'_> {
    fn size(&self) -> (u32, u32) {
        (1600, 1300)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let runs = self.0;
        let nmpc = &runs[0].spec.controller.nmpc;
        let root = root.titled(
            &format!(
                "Commands against bounds and rate limits — {}",
                crate::fig_path::title_of(runs)
            ),
            render::title(),
        )?;
        let panels = root.split_evenly((4, 2));
        let t_end = runs
            .iter()
            .filter_map(|r| r.ticks.last())
            .map(|s| s.t_s)
            .fold(0.0, f64::max)
            .max(1e-3);
        for c in 0..4 {
            let (name, unit) = NAMES[c];
            for rate in [false, true] {
                let area = &panels[c * 2 + usize::from(rate)];
                let limit = if rate {
                    nmpc.input_rate_max[c]
                } else {
                    nmpc.input_max[c]
                };
                let per_run: Vec<Vec<(f64, f64, bool)>> = runs
                    .iter()
                    .map(|r| {
                        let mut out = Vec::with_capacity(r.ticks.len());
                        let mut prev: Option<f64> = None;
                        for t in &r.ticks {
                            let Some(u) = t.command else { continue };
                            let v = if rate {
                                u[c] - prev.unwrap_or(u[c])
                            } else {
                                u[c]
                            };
                            prev = Some(u[c]);
                            out.push((t.t_s, v, t.not_tracking));
                        }
                        out
                    })
                    .collect();
                let y = render::span(
                    per_run.iter().flatten().map(|p| p.1).chain([limit, -limit]),
                    0.08,
                );
                let caption = if rate {
                    format!("Δ{name} per sample")
                } else {
                    name.to_string()
                };
                let mut chart = ChartBuilder::on(area)
                    .caption(caption, render::panel_title())
                    .margin(10)
                    .x_label_area_size(if c == 3 { 45 } else { 25 })
                    .y_label_area_size(70)
                    .build_cartesian_2d(0.0..t_end, y)?;
                let mut mesh = styled_mesh(&mut chart);
                mesh.y_desc(if rate {
                    format!("[{unit} per sample]")
                } else {
                    format!("[{unit}]")
                });
                if c == 3 {
                    mesh.x_desc("t [s]");
                }
                mesh.draw()?;
                for sign in [1.0, -1.0] {
                    let s = chart.draw_series(DashedLineSeries::new(
                        [(0.0, sign * limit), (t_end, sign * limit)],
                        8,
                        5,
                        LIMIT.stroke_width(2),
                    ))?;
                    if sign > 0.0 {
                        s.label(if rate {
                            format!("rate limit ±{limit}")
                        } else {
                            format!("bound ±{limit}")
                        })
                        .legend(legend_line(LIMIT, 2));
                    }
                }
                for (i, (run, pts)) in runs.iter().zip(&per_run).enumerate() {
                    let color = render::series(i);
                    chart
                        // Width 1: wider polylines grow miter spikes at the zig-zags of Δu.
                        .draw_series(LineSeries::new(
                            pts.iter().map(|p| (p.0, p.1)),
                            color.stroke_width(1),
                        ))?
                        .label(if runs.len() == 1 {
                            "command".to_string()
                        } else {
                            run.label.clone()
                        })
                        .legend(legend_line(color, 2));
                    let marks: Vec<_> = pts.iter().filter(|p| p.2).collect();
                    if !marks.is_empty() {
                        chart
                            .draw_series(
                                marks
                                    .iter()
                                    .map(|p| Cross::new((p.0, p.1), 5, FALLBACK.stroke_width(2))),
                            )?
                            .label("not tracking (fallback / hover)")
                            .legend(|(x, y)| Cross::new((x + 12, y), 5, FALLBACK.stroke_width(2)));
                    }
                }
                if c == 0 {
                    render::legend(&mut chart, SeriesLabelPosition::UpperRight)?;
                }
            }
        }
        Ok(())
    }
}
