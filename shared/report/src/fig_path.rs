//! The flown path against the reference, with the obstacles: 3-D isometric and top view.

use crate::render::{
    self, DrawResult, FLOWN, Figure, OBSTACLE, REFERENCE, axis_desc, label, legend, legend_line,
};
use crate::run::{ObstacleTrack, Run};
use plotters::coord::Shift;
use plotters::prelude::*;

const MAX_POINTS: usize = 2000;

fn run_color(runs: &[Run], i: usize) -> RGBColor {
    if runs.len() == 1 {
        FLOWN
    } else {
        render::series(i)
    }
}

/// The obstacle's centre at the first run's closest approach, and that instant.
fn at_closest(o: &ObstacleTrack, run: &Run) -> ([f64; 3], f64) {
    let i = o.closest();
    (o.centre[i], run.path[i].t_s)
}

fn circle(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| {
            let a = k as f64 / 72.0 * std::f64::consts::TAU;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// The values the first `N` axes (x, y, z; `N` ≤ 3) must show: every run's flown and
/// reference positions, and the first run's obstacles grown by `r_safe` at its closest approach.
fn extents<const N: usize>(runs: &[Run], r_safe: f64) -> [Vec<f64>; N] {
    let mut axes: [Vec<f64>; N] = std::array::from_fn(|_| Vec::new());
    for run in runs {
        for s in &run.path {
            for (i, axis) in axes.iter_mut().enumerate() {
                axis.extend([s.p[i], s.reference[i]]);
            }
        }
    }
    let first = &runs[0];
    for o in &first.obstacles {
        let (c, _) = at_closest(o, first);
        let r = o.radius + r_safe;
        for (i, axis) in axes.iter_mut().enumerate() {
            axis.extend([c[i] - r, c[i] + r]);
        }
    }
    axes
}

/// Top view (x–y), to scale.
pub(crate) struct TopView<'a>(pub &'a [Run]);

impl Figure for TopView<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 1000)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let runs = self.0;
        let first = &runs[0];
        let r_safe = first.spec.controller.nmpc.safety_radius_m;
        let [xs, ys] = extents(runs, r_safe);
        // Equal scales on both axes: widen the narrower range to the plot area's aspect. The
        // top quarter is kept free for the legend.
        let (mut x, mut y) = (render::span(xs, 0.05), render::span(ys, 0.05));
        y.end += (y.end - y.start) * 0.3;
        let (w, h) = self.size();
        let aspect = f64::from(w - 130) / f64::from(h - 150);
        let (dx, dy) = (x.end - x.start, y.end - y.start);
        if dx / dy < aspect {
            let grow = (dy * aspect - dx) / 2.0;
            x = (x.start - grow)..(x.end + grow);
        } else {
            let grow = (dx / aspect - dy) / 2.0;
            y = (y.start - grow)..(y.end + grow);
        }
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("Path, top view — {}", title_of(runs)),
                render::title(),
            )
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(75)
            .build_cartesian_2d(x, y)?;
        render::styled_mesh(&mut chart)
            .x_desc("x [m]")
            .y_desc("y [m]")
            .draw()?;
        draw_obstacles_top(&mut chart, first, r_safe)?;
        let reference: Vec<(f64, f64)> = first
            .path_decimated(MAX_POINTS)
            .iter()
            .map(|s| (s.reference[0], s.reference[1]))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(
                reference,
                10,
                6,
                REFERENCE.stroke_width(2),
            ))?
            .label("reference")
            .legend(legend_line(REFERENCE, 2));
        for (i, run) in runs.iter().enumerate() {
            let color = run_color(runs, i);
            let pts = run.path_decimated(MAX_POINTS);
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|s| (s.p[0], s.p[1])),
                    color.stroke_width(3),
                ))?
                .label(if runs.len() == 1 {
                    "flown".to_string()
                } else {
                    run.label.clone()
                })
                .legend(legend_line(color, 3));
            if let Some(s) = pts.first() {
                chart.draw_series(std::iter::once(Circle::new(
                    (s.p[0], s.p[1]),
                    6,
                    color.filled(),
                )))?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

fn draw_obstacles_top<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    run: &Run,
    r_safe: f64,
) -> DrawResult<DB> {
    for (k, o) in run.obstacles.iter().enumerate() {
        let moving = o.centre.first() != o.centre.last();
        if moving {
            let path: Vec<(f64, f64)> = crate::run::decimate(&o.centre, MAX_POINTS)
                .iter()
                .map(|c| (c[0], c[1]))
                .collect();
            let s = chart.draw_series(DashedLineSeries::new(
                path,
                4,
                4,
                OBSTACLE.mix(0.6).stroke_width(2),
            ))?;
            if k == 0 {
                s.label("obstacle path").legend(legend_line(OBSTACLE, 2));
            }
        }
        let (c, t) = at_closest(o, run);
        let body = chart.draw_series(std::iter::once(Polygon::new(
            circle((c[0], c[1]), o.radius),
            OBSTACLE.mix(0.6).filled(),
        )))?;
        if k == 0 {
            body.label("obstacle (at closest approach)")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 24, y + 6)], OBSTACLE.mix(0.6).filled())
                });
        }
        let safety = chart.draw_series(DashedLineSeries::new(
            circle((c[0], c[1]), o.radius + r_safe),
            6,
            4,
            OBSTACLE.stroke_width(2),
        ))?;
        if k == 0 {
            safety
                .label(format!("safety circle r_i + r_safe (r_safe {r_safe:.2} m)"))
                .legend(legend_line(OBSTACLE, 2));
        }
        chart.draw_series(std::iter::once(Text::new(
            format!("#{} t={t:.1}s", o.id),
            (c[0] + o.radius + r_safe, c[1] + o.radius + r_safe),
            label(),
        )))?;
    }
    Ok(())
}

