//! The learning curves: test achievement with a band over tests, the
//! disturbance level, the training loss and every trajectory's weight.
//!
//! The four plots share one legend, drawn above them ([`legend_ui`]), so that
//! no legend box covers a curve. Colours and line styles come from the
//! core's `tawdi::palette`, the same as in the command line's SVG reports.
//! Hovering a curve shows its method and value; the focused method (the
//! one the scene shows) is drawn last, on top, and thicker.

use eframe::egui::{self, Color32, Stroke, vec2};
use egui_plot::{Bar, BarChart, FilledArea, HLine, HoverPosition, Line, LineStyle, Plot, PlotPoints, Points};
use tawdi::Method;
use tawdi::alg1::Session;
use tawdi::palette::Dash;

use crate::tasks::source_color;

pub fn method_color(method: Method) -> Color32 {
    let [r, g, b] = tawdi::palette::of(method).rgb;
    Color32::from_rgb(r, g, b)
}

pub fn line_style(method: Method) -> LineStyle {
    match tawdi::palette::of(method).dash {
        Dash::Solid => LineStyle::Solid,
        Dash::Dashed => LineStyle::Dashed { length: 8.0 },
        Dash::Dotted => LineStyle::Dotted { spacing: 5.0 },
    }
}

/// The sessions in drawing order: the focused one last, on top.
fn drawing_order(sessions: &[Session], focus: usize) -> impl Iterator<Item = (&Session, bool)> {
    let others = sessions.iter().enumerate().filter(move |(i, _)| *i != focus).map(|(_, s)| (s, false));
    others.chain(sessions.get(focus).map(|s| (s, true)))
}

/// The hover text: the curve's name and the value under the pointer.
fn hover_label(x_name: &'static str, y_name: &'static str) -> impl Fn(&HoverPosition<'_>) -> Option<String> {
    move |pos| match pos {
        HoverPosition::NearDataPoint { plot_name, position, .. } if !plot_name.is_empty() => {
            Some(format!("{plot_name}\n{x_name} = {:.2}\n{y_name} = {:.4}", position.x, position.y))
        }
        _ => None,
    }
}

/// A shaded band under a curve: from `lo` to `hi` at each `x`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Band {
    pub xs: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// One method's curve over iterations, with an optional band, as drawn by
/// [`achievement_plot`] and [`trace_plot`]: a live session's
/// ([`session_achievement_curves`]) and a loaded `results.json`'s
/// (`crate::results_view`) are drawn by the same code.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    pub method: Method,
    /// `[k, y]` per iteration.
    pub points: Vec<[f64; 2]>,
    pub band: Option<Band>,
}

/// A horizontal reference line (a demonstrator's level), coloured like the
/// demonstrator in the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// The demonstrator's name (`optimal`, `sub_optimal`).
    pub name: String,
    pub level: f64,
}

/// The curves in drawing order: the focused method's last, on top.
fn curves_in_order(curves: &[Curve], focus: Option<Method>) -> impl Iterator<Item = (&Curve, bool)> {
    let others = curves.iter().filter(move |c| Some(c.method) != focus).map(|c| (c, false));
    others.chain(curves.iter().filter(move |c| Some(c.method) == focus).map(|c| (c, true)))
}

/// The curves, their bands and the reference lines into one plot.
fn draw_curves(plot_ui: &mut egui_plot::PlotUi<'_>, curves: &[Curve], focus: Option<Method>, markers: bool) {
    for (c, focused) in curves_in_order(curves, focus) {
        let m = c.method;
        let color = method_color(m);
        if let Some(band) = c.band.as_ref().filter(|b| b.xs.len() > 1) {
            let fill = color.gamma_multiply(if focused { 0.25 } else { 0.1 });
            plot_ui.add(FilledArea::new(m.name(), &band.xs, &band.lo, &band.hi).fill_color(fill).allow_hover(false));
        }
        plot_ui.line(
            Line::new(m.name(), PlotPoints::from(c.points.clone()))
                .color(color)
                .style(line_style(m))
                .width(if focused { 3.0 } else { 2.0 }),
        );
        if markers {
            plot_ui.points(Points::new(m.name(), PlotPoints::from(c.points.clone())).color(color).radius(3.0));
        }
    }
}

/// Test achievement per iteration: each curve with its band, and the
/// demonstrators' levels as dashed reference lines.
pub fn achievement_plot(
    ui: &mut egui::Ui,
    id: &str,
    curves: &[Curve],
    focus: Option<Method>,
    references: &[Reference],
    height: f32,
) {
    Plot::new(id)
        .height(height)
        .x_axis_label("iteration k")
        .y_axis_label("test achievement R")
        .label_formatter(hover_label("k", "R"))
        .allow_scroll(false)
        .show(ui, |plot_ui| {
            for r in references {
                plot_ui.hline(
                    HLine::new(format!("{} demonstrator", r.name), r.level)
                        .color(source_color(&r.name))
                        .style(LineStyle::Dashed { length: 4.0 })
                        .width(1.5),
                );
            }
            draw_curves(plot_ui, curves, focus, true);
        });
}

