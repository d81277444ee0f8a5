//! The panels of the page: the top bar, the side panel (the lesson, the
//! experiment's settings, the method's equations, the human demonstration,
//! files), the plots and the scene.

use eframe::egui::{self, RichText};
use tawdi::parameter::{self, Kind, Parameter, Value};
use tawdi::{Method, TaskKind};

use super::TawdiApp;
use crate::files;
use crate::human::HumanDemo;
use crate::lesson::STEPS;
use crate::platform;
use crate::runner::Status;
use crate::settings::RunConfig;
use crate::tasks::{Scene, source_color, view_for};

impl TawdiApp {
    fn lesson_ui(&mut self, ui: &mut egui::Ui) {
        let step_index = self.settings.lesson_step.min(STEPS.len() - 1);
        let step = &STEPS[step_index];
        ui.horizontal(|ui| {
            ui.label(RichText::new("Lesson").heading());
            ui.label(format!("step {} of {}", step_index + 1, STEPS.len()));
            if ui
                .small_button("close")
                .on_hover_text("Back to the full sandbox (the top bar's Lesson reopens it)")
                .clicked()
            {
                self.settings.show_lesson = false;
            }
        });
        ui.horizontal(|ui| {
            for i in 0..STEPS.len() {
                let label = ["a", "b", "c", "d", "e"].get(i).copied().unwrap_or("?");
                if ui.selectable_label(i == step_index, label).on_hover_text(STEPS[i].title).clicked()
                    && i != step_index
                {
                    self.go_to_step(i);
                }
            }
        });
        ui.label(RichText::new(step.title).strong());
        ui.label(step.text);
        ui.label(RichText::new(format!("Look at: {}", step.look)).italics());
        if let Some(run) = step.run {
            let config = run.config();
            let is_step = self.runner.config == config;
            let status = self.runner.status;
            ui.horizontal(|ui| {
                let running = is_step && status == Status::Running;
                let label = if is_step && status == Status::Finished { "Run this step again" } else { "Run this step" };
                if ui
                    .add_enabled(!running && self.human.is_none(), egui::Button::new(RichText::new(label).strong()))
                    .on_hover_text(format!(
                        "{} on {}, K = {}, seed {}",
                        names(run.methods),
                        run.task.name(),
                        run.iterations,
                        run.seed
                    ))
                    .clicked()
                {
                    self.run_lesson_step();
                }
                if running {
                    ui.spinner();
                    ui.label(format!("iteration {}/{}", self.runner.completed_iterations(), self.runner.iterations()));
                }
            });
            if !is_step {
                ui.colored_label(
                    egui::Color32::YELLOW,
                    "The settings differ from this step's: Run this step sets them back.",
                );
            }
            if let Some((_, verdict)) = self.lesson_result() {
                ui.label(RichText::new("What your run showed").strong());
                for line in verdict {
                    ui.label(format!("• {line}"));
                }
            }
        }
        ui.horizontal(|ui| {
            if ui.add_enabled(step_index > 0, egui::Button::new("◀ Back")).clicked() {
                self.go_to_step(step_index - 1);
            }
            if ui.add_enabled(step_index + 1 < STEPS.len(), egui::Button::new("Next ▶")).clicked() {
                self.go_to_step(step_index + 1);
            }
        });
    }

