//! Figures of a [`Reproduction`] as PNG images (plotters, bitmap backend, the bundled DejaVu
//! Sans font: no system font or fontconfig needed). Each function returns the PNG's bytes;
//! the caller writes them. Axes carry units, every chart a title and a legend.

use super::{ExperimentResult, Reproduction};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The font used in every figure (DejaVu Sans, see `assets/fonts/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

type PlotResult<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;

fn register_font() -> PlotResult<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err("the bundled font could not be loaded".into())
    }
}

/// A fixed colour per planner, the same in every figure.
pub fn planner_color(planner: &str) -> RGBColor {
    match planner {
        "improved-apf" => RGBColor(31, 119, 180),
        "cartesian-apf" => RGBColor(255, 127, 14),
        "sampling-apf" => RGBColor(44, 160, 44),
        "numerical-apf" => RGBColor(214, 39, 40),
        "genetic" => RGBColor(148, 103, 189),
        "rrt-connect" => RGBColor(140, 86, 75),
        _ => RGBColor(127, 127, 127),
    }
}

const OURS: RGBColor = RGBColor(31, 119, 180);
const PAPER: RGBColor = RGBColor(160, 160, 160);
const THIRD: RGBColor = RGBColor(255, 127, 14);

/// Render into an RGB buffer with `draw`, then encode it as PNG.
fn render(
    (w, h): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> PlotResult<()>,
) -> crate::Result<Vec<u8>> {
    let run = || -> PlotResult<Vec<u8>> {
        register_font()?;
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE)?;
            draw(&root)?;
            root.present()?;
        }
        let mut png_bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut png_bytes, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header()?;
            wr.write_image_data(&buf)?;
        }
        Ok(png_bytes)
    };
    run().map_err(|e| crate::Error::Plot(e.to_string()))
}

/// One series of a grouped bar chart: a label, a colour, a value per group (None: no bar).
struct Bars<'a> {
    label: &'a str,
    color: RGBColor,
    values: Vec<Option<f64>>,
}

/// A grouped bar chart on `area`; log scale when `log` (non-positive values are left out):
/// the bars are then drawn in log10 units, with the axis labelled in the values themselves.
/// `value_label` writes the value above each bar (linear scale only).
fn grouped_bars(
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    y_desc: &str,
    groups: &[String],
    series: &[Bars],
    log: bool,
    value_label: fn(f64) -> String,
) -> PlotResult<()> {
    let n = groups.len().max(1);
    let shown = |v: f64| v.is_finite() && (!log || v > 0.0);
    let to_axis = |v: f64| if log { v.log10() } else { v };
    let vals: Vec<f64> = series
        .iter()
        .flat_map(|s| s.values.iter().flatten().copied())
        .filter(|v| shown(*v))
        .map(to_axis)
        .collect();
    let vmax = vals.iter().copied().fold(f64::MIN, f64::max);
    let vmin = vals.iter().copied().fold(f64::MAX, f64::min);
    // room above the bars for the legend: one decade (log) or 40% (linear)
    let (lo, hi) = if vals.is_empty() {
        (0.0, 1.0)
    } else if log {
        (vmin.floor() - 0.3, vmax.ceil() + 1.0)
    } else {
        (0.0, vmax.max(1e-12) * 1.4)
    };
    let names = groups.to_vec();
    let fmt_x = move |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            names[i as usize].clone()
        } else {
            String::new()
        }
    };
    let fmt_y = move |y: &f64| {
        if log {
            format!("{:.0e}", 10f64.powf(*y))
        } else {
            format!("{y:.1}")
        }
    };
    let width = 0.8 / series.len().max(1) as f64;
    let bar_x = |g: usize, k: usize| {
        let x0 = g as f64 - 0.4 + k as f64 * width;
        (x0 + 0.1 * width, x0 + 0.9 * width)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), lo..hi)?;
    let mut mesh = chart.configure_mesh();
    mesh.disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&fmt_x)
        .y_label_formatter(&fmt_y)
        .y_desc(y_desc)
        .label_style((FAMILY, 14));
    if log {
        // one label per decade
        mesh.y_labels((hi - lo).ceil() as usize + 1);
    }
    mesh.draw()?;
    for (k, s) in series.iter().enumerate() {
        let c = s.color;
        let bars = s.values.iter().enumerate().filter_map(|(g, v)| {
            let v = v.filter(|v| shown(*v))?;
            let (a, b) = bar_x(g, k);
            Some(Rectangle::new([(a, lo), (b, to_axis(v))], c.filled()))
        });
        chart
            .draw_series(bars)?
            .label(s.label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled()));
        if !log {
            let style = TextStyle::from((FAMILY, 13)).pos(Pos::new(HPos::Center, VPos::Bottom));
            chart.draw_series(s.values.iter().enumerate().filter_map(|(g, v)| {
                let v = v.filter(|v| shown(*v))?;
                let (a, b) = bar_x(g, k);
                Some(Text::new(value_label(v), ((a + b) / 2.0, v), style.clone()))
            }))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 14))
        .draw()?;
    Ok(())
}

/// Median plan time of every planner, ours beside the paper's MATLAB times (log scale).
pub fn times_png(r: &Reproduction) -> crate::Result<Vec<u8>> {
    let n = r.experiments.len().max(1) as u32;
    render((700 * n, 520), |root| {
        let root = root.titled(
            "Plan time per planner: ours (median) and the paper's (MATLAB)",
            (FAMILY, 22),
        )?;
        let areas = root.split_evenly((1, n as usize));
        for (e, area) in r.experiments.iter().zip(&areas) {
            let groups: Vec<String> = e.planners.iter().map(|p| p.planner.clone()).collect();
            let ours = e.planners.iter().map(|p| Some(p.plan_time.p50)).collect();
            let paper = e
                .planners
                .iter()
                .map(|p| e.paper().time_s(&p.planner))
                .collect();
            grouped_bars(
                area,
                &format!("{} ({})", e.experiment.as_str(), e.paper().times_table),
                "plan time (s, log scale)",
                &groups,
                &[
                    Bars {
                        label: "ours (median)",
                        color: OURS,
                        values: ours,
                    },
                    Bars {
                        label: "paper (MATLAB)",
                        color: PAPER,
                        values: paper,
                    },
                ],
                true,
                |v| format!("{v:.3e}"),
            )?;
        }
        Ok(())
    })
}

/// Each baseline's time and evaluation count over the improved APF's (log scale): the
/// paper's speed claim is that the first follows the second.
pub fn ratios_png(r: &Reproduction) -> crate::Result<Vec<u8>> {
    let n = r.experiments.len().max(1) as u32;
    render((700 * n, 520), |root| {
        let root = root.titled(
            "Baselines over the improved APF: plan time and field evaluations (GA, RRT: validity checks)",
            (FAMILY, 22),
        )?;
        let areas = root.split_evenly((1, n as usize));
        for (e, area) in r.experiments.iter().zip(&areas) {
            let groups: Vec<String> = e.ratios.iter().map(|x| x.planner.clone()).collect();
            grouped_bars(
                area,
                &format!("{}: ratio to improved-apf", e.experiment.as_str()),
                "ratio (log scale)",
                &groups,
                &[
                    Bars {
                        label: "plan time ratio (ours)",
                        color: OURS,
                        values: e.ratios.iter().map(|x| Some(x.time_ratio)).collect(),
                    },
                    Bars {
                        label: "field-evaluation ratio (ours)",
                        color: THIRD,
                        values: e.ratios.iter().map(|x| Some(x.evaluation_ratio)).collect(),
                    },
                    Bars {
                        label: "plan time ratio (paper)",
                        color: PAPER,
                        values: e.ratios.iter().map(|x| x.paper_time_ratio).collect(),
                    },
                ],
                true,
                |v| format!("{v:.3e}"),
            )?;
        }
        Ok(())
    })
}

/// Tables 3 and 6 as bars: joint angle increment and path length, ours and the paper's.
pub fn metrics_png(r: &Reproduction) -> crate::Result<Vec<u8>> {
    let n = r.experiments.len().max(1) as u32;
    render((700 * n, 900), |root| {
        let root = root.titled(
            "Joint angle increment and tool path length: ours and the paper's",
            (FAMILY, 22),
        )?;
        let areas = root.split_evenly((2, n as usize));
        for (c, e) in r.experiments.iter().enumerate() {
            let groups: Vec<String> = e.planners.iter().map(|p| p.planner.clone()).collect();
            let paper = e.paper();
            grouped_bars(
                &areas[c],
                &format!(
                    "{}: joint angle increment ({})",
                    e.experiment.as_str(),
                    paper.metrics_table
                ),
                "total joint travel (rad)",
                &groups,
                &[
                    Bars {
                        label: "ours",
                        color: OURS,
                        values: e
                            .planners
                            .iter()
                            .map(|p| Some(p.metrics.joint_increment_rad))
                            .collect(),
                    },
                    Bars {
                        label: "paper",
                        color: PAPER,
                        values: e
                            .planners
                            .iter()
                            .map(|p| paper.metrics(&p.planner).map(|m| m.joint_increment_rad))
                            .collect(),
                    },
                ],
                false,
                |v| format!("{v:.2}"),
            )?;
            grouped_bars(
                &areas[n as usize + c],
                &format!(
                    "{}: tool path length ({})",
                    e.experiment.as_str(),
                    paper.metrics_table
                ),
                "tool path length (mm)",
                &groups,
                &[
                    Bars {
                        label: "ours",
                        color: OURS,
                        values: e
                            .planners
                            .iter()
                            .map(|p| Some(p.metrics.ee_path_length_m * 1e3))
                            .collect(),
                    },
                    Bars {
                        label: "paper",
                        color: PAPER,
                        values: e
                            .planners
                            .iter()
                            .map(|p| paper.metrics(&p.planner).map(|m| m.path_length_mm))
                            .collect(),
                    },
                ],
                false,
                |v| format!("{v:.0}"),
            )?;
        }
        Ok(())
    })
}

/// A circle of radius `r` around `(cx, cy)` as a closed polyline, in data coordinates.
fn circle(cx: f64, cy: f64, r: f64) -> Vec<(f64, f64)> {
    (0..=64)
        .map(|k| {
            let a = k as f64 / 64.0 * std::f64::consts::TAU;
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

/// The tool paths of every planner over the obstacle, seen from above (x-y) and from the
/// side (x-z), in mm, with the planning spheres and the true obstacle's outline.
pub fn paths_png(e: &ExperimentResult) -> crate::Result<Vec<u8>> {
    render((1300, 680), |root| {
        let root = root.titled(
            &format!(
                "{}: tool paths of every planner (mm), envelope spheres dashed, obstacle grey",
                e.experiment.as_str()
            ),
            (FAMILY, 22),
        )?;
        let areas = root.split_evenly((1, 2));
        for (view, area) in [(1usize, &areas[0]), (2usize, &areas[1])] {
            // axis 0 = x, and y (top view) or z (side view)
            let pick = |p: &[f64; 3]| (p[0] * 1e3, p[view] * 1e3);
            let mut xs = Vec::new();
            let mut ys = Vec::new();
            for p in e.planners.iter().flat_map(|p| p.tool_path.iter()) {
                let (a, b) = pick(p);
                xs.push(a);
                ys.push(b);
            }
            for o in &e.obstacles {
                for c in [o.aabb_min, o.aabb_max] {
                    let (a, b) = pick(&c);
                    xs.push(a);
                    ys.push(b);
                }
            }
            if xs.is_empty() {
                xs.push(0.0);
                ys.push(0.0);
            }
            let (x0, x1) = (
                xs.iter().copied().fold(f64::MAX, f64::min),
                xs.iter().copied().fold(f64::MIN, f64::max),
            );
            let (y0, y1) = (
                ys.iter().copied().fold(f64::MAX, f64::min),
                ys.iter().copied().fold(f64::MIN, f64::max),
            );
            // the same span on both axes (the panels are about square): true shapes
            let span = ((x1 - x0).max(y1 - y0) * 1.15).max(100.0);
            let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            let mut chart = ChartBuilder::on(area)
                .caption(
                    if view == 1 {
                        "top view (x-y)"
                    } else {
                        "side view (x-z)"
                    },
                    (FAMILY, 18),
                )
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(
                    (cx - span / 2.0)..(cx + span / 2.0),
                    (cy - span / 2.0)..(cy + span / 2.0),
                )?;
            chart
                .configure_mesh()
                .x_desc("x (mm)")
                .y_desc(if view == 1 { "y (mm)" } else { "z (mm)" })
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style((FAMILY, 14))
                .draw()?;
            let legend_at = emptiest_corner(
                xs.iter().copied().zip(ys.iter().copied()),
                (cx - span / 2.0, cy - span / 2.0),
                span,
            );
            let grey = RGBColor(120, 120, 120);
            for o in &e.obstacles {
                let (a0, b0) = pick(&o.aabb_min);
                let (a1, b1) = pick(&o.aabb_max);
                if o.kind == "ball" {
                    chart.draw_series(std::iter::once(Polygon::new(
                        circle((a0 + a1) / 2.0, (b0 + b1) / 2.0, (a1 - a0) / 2.0),
                        grey.mix(0.35).filled(),
                    )))?;
                } else {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(a0, b0), (a1, b1)],
                        grey.mix(0.35).filled(),
                    )))?;
                }
            }
            for s in &e.envelope {
                let c = [s.center.x, s.center.y, s.center.z];
                let (a, b) = pick(&c);
                chart.draw_series(DashedLineSeries::new(
                    circle(a, b, s.radius * 1e3),
                    4,
                    3,
                    grey.stroke_width(1),
                ))?;
            }
            for p in &e.planners {
                if p.tool_path.len() < 2 {
                    continue;
                }
                let c = planner_color(&p.planner);
                chart
                    .draw_series(LineSeries::new(
                        p.tool_path.iter().map(pick),
                        c.stroke_width(2),
                    ))?
                    .label(format!("{} ({})", p.planner, p.status))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                    });
            }
            let (s, g) = (pick(&e.start_tool_m), pick(&e.goal_tool_m));
            chart
                .draw_series(std::iter::once(Circle::new(s, 6, BLACK.filled())))?
                .label("start")
                .legend(|(x, y)| Circle::new((x + 8, y), 5, BLACK.filled()));
            chart
                .draw_series(std::iter::once(TriangleMarker::new(g, 8, BLACK.filled())))?
                .label("goal")
                .legend(|(x, y)| TriangleMarker::new((x + 8, y), 6, BLACK.filled()));
            chart
                .configure_series_labels()
                .position(legend_at)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FAMILY, 13))
                .draw()?;
        }
        Ok(())
    })
}

/// The corner of a square plot (`origin`, `span`) with the fewest of `points` under where a
/// legend would go (a box of 45% x 35% of the span).
fn emptiest_corner(
    points: impl Iterator<Item = (f64, f64)> + Clone,
    origin: (f64, f64),
    span: f64,
) -> SeriesLabelPosition {
    let (w, h) = (0.45 * span, 0.35 * span);
    let corners = [
        (
            SeriesLabelPosition::UpperRight,
            (origin.0 + span - w, origin.1 + span - h),
        ),
        (
            SeriesLabelPosition::LowerRight,
            (origin.0 + span - w, origin.1),
        ),
        (
            SeriesLabelPosition::UpperLeft,
            (origin.0, origin.1 + span - h),
        ),
        (SeriesLabelPosition::LowerLeft, (origin.0, origin.1)),
    ];
    let count = |(x0, y0): (f64, f64)| {
        points
            .clone()
            .filter(|&(x, y)| x >= x0 && x <= x0 + w && y >= y0 && y <= y0 + h)
            .count()
    };
    corners
        .into_iter()
        .min_by_key(|(_, c)| count(*c))
        .map_or(SeriesLabelPosition::UpperRight, |(p, _)| p)
}

/// The improved APF's field along its iterations: potentials, force norms, the nearest
/// distance and the step size, with the iterations where the virtual obstacle was on shaded.
/// `None` when there are no diagnostics.
pub fn field_png(e: &ExperimentResult) -> crate::Result<Option<Vec<u8>>> {
    let Some(d) = e
        .planner("improved-apf")
        .and_then(|p| p.diagnostics.as_ref())
        .filter(|d| !d.is_empty())
    else {
        return Ok(None);
    };
    let png = render((1100, 1000), |root| {
        let root = root.titled(
            &format!(
                "{}: improved APF per iteration (shaded: virtual obstacle on)",
                e.experiment.as_str()
            ),
            (FAMILY, 22),
        )?;
        let areas = root.split_evenly((4, 1));
        let n = d.len() as f64;
        type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);
        let it = |f: &dyn Fn(&crate::planner::IterationDiag) -> Option<f64>| -> Vec<(f64, f64)> {
            d.iter()
                .filter_map(|x| {
                    f(x).filter(|v| v.is_finite())
                        .map(|v| (x.iteration as f64, v))
                })
                .collect()
        };
        let panels: [(&str, &str, Vec<Series>); 4] = [
            (
                "potentials (log10; U_rep left out where it is 0)",
                "log10 potential",
                vec![
                    (
                        "log10 U_att",
                        OURS,
                        it(&|x| (x.u_att > 0.0).then(|| x.u_att.log10())),
                    ),
                    (
                        "log10 U_rep",
                        THIRD,
                        it(&|x| (x.u_rep > 0.0).then(|| x.u_rep.log10())),
                    ),
                ],
            ),
            (
                "force norms (after the clamps)",
                "|F| (field units)",
                vec![
                    ("|F_att|", OURS, it(&|x| Some(x.f_att))),
                    ("|F_rep|", THIRD, it(&|x| Some(x.f_rep))),
                    ("|F_vir|", RGBColor(44, 160, 44), it(&|x| Some(x.f_vir))),
                ],
            ),
            (
                "nearest arm point to envelope sphere",
                "distance (mm)",
                vec![(
                    "nearest distance",
                    OURS,
                    it(&|x| x.nearest_distance.map(|v| v * 1e3)),
                )],
            ),
            (
                "step size (dimensionless) and joint-space distance to the goal (rad)",
                "lambda; rad",
                vec![
                    ("lambda (Eq. 12)", OURS, it(&|x| Some(x.lambda))),
                    ("|q - q_goal|", THIRD, it(&|x| Some(x.goal_distance))),
                ],
            ),
        ];
        for ((title, y_desc, series), area) in panels.iter().zip(&areas) {
            let vals = series.iter().flat_map(|s| s.2.iter().map(|p| p.1));
            let (lo, hi) = vals.fold((0.0f64, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
            let lo = if lo < 0.0 && hi > lo {
                lo - 0.08 * (hi - lo)
            } else {
                lo
            };
            let hi = if hi > lo {
                hi + 0.08 * (hi - lo)
            } else {
                lo + 1.0
            };
            let mut chart = ChartBuilder::on(area)
                .caption(*title, (FAMILY, 17))
                .margin(8)
                .x_label_area_size(35)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..n.max(1.0), lo..hi)?;
            chart
                .configure_mesh()
                .x_desc("iteration")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_desc(*y_desc)
                .label_style((FAMILY, 13))
                .draw()?;
            chart.draw_series(d.iter().filter(|x| x.virtual_on).map(|x| {
                let i = x.iteration as f64;
                Rectangle::new(
                    [(i, lo), (i + 1.0, hi)],
                    RGBColor(255, 200, 80).mix(0.35).filled(),
                )
            }))?;
            for (label, c, pts) in series {
                let c = *c;
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
                    .label(*label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FAMILY, 13))
                .draw()?;
        }
        Ok(())
    })?;
    Ok(Some(png))
}

/// Joint angles against step for the improved APF and the genetic algorithm (the paper's
/// Figs. 11-12 for the sphere, 14-15 for the beam). `None` when neither produced a path.
pub fn joints_png(e: &ExperimentResult) -> crate::Result<Option<Vec<u8>>> {
    let shown: Vec<_> = ["improved-apf", "genetic"]
        .iter()
        .filter_map(|n| e.planner(n))
        .filter(|p| p.path.len() >= 2)
        .collect();
    if shown.is_empty() {
        return Ok(None);
    }
    const JOINT_COLORS: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    let png = render((650 * shown.len() as u32, 560), |root| {
        let root = root.titled(
            &format!("{}: joint angles along the path", e.experiment.as_str()),
            (FAMILY, 22),
        )?;
        let areas = root.split_evenly((1, shown.len()));
        for (p, area) in shown.iter().zip(&areas) {
            let (lo, hi) = p
                .path
                .iter()
                .flat_map(|q| q.iter().copied())
                .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
            let pad = 0.1 * (hi - lo).max(0.1);
            let steps = (p.path.len() - 1) as f64;
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{} ({}, {} waypoints)", p.planner, p.status, p.path.len()),
                    (FAMILY, 18),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..steps.max(1.0), (lo - pad)..(hi + pad * 4.0))?;
            chart
                .configure_mesh()
                .x_desc("step (waypoint index)")
                .y_desc("joint angle (rad)")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .label_style((FAMILY, 14))
                .draw()?;
            for (j, c) in JOINT_COLORS.iter().enumerate() {
                let c = *c;
                chart
                    .draw_series(LineSeries::new(
                        p.path.iter().enumerate().map(|(k, q)| (k as f64, q[j])),
                        c.stroke_width(2),
                    ))?
                    .label(format!("joint {}", j + 1))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FAMILY, 13))
                .draw()?;
        }
        Ok(())
    })?;
    Ok(Some(png))
}