/// 3-D isometric view, z up.
pub(crate) struct Isometric<'a>(pub &'a [Run]);

impl Figure for Isometric<'_> {
    fn size(&self) -> (u32, u32) {
        (1300, 1000)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let runs = self.0;
        let first = &runs[0];
        let r_safe = first.spec.controller.nmpc.safety_radius_m;
        let [x, y, z] = extents(runs, r_safe).map(|v| render::span(v, 0.05));
        let root = root.titled(
            &format!("Path in 3-D (isometric, z up) — {}", title_of(runs)),
            render::title(),
        )?;
        let mut chart = ChartBuilder::on(&root)
            .margin(30)
            // plotters' vertical axis is its second: pass (x, z, y).
            .build_cartesian_3d(x.clone(), z.clone(), y.clone())?;
        chart.with_projection(|mut p| {
            p.pitch = 0.45;
            p.yaw = 0.75;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .label_style(label())
            .light_grid_style(BLACK.mix(0.08))
            .max_light_lines(4)
            .draw()?;
        let lbl = axis_desc();
        chart.draw_series([
            Text::new("x [m]", (x.end, z.start, y.start), lbl.clone()),
            Text::new("y [m]", (x.start, z.start, y.end), lbl.clone()),
            Text::new("z [m]", (x.start, z.end, y.start), lbl),
        ])?;
        for (k, o) in first.obstacles.iter().enumerate() {
            let (c, _) = at_closest(o, first);
            for (ri, r) in [o.radius, o.radius + r_safe].into_iter().enumerate() {
                let style = if ri == 0 {
                    OBSTACLE.stroke_width(2)
                } else {
                    OBSTACLE.mix(0.45).stroke_width(1)
                };
                for plane in 0..3 {
                    let ring = (0..=48).map(|j| {
                        let a = j as f64 / 48.0 * std::f64::consts::TAU;
                        let (u, v) = (r * a.cos(), r * a.sin());
                        let p = match plane {
                            0 => [c[0] + u, c[1] + v, c[2]],
                            1 => [c[0] + u, c[1], c[2] + v],
                            _ => [c[0], c[1] + u, c[2] + v],
                        };
                        (p[0], p[2], p[1])
                    });
                    let s = chart.draw_series(LineSeries::new(ring, style))?;
                    if k == 0 && plane == 0 {
                        if ri == 0 {
                            s.label("obstacle (at closest approach)")
                                .legend(legend_line(OBSTACLE, 2));
                        } else {
                            s.label("safety sphere r_i + r_safe")
                                .legend(legend_line(OBSTACLE.mix(0.45), 1));
                        }
                    }
                }
            }
            if o.centre.first() != o.centre.last() {
                let path = crate::run::decimate(&o.centre, MAX_POINTS);
                chart.draw_series(LineSeries::new(
                    path.iter().map(|c| (c[0], c[2], c[1])),
                    OBSTACLE.mix(0.5).stroke_width(1),
                ))?;
            }
        }
        let reference = first.path_decimated(MAX_POINTS);
        chart
            .draw_series(LineSeries::new(
                reference
                    .iter()
                    .map(|s| (s.reference[0], s.reference[2], s.reference[1])),
                REFERENCE.mix(0.7).stroke_width(2),
            ))?
            .label("reference")
            .legend(legend_line(REFERENCE, 2));
        for (i, run) in runs.iter().enumerate() {
            let color = run_color(runs, i);
            chart
                .draw_series(LineSeries::new(
                    run.path_decimated(MAX_POINTS)
                        .iter()
                        .map(|s| (s.p[0], s.p[2], s.p[1])),
                    color.stroke_width(3),
                ))?
                .label(if runs.len() == 1 {
                    "flown".to_string()
                } else {
                    run.label.clone()
                })
                .legend(legend_line(color, 3));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)
    }
}

/// The figure title's run part.
pub(crate) fn title_of(runs: &[Run]) -> String {
    if runs.len() == 1 {
        format!("{} ({})", runs[0].spec.name, runs[0].label)
    } else {
        format!("{} runs compared", runs.len())
    }
}
