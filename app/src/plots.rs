//! The learning curves: test achievement with a band over tests, the
//! disturbance level, the training loss and every trajectory's weight.

use eframe::egui::{self, Color32};
use egui_plot::{Bar, BarChart, FilledArea, Legend, Line, Plot, PlotPoints, Points};
use tawdi::Method;
use tawdi::alg1::Session;

use crate::tasks::source_color;

pub fn method_color(method: Method) -> Color32 {
    match method {
        Method::TawDi => Color32::from_rgb(230, 60, 60),
        Method::TawBc => Color32::from_rgb(240, 150, 150),
        Method::DartAll => Color32::from_rgb(60, 120, 230),
        Method::DartStar => Color32::from_rgb(130, 180, 255),
        Method::BcAll => Color32::from_rgb(60, 170, 90),
        Method::BcStar => Color32::from_rgb(150, 220, 150),
        Method::Dagger => Color32::from_rgb(200, 160, 60),
    }
}

/// Test achievement of π^k per iteration: the mean over tests, and a band
/// from the worst to the best test.
pub fn achievement_ui(ui: &mut egui::Ui, sessions: &[Session], height: f32) {
    Plot::new("achievement")
        .height(height)
        .legend(Legend::default())
        .x_axis_label("iteration k")
        .y_axis_label("test achievement R")
        .allow_scroll(false)
        .show(ui, |plot_ui| {
            for s in sessions {
                let m = s.learner.method;
                let (mut xs, mut lo, mut hi, mut mean) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
                for rec in &s.learner.history {
                    let r = &rec.test_achievements;
                    if r.is_empty() {
                        continue;
                    }
                    let k = rec.iteration as f64;
                    xs.push(k);
                    lo.push(r.iter().copied().fold(f64::INFINITY, f64::min));
                    hi.push(r.iter().copied().fold(f64::NEG_INFINITY, f64::max));
                    mean.push([k, r.iter().sum::<f64>() / r.len() as f64]);
                }
                let color = method_color(m);
                if xs.len() > 1 {
                    plot_ui.add(FilledArea::new(m.name(), &xs, &lo, &hi).fill_color(color.gamma_multiply(0.25)));
                }
                plot_ui.line(Line::new(m.name(), PlotPoints::from(mean.clone())).color(color).width(2.0));
                plot_ui.points(Points::new(m.name(), PlotPoints::from(mean)).color(color).radius(3.0));
            }
        });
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
        let rates: Vec<String> = s
            .learner
            .history
            .iter()
            .filter_map(|rec| metric_rate(rec, "depth_violation"))
            .map(|r| format!("{:.0}", 100.0 * r))
            .collect();
        if !rates.is_empty() {
            lines.push(format!("{}: {} %", s.learner.method.name(), rates.join(" · ")));
        }
    }
    (!lines.is_empty()).then(|| lines.join("\n"))
}

/// tr(Σ_k), the disturbance level in force while iteration k collected.
pub fn disturbance_ui(ui: &mut egui::Ui, sessions: &[Session], height: f32) {
    Plot::new("disturbance")
        .height(height)
        .legend(Legend::default())
        .x_axis_label("iteration k")
        .y_axis_label("tr Σ_k")
        .allow_scroll(false)
        .show(ui, |plot_ui| {
            for s in sessions {
                let m = s.learner.method;
                let mut pts: Vec<[f64; 2]> =
                    s.learner.history.iter().map(|r| [r.iteration as f64, r.sigma_trace]).collect();
                // The level that the next iteration will use.
                if let Some(last) = s.learner.history.last() {
                    pts.push([last.iteration as f64 + 1.0, last.next_sigma_trace]);
                }
                plot_ui.line(Line::new(m.name(), PlotPoints::from(pts)).color(method_color(m)).width(2.0));
            }
        });
}

/// Training loss per epoch, iterations laid end to end (x = k + epoch/epochs).
pub fn loss_ui(ui: &mut egui::Ui, sessions: &[Session], height: f32) {
    Plot::new("loss")
        .height(height)
        .legend(Legend::default())
        .x_axis_label("iteration k (+ epoch fraction)")
        .y_axis_label("log10 training loss")
        .allow_scroll(false)
        .show(ui, |plot_ui| {
            for s in sessions {
                let m = s.learner.method;
                let mut pts = Vec::new();
                for rec in &s.learner.history {
                    let n = rec.train_losses.len().max(1) as f64;
                    for (i, l) in rec.train_losses.iter().enumerate() {
                        if *l > 0.0 && l.is_finite() {
                            pts.push([rec.iteration as f64 + i as f64 / n, l.log10()]);
                        }
                    }
                }
                plot_ui.line(Line::new(m.name(), PlotPoints::from(pts)).color(method_color(m)).width(1.5));
            }
        });
}

/// The normalised weight of every trajectory collected so far in the latest
/// policy update, coloured by demonstrator.
pub fn weights_ui(ui: &mut egui::Ui, session: &Session, height: f32) {
    let Some(rec) = session.learner.history.last() else {
        ui.label("Trajectory weights appear after the first policy update.");
        return;
    };
    let total: f64 = rec.policy_weights.iter().sum();
    let mut by_source: std::collections::BTreeMap<String, Vec<Bar>> = Default::default();
    for (n, (tau, w)) in session.learner.dataset.trajectories.iter().zip(&rec.policy_weights).enumerate() {
        let w = if total > 0.0 { w / total } else { 0.0 };
        by_source.entry(tau.header.demonstrator.clone()).or_default().push(
            Bar::new(n as f64, w).width(0.8).name(format!(
                "τ{n} {} R={:.3}",
                tau.header.demonstrator,
                tau.achievement()
            )),
        );
    }
    Plot::new("weights")
        .height(height)
        .legend(Legend::default())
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