    pub(super) fn top_bar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.heading("tawdi");
            ui.label("learning from demonstrations of mixed quality");
            ui.separator();
            if ui
                .selectable_label(self.settings.show_lesson, RichText::new("Lesson").strong())
                .on_hover_text("A guided tour of the paper's Fig. 1, one idea per step")
                .clicked()
            {
                self.settings.show_lesson = !self.settings.show_lesson;
            }
            if ui
                .button(RichText::new("Results").strong())
                .on_hover_text("The committed reproductions (results.json of `tawdi reproduce`), plots and findings")
                .clicked()
            {
                match &self.results {
                    Some(_) => self.show_results = true,
                    None => self.open_example(ui.ctx(), &crate::examples::EXAMPLES[0]),
                }
            }
            ui.separator();
            let mut task = self.settings.run.task;
            egui::ComboBox::from_label("task").selected_text(task.name()).show_ui(ui, |ui| {
                for t in TaskKind::ALL {
                    ui.selectable_value(&mut task, *t, t.name());
                }
            });
            if task != self.settings.run.task {
                self.settings.run = RunConfig {
                    seed: self.settings.run.seed,
                    compare: self.settings.run.compare,
                    method: self.settings.run.method,
                    ..RunConfig::for_task(task)
                };
                self.reset();
            }
            let mut method = self.settings.run.method;
            egui::ComboBox::from_label("method").selected_text(method.name()).show_ui(ui, |ui| {
                for m in Method::ALL {
                    ui.selectable_value(&mut method, m, m.name()).on_hover_text(m.summary());
                }
            });
            if method != self.settings.run.method {
                self.settings.run.method = method;
                if let Some(i) = self.runner.sessions.iter().position(|s| s.learner().method() == method) {
                    // Compare mode: just look at another method's session.
                    self.runner.focus = i;
                    self.runner.config.method = method;
                }
            }
            if ui
                .checkbox(&mut self.settings.run.compare, "compare methods")
                .on_hover_text("Every method on the same seed, side by side (the lesson compares a few)")
                .changed()
            {
                self.settings.run.compare_methods.clear();
            }
            ui.separator();
            let running = self.runner.status == Status::Running;
            let idle_human = self.human.is_none();
            if ui
                .add_enabled(!running && idle_human && !self.runner.is_done(), egui::Button::new("Step"))
                .on_hover_text("Run one iteration of Alg. 1, then pause")
                .clicked()
            {
                self.apply_pending_config();
                self.runner.step_iteration();
            }
            if running {
                if ui.button("Pause").clicked() {
                    self.runner.pause();
                }
            } else if ui.add_enabled(idle_human && !self.runner.is_done(), egui::Button::new("Run")).clicked() {
                self.apply_pending_config();
                self.runner.run();
            }
            if ui.button("Reset").on_hover_text("Start over with the current settings").clicked() {
                self.reset();
            }
            ui.checkbox(&mut self.settings.fast_forward, "fast-forward");
            ui.add_enabled(
                !self.settings.fast_forward,
                egui::Slider::new(&mut self.settings.steps_per_frame, 1..=100).logarithmic(true).text("steps/frame"),
            );
            ui.separator();
            let k = self.runner.completed_iterations();
            let workers = match (self.runner.workers(), self.runner.active_workers()) {
                (0, _) => "in the frame".to_string(),
                (1, _) => "1 worker".to_string(),
                (n, a) if a < n => format!("{a} of {n} workers"),
                (n, _) => format!("{n} workers"),
            };
            ui.label(format!(
                "{} · iteration {k}/{} · {:.0} fps · {workers}",
                self.runner.status.name(),
                self.runner.iterations(),
                self.frames.fps_median().unwrap_or(0.0)
            ))
            .on_hover_text(
                "Where the run computes: on workers (Web Workers in the page, threads natively) while this \
                 thread draws, or in slices of each frame where there are none (#workers=N sets their number).",
            );
        });
        if let Some(notice) = &self.message {
            ui.colored_label(notice.color(), notice.text());
        }
    }

    /// Settings edits take effect immediately before a run starts, else on Reset.
    fn apply_pending_config(&mut self) {
        if self.runner.status == Status::Ready && self.runner.config != self.settings.run {
            self.reset();
        }
    }

    fn settings_ui(&mut self, ui: &mut egui::Ui) {
        let run = &mut self.settings.run;
        ui.label(RichText::new("Experiment").strong());
        egui::Grid::new("settings").num_columns(2).show(ui, |ui| {
            for slider in &SLIDERS {
                ui.label(slider.label);
                let p = slider.parameter;
                let [lo, hi] = slider.range;
                let changed = match p.kind {
                    Kind::Count => {
                        let mut n = run.count(p);
                        let changed = ui.add(egui::Slider::new(&mut n, lo as usize..=hi as usize)).changed();
                        changed.then_some(Value::Count(n as u64))
                    }
                    Kind::Real => {
                        let mut x = run.real(p);
                        let changed =
                            ui.add(egui::Slider::new(&mut x, lo..=hi).logarithmic(slider.logarithmic)).changed();
                        changed.then_some(Value::Real(x))
                    }
                };
                if let Some(v) = changed.and_then(|v| p.check(v).ok()) {
                    run.set(p, v);
                }
                ui.end_row();
            }
            ui.label("seed");
            ui.add(egui::DragValue::new(&mut run.seed));
            ui.end_row();
        });
        let mut pending = self.runner.config.clone();
        pending.method = self.settings.run.method;
        if pending != self.settings.run {
            if self.runner.status == Status::Ready {
                self.reset();
            } else {
                ui.colored_label(egui::Color32::YELLOW, "Changed settings apply on Reset.");
            }
        }
    }

    fn human_ui(&mut self, ui: &mut egui::Ui) {
        let view = view_for(self.runner.config.task);
        ui.label(RichText::new("Your demonstration").strong());
        ui.label(view.controls_help());
        match &self.human {
            None => {
                let sigma = self.runner.focused().collection_disturbance().trace();
                if ui
                    .button("Demonstrate")
                    .on_hover_text("Drive one episode yourself; the current Σ is injected")
                    .clicked()
                {
                    self.runner.pause();
                    let focused = self.runner.focused();
                    self.human = Some(HumanDemo::start(
                        self.runner.config.task,
                        self.runner.config.support_noise(),
                        focused,
                        self.num_human_demos,
                    ));
                }
                ui.label(format!("Σ injected now: tr Σ = {sigma:.4}"));
            }
            Some(_) => {
                ui.colored_label(source_color(crate::human::NAME), "Driving… (the episode ends by itself)");
                if ui.button("Cancel").clicked() {
                    self.human = None;
                }
            }
        }
    }

    fn files_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(RichText::new("Files").strong());
        ui.horizontal(|ui| {
            if ui.button("Download data set (.jsonl)").clicked() {
                self.notify(files::export_dataset(&self.runner));
            }
            if ui.button("Download policy (.safetensors)").clicked() {
                self.notify(files::export_policy(&self.runner));
            }
        });
        if platform::HAS_FILE_PICKER {
            if ui.button("Import data set or policy…").clicked() {
                self.picker.open(ui.ctx(), ".jsonl,.json,.safetensors");
            }
        } else {
            ui.horizontal(|ui| {
                ui.add(
                    egui::TextEdit::singleline(&mut self.import_path)
                        .hint_text("path to .jsonl, .safetensors or results.json")
                        .desired_width(180.0),
                );
                if ui.button("Open").clicked() {
                    let path = self.import_path.clone();
                    // A results.json opens the Results view, the rest joins the run.
                    match files::read_path(&path) {
                        Ok(bytes) => self.receive(&path, &bytes),
                        Err(notice) => self.notify(notice),
                    }
                }
            });
        }
        ui.small("You can also drop a file on the window.");
        ui.separator();
        ui.label(RichText::new("Reproductions").strong());
        ui.small("A results.json of `tawdi reproduce`: its plots and the paper's findings.");
        self.reproductions_ui(ui);
    }

    pub(super) fn side_panel_ui(&mut self, ui: &mut egui::Ui) {
        egui::ScrollArea::vertical().show(ui, |ui| {
            if self.settings.show_lesson {
                self.lesson_ui(ui);
                ui.separator();
                if STEPS[self.settings.lesson_step].run.is_some() {
                    // The rest of the sandbox, out of the way until asked for.
                    egui::CollapsingHeader::new("All settings, the method's equations, files")
                        .default_open(false)
                        .show(ui, |ui| self.sandbox_ui(ui));
                } else {
                    // The last step hands over the sandbox: it is open.
                    self.sandbox_ui(ui);
                }
            } else {
                self.sandbox_ui(ui);
            }
        });
    }

    fn sandbox_ui(&mut self, ui: &mut egui::Ui) {
        let view = view_for(self.runner.config.task);
        ui.label(view.description());
        ui.separator();
        self.settings_ui(ui);
        ui.checkbox(&mut self.settings.show_all_iterations, "draw every iteration's demonstrations strongly")
            .on_hover_text("By default only the latest iteration's are strong, older ones faint");
        ui.separator();
        crate::teaching::method_ui(ui, self.runner.focused().learner().method());
        ui.separator();
        self.human_ui(ui);
        ui.separator();
        self.files_ui(ui);
    }

    pub(super) fn plots_ui(&self, ui: &mut egui::Ui) {
        let sessions = &self.runner.sessions;
        let focus = self.runner.focus;
        let (methods, focused) = crate::plots::session_methods(sessions, focus);
        crate::plots::legend_ui(ui, &methods, focused);
        ui.separator();
        let violations = crate::plots::violation_text(sessions);
        let violation_lines = violations.as_ref().map_or(0, |t| t.lines().count() + 1);
        let h = ((ui.available_height() - 80.0 - 13.0 * violation_lines as f32) / 4.0).max(90.0);
        ui.label(RichText::new("Test achievement (mean, band = worst…best test)").small());
        crate::plots::achievement_ui(ui, sessions, focus, h);
        if let (Some(text), Some((_, limit))) = (violations, sessions.first().and_then(crate::plots::task_limit)) {
            ui.label(RichText::new(format!("Tests {limit} (violation rate per iteration)\n{text}")).small());
        }
        ui.label(RichText::new("Disturbance level tr Σ_k").small());
        crate::plots::disturbance_ui(ui, sessions, focus, h);
        ui.label(RichText::new("Training loss").small());
        crate::plots::loss_ui(ui, sessions, focus, h);
        ui.label(
            RichText::new(format!("Trajectory weights ({})", self.runner.focused().learner().method().name())).small(),
        );
        crate::plots::weights_ui(ui, self.runner.focused(), h);
    }

    pub(super) fn scene_ui(&self, ui: &mut egui::Ui) {
        let view = view_for(self.runner.config.task);
        let session = self.runner.focused();
        let mut scene = match &self.human {
            Some(demo) => demo.scene(session),
            None => Scene::of_session(session),
        };
        scene.show_all_iterations = self.settings.show_all_iterations;
        view.scene_ui(ui, &scene);
    }
}