/// A per-iteration level (tr Σ_k) for each curve, with its band if any.
pub fn trace_plot(ui: &mut egui::Ui, id: &str, curves: &[Curve], focus: Option<Method>, height: f32) {
    Plot::new(id)
        .height(height)
        .x_axis_label("iteration k")
        .y_axis_label("tr Σ_k")
        .label_formatter(hover_label("k", "tr Σ"))
        .allow_scroll(false)
        .show(ui, |plot_ui| draw_curves(plot_ui, curves, focus, false));
}

/// A share (0 to 1) per iteration, one curve per method.
pub fn share_plot(ui: &mut egui::Ui, id: &str, curves: &[Curve], height: f32) {
    Plot::new(id)
        .height(height)
        .x_axis_label("iteration k")
        .y_axis_label("share")
        .label_formatter(hover_label("k", "share"))
        .allow_scroll(false)
        .show(ui, |plot_ui| draw_curves(plot_ui, curves, None, false));
}

/// One legend for all the plots: a sample of each method's line and its
/// name (the focused one in bold), wrapped over as many rows as it needs.
pub fn legend_ui(ui: &mut egui::Ui, methods: &[Method], focus: Option<Method>) {
    ui.horizontal_wrapped(|ui| {
        ui.spacing_mut().item_spacing.x = 10.0;
        for &m in methods {
            let focused = Some(m) == focus;
            ui.horizontal(|ui| {
                ui.spacing_mut().item_spacing.x = 3.0;
                let (rect, _) = ui.allocate_exact_size(vec2(26.0, 12.0), egui::Sense::hover());
                let y = rect.center().y;
                let stroke = Stroke::new(if focused { 3.0 } else { 2.0 }, method_color(m));
                let (a, b) = (egui::pos2(rect.left(), y), egui::pos2(rect.right(), y));
                match tawdi::palette::of(m).dash {
                    Dash::Solid => {
                        ui.painter().line_segment([a, b], stroke);
                    }
                    Dash::Dashed => {
                        ui.painter().extend(egui::Shape::dashed_line(&[a, b], stroke, 7.0, 3.0));
                    }
                    Dash::Dotted => {
                        ui.painter().extend(egui::Shape::dotted_line(&[a, b], stroke.color, 5.0, 1.2));
                    }
                }
                let text = egui::RichText::new(m.name()).small().color(method_color(m));
                ui.label(if focused { text.strong() } else { text }).on_hover_text(m.summary());
            });
        }
    });
}

/// The methods of the live sessions, in their order, and the focused one.
pub fn session_methods(sessions: &[Session], focus: usize) -> (Vec<Method>, Option<Method>) {
    let methods = sessions.iter().map(|s| s.learner().method()).collect();
    (methods, sessions.get(focus).map(|s| s.learner().method()))
}

