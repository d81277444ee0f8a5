//! The Results view: a loaded `results.json` shown with the live run's
//! plotting code (achievement per iteration with its 95 % interval for
//! every method and the demonstrators' levels, tr Σ per iteration), its
//! protocol, and the paper's findings as `tawdi reproduce` checks them. The
//! live demo waits behind it, as it was.

use eframe::egui::{self, Color32, RichText};
use tawdi_research::Verdict;
use tawdi_research::markdown::fmt_ci;

use super::TawdiApp;
use crate::examples::EXAMPLES;
use crate::platform;
use crate::plots::{achievement_plot, legend_ui, method_color, share_plot, trace_plot};
use crate::results_view::verdict_text;
use crate::tasks::source_color;

/// Green when a claim holds, yellow on the means only, red when it does not.
fn verdict_color(v: Verdict) -> Color32 {
    match v {
        Verdict::Holds | Verdict::HoldsIntervalsSeparate | Verdict::HoldsPaired => Color32::from_rgb(120, 210, 120),
        Verdict::HoldsOnTheMeans | Verdict::HoldsOnThePairedMean => Color32::from_rgb(230, 200, 90),
        Verdict::DoesNotHold => Color32::from_rgb(255, 120, 100),
    }
}

impl TawdiApp {
    /// One frame of the Results view (the live run does not advance).
    pub(super) fn results_frame(&mut self, ui: &mut egui::Ui) {
        egui::Panel::top("results-top").show(ui, |ui| self.results_top_bar_ui(ui));
        egui::Panel::left("results-side").resizable(true).default_size(460.0).show(ui, |ui| self.results_side_ui(ui));
        egui::CentralPanel::default().show(ui, |ui| self.results_plots_ui(ui));
    }

    /// The bundled examples and the results file picker, as buttons.
    pub(super) fn reproductions_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            for example in &EXAMPLES {
                let current = self.show_results
                    && self.results.as_ref().is_some_and(|r| r.source == super::ResultsSource::Example(example.name));
                if ui
                    .selectable_label(current, example.label)
                    .on_hover_text(format!("docs/results/{}/results.json, committed with the code", example.name))
                    .clicked()
                {
                    self.open_example(ui.ctx(), example);
                }
            }
            if platform::HAS_FILE_PICKER {
                if ui.button("Open results.json…").on_hover_text("The output of `tawdi reproduce`").clicked() {
                    self.results_picker.open(ui.ctx(), ".json");
                }
                ui.small("or drop one on the page");
            } else {
                ui.small("or drop a results.json on the window");
            }
        });
    }

    fn results_top_bar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.heading("tawdi");
            ui.label("results of a reproduction");
            ui.separator();
            if ui
                .button(RichText::new("◀ Back to the live demo").strong())
                .on_hover_text("The live run waits where you left it")
                .clicked()
            {
                self.show_results = false;
            }
            ui.separator();
            if let Some(r) = &self.results {
                ui.label(RichText::new(r.source.label()).monospace());
            }
        });
        self.reproductions_ui(ui);
        if let Some(notice) = &self.message {
            ui.colored_label(notice.color(), notice.text());
        }
    }

    fn results_side_ui(&self, ui: &mut egui::Ui) {
        let Some(open) = &self.results else { return };
        let view = &open.view;
        egui::ScrollArea::vertical().show(ui, |ui| {
            ui.label(RichText::new("Protocol").strong());
            egui::Grid::new("results-protocol").num_columns(2).show(ui, |ui| {
                for (name, value) in view.protocol() {
                    ui.label(name);
                    ui.label(value);
                    ui.end_row();
                }
                for (name, level) in &view.results.demonstrators {
                    ui.colored_label(source_color(name), format!("{name} demonstrator"));
                    ui.label(fmt_ci(level));
                    ui.end_row();
                }
            });
            ui.separator();
            ui.label(RichText::new("Final test achievement, mean [95 % interval] over seeds").strong());
            egui::Grid::new("results-final").num_columns(2).show(ui, |ui| {
                for m in &view.methods {
                    let Some(r) = view.results.method(*m) else { continue };
                    ui.colored_label(method_color(*m), m.name());
                    ui.label(fmt_ci(&r.final_achievement));
                    ui.end_row();
                }
            });
            ui.separator();
            ui.label(RichText::new("The paper's findings, checked against these numbers").strong());
            ui.small("The same check as the results.md of `tawdi reproduce` (tawdi-research).");
            for (i, f) in view.findings.iter().enumerate() {
                ui.add_space(6.0);
                ui.label(RichText::new(format!("{}. {}", i + 1, f.claim)).strong());
                if let Some(v) = f.verdict {
                    ui.colored_label(verdict_color(v), verdict_text(v));
                }
                if f.evidence.is_empty() {
                    ui.small("(not in these results)");
                }
                for e in &f.evidence {
                    ui.horizontal_wrapped(|ui| {
                        ui.spacing_mut().item_spacing.x = 4.0;
                        ui.label("•");
                        if let Some(subject) = &e.subject {
                            ui.label(RichText::new(format!("{subject}:")).strong());
                        }
                        if let Some(v) = e.verdict {
                            ui.colored_label(verdict_color(v), verdict_text(v));
                        }
                        ui.label(&e.text);
                    });
                }
            }
        });
    }

    fn results_plots_ui(&self, ui: &mut egui::Ui) {
        let Some(open) = &self.results else { return };
        let view = &open.view;
        legend_ui(ui, &view.methods, None);
        ui.horizontal_wrapped(|ui| {
            for r in view.references() {
                ui.label(RichText::new(format!("╌ {} demonstrator", r.name)).small().color(source_color(&r.name)));
            }
        });
        ui.separator();
        let (raw, share) = (view.raw_estimate_curves(), view.sub_optimal_share_curves());
        let rows = if raw.is_empty() && share.is_empty() { 2.0 } else { 4.0 };
        let h = ((ui.available_height() - 30.0 * rows) / rows).max(90.0);
        egui::ScrollArea::vertical().show(ui, |ui| {
            ui.label(RichText::new("Test achievement per iteration (mean over seeds, band = 95 % interval)").small());
            achievement_plot(ui, "results-achievement", &view.achievement_curves(), None, &view.references(), h);
            ui.label(
                RichText::new("Disturbance level tr Σ_k of the methods that inject one (mean, 95 % interval)").small(),
            );
            trace_plot(ui, "results-disturbance", &view.disturbance_curves(), None, h);
            if !raw.is_empty() {
                ui.label(
                    RichText::new("Raw estimate tr(α Σ̂) made after iteration k − 1, before any cap (mean over seeds)")
                        .small(),
                );
                trace_plot(ui, "results-raw-estimate", &raw, None, h);
            }
            if !share.is_empty() {
                ui.label(
                    RichText::new("Sub-optimal demonstrator's share of the policy weight (mean over seeds)").small(),
                );
                share_plot(ui, "results-sub-share", &share, h);
            }
        });
    }
}