/// `BC°, DART°, TAW-DI`.
fn names(methods: &[Method]) -> String {
    methods.iter().map(|m| m.name()).collect::<Vec<_>>().join(", ")
}

/// A registry parameter the settings panel offers, with its label and the
/// slider's range: a teaching range inside the parameter's domain (a link
/// may set any value of the domain, [`crate::settings::RunConfig::from_hash`]).
struct Slider {
    parameter: &'static Parameter,
    label: &'static str,
    range: [f64; 2],
    logarithmic: bool,
}

/// The panel's sliders, in order (α and the tests stay at the task's
/// defaults unless a link sets them).
const SLIDERS: [Slider; 5] = [
    Slider { parameter: &parameter::ITERATIONS, label: "iterations K", range: [1.0, 30.0], logarithmic: false },
    Slider {
        parameter: &parameter::EPISODES,
        label: "episodes per iteration E",
        range: [1.0, 8.0],
        logarithmic: false,
    },
    // β as a multiple of sd(R), the spread of the achievements (default 1).
    Slider { parameter: &parameter::TEMPERATURE, label: "temperature β", range: [0.01, 100.0], logarithmic: true },
    Slider {
        parameter: &parameter::DEMONSTRATION_NOISE,
        label: "support-point noise σ (m)",
        range: [0.0, 0.6],
        logarithmic: false,
    },
    Slider { parameter: &parameter::EPOCHS, label: "epochs", range: [1.0, 300.0], logarithmic: false },
];