/// Each live session's test achievement per iteration: the mean over
/// tests, and a band from the worst to the best test.
pub fn session_achievement_curves(sessions: &[Session]) -> Vec<Curve> {
    let mut curves = Vec::new();
    for s in sessions {
        let mut band = Band::default();
        let mut points = Vec::new();
        for rec in s.learner().history() {
            let r = &rec.test_achievements;
            if r.is_empty() {
                continue;
            }
            let k = rec.iteration as f64;
            band.xs.push(k);
            band.lo.push(r.iter().copied().fold(f64::INFINITY, f64::min));
            band.hi.push(r.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            points.push([k, r.iter().sum::<f64>() / r.len() as f64]);
        }
        curves.push(Curve { method: s.learner().method(), points, band: Some(band) });
    }
    curves
}

/// Each live session's tr(Σ_k), with the level the next iteration will use.
pub fn session_trace_curves(sessions: &[Session]) -> Vec<Curve> {
    sessions
        .iter()
        .map(|s| {
            let history = s.learner().history();
            let mut points: Vec<[f64; 2]> = history.iter().map(|r| [r.iteration as f64, r.sigma_trace]).collect();
            if let Some(last) = history.last() {
                points.push([last.iteration as f64 + 1.0, last.next_sigma_trace]);
            }
            Curve { method: s.learner().method(), points, band: None }
        })
        .collect()
}

/// Test achievement of π^k per iteration of the live sessions: the mean
/// over tests, and a band from the worst to the best test.
pub fn achievement_ui(ui: &mut egui::Ui, sessions: &[Session], focus: usize, height: f32) {
    let (_, focused) = session_methods(sessions, focus);
    achievement_plot(ui, "achievement", &session_achievement_curves(sessions), focused, &[], height);
}

/// The task's limit of `session` ([`tawdi::TaskInfo::limit`] of the
/// session's own task, not rebuilt: the excavation's dangerous depth): its
/// indicator's key and the limit in prose ("deeper than 1.5 m"), if the
/// task has one.
pub fn task_limit(session: &Session) -> Option<(&'static str, String)> {
    let (indicator, limit, quantity) = session.scenario.task.info().limit()?;
    Some((indicator.key, format!("{} {} {}", limit.past, limit.value, quantity.unit)))
}

/// The share of an iteration's tests whose episode metric `name` is 1 (e.g.
/// the excavation's `depth_violation`), or `None` if its tests have no such metric.
pub fn metric_rate(rec: &tawdi::alg1::IterationRecord, name: &str) -> Option<f64> {
    let v = rec.test_metrics.get(name)?;
    (!v.is_empty()).then(|| v.iter().filter(|x| **x >= 0.5).count() as f64 / v.len() as f64)
}

/// One line per session with the depth-violation rate of its tests per
/// iteration (tests whose deepest cut passed the dangerous depth), if the
/// task reports it.
pub fn violation_text(sessions: &[Session]) -> Option<String> {
    let mut lines = Vec::new();
    for s in sessions {
        let Some((key, _)) = task_limit(s) else { continue };
        let rates: Vec<String> = s
            .learner()
            .history()
            .iter()
            .filter_map(|rec| metric_rate(rec, key))
            .map(|r| format!("{:.0}", 100.0 * r))
            .collect();
        if !rates.is_empty() {
            lines.push(format!("{}: {} %", s.learner().method().name(), rates.join(" · ")));
        }
    }
    (!lines.is_empty()).then(|| lines.join("\n"))
}

/// tr(Σ_k) of the live sessions, the disturbance level in force while
/// iteration k collected.
pub fn disturbance_ui(ui: &mut egui::Ui, sessions: &[Session], focus: usize, height: f32) {
    let (_, focused) = session_methods(sessions, focus);
    trace_plot(ui, "disturbance", &session_trace_curves(sessions), focused, height);
}

/// Training loss per epoch, iterations laid end to end (x = k + epoch/epochs).
pub fn loss_ui(ui: &mut egui::Ui, sessions: &[Session], focus: usize, height: f32) {
    Plot::new("loss")
        .height(height)
        .x_axis_label("iteration k (+ epoch fraction)")
        .y_axis_label("log10 training loss")
        .label_formatter(hover_label("k", "log10 loss"))
        .allow_scroll(false)
        .show(ui, |plot_ui| {
            for (s, focused) in drawing_order(sessions, focus) {
                let m = s.learner().method();
                let mut pts = Vec::new();
                for rec in s.learner().history() {
                    let n = rec.train_losses.len().max(1) as f64;
                    for (i, l) in rec.train_losses.iter().enumerate() {
                        if *l > 0.0 && l.is_finite() {
                            pts.push([rec.iteration as f64 + i as f64 / n, l.log10()]);
                        }
                    }
                }
                plot_ui.line(
                    Line::new(m.name(), PlotPoints::from(pts))
                        .color(method_color(m))
                        .style(line_style(m))
                        .width(if focused { 2.5 } else { 1.5 }),
                );
            }
        });
}

/// The normalised weight of every trajectory collected so far in the latest
/// policy update, coloured by demonstrator.
pub fn weights_ui(ui: &mut egui::Ui, session: &Session, height: f32) {
    let Some(rec) = session.learner().history().last() else {
        ui.label("Trajectory weights appear after the first policy update.");
        return;
    };
    let total: f64 = rec.policy_weights.iter().sum();
    let mut by_source: std::collections::BTreeMap<String, Vec<Bar>> = Default::default();
    for (n, (tau, w)) in session.learner().dataset().trajectories.iter().zip(&rec.policy_weights).enumerate() {
        let w = if total > 0.0 { w / total } else { 0.0 };
        by_source.entry(tau.header.demonstrator.clone()).or_default().push(
            Bar::new(n as f64, w).width(0.8).name(format!(
                "τ{n} {} R={:.3}",
                tau.header.demonstrator,
                tau.achievement()
            )),
        );
    }
    // The bars' colours are the scene's demonstrator colours, named in a
    // line above the plot rather than in a legend box over the bars.
    ui.horizontal_wrapped(|ui| {
        for source in by_source.keys() {
            ui.label(egui::RichText::new(format!("■ {source}")).small().color(source_color(source)));
        }
    });
    Plot::new("weights")
        .height(height)
        .label_formatter(|pos| match pos {
            HoverPosition::NearDataPoint { plot_name, position, .. } if !plot_name.is_empty() => {
                Some(format!("{plot_name}\nweight {:.3}", position.y))
            }
            _ => None,
        })
        .x_axis_label("trajectory (collection order)")
        .y_axis_label("weight (sums to 1)")
        .allow_scroll(false)
        .include_y(0.0)
        .show(ui, |plot_ui| {
            for (source, bars) in by_source {
                plot_ui.bar_chart(BarChart::new(source.clone(), bars).color(source_color(&source)));
            }
        });
}
