//! The app: its state, one frame (input, a slice of work, the panels), the
//! URL hash kept in step, and the status for tests. The panels are drawn in
//! `panels`; the Results view of a loaded `results.json` in `results`.

mod panels;
mod results;

use eframe::egui::{self, Key};
use web_time::{Duration, Instant};

use crate::files;
use crate::frame_stats::FrameStats;
use crate::hash::Link;
use crate::human::HumanDemo;
use crate::lesson::{self, Numbers, STEPS};
use crate::notice::Notice;
use crate::platform;
use crate::results_view::{self, ResultsView};
use crate::runner::{Runner, Status};
use crate::settings::{RunConfig, Settings};
use crate::tasks::HumanInput;

/// Work done per frame at watchable speed and in fast-forward.
const BUDGET: Duration = Duration::from_millis(8);
/// The shortest and longest wait between frames in fast-forward on workers.
const FAST_FORWARD_REDRAW_MIN: Duration = Duration::from_millis(750);
const FAST_FORWARD_REDRAW_MAX: Duration = Duration::from_secs(1);
/// The most workers a run takes.
const MAX_WORKERS: usize = 8;
const FAST_BUDGET: Duration = Duration::from_millis(14);
/// In fast-forward, when the browser's painting makes frames slow (software
/// WebGL), the work per frame grows to half the last frame interval, up to
/// this, so that at least about a third of the time goes to the run.
const FAST_BUDGET_MAX: Duration = Duration::from_millis(100);

pub struct TawdiApp {
    settings: Settings,
    runner: Runner,
    human: Option<HumanDemo>,
    num_human_demos: u64,
    message: Option<Notice>,
    frames: FrameStats,
    picker: platform::FilePicker,
    /// The hash we last read or wrote (with `#`).
    last_hash: String,
    /// Natively: the path typed into the import field.
    import_path: String,
    first_frame_ms: Option<f64>,
    title: String,
    /// The lesson panel's state as last written to storage.
    saved_lesson: Option<(bool, usize)>,
    /// The last `results.json` opened, and whether the Results view shows
    /// it (instead of the live demo, which waits as it was).
    results: Option<OpenResults>,
    show_results: bool,
    /// Why the last results file was refused (cleared by the next one opened).
    results_error: Option<String>,
    /// The Results view's own file picker (everything it picks is a results file).
    results_picker: platform::FilePicker,
    fetcher: platform::Fetcher,
    /// A `#results=` URL to fetch at the next frame, and the results file
    /// being fetched (a link's or an example's).
    wanted_url: Option<String>,
    fetching: Option<(String, ResultsSource)>,
    /// The wait asked for before this frame (fast-forward on workers).
    redraw_delay: Duration,
}

/// Where a shown `results.json` came from.
#[derive(Clone, Debug, PartialEq)]
pub enum ResultsSource {
    /// A committed example (`crate::examples`), by its folder name.
    Example(&'static str),
    /// A picked or dropped file, by name.
    File(String),
    /// Fetched from `#results=URL`.
    Url(String),
}

impl ResultsSource {
    pub fn label(&self) -> String {
        match self {
            ResultsSource::Example(name) => format!("docs/results/{name}/results.json (committed example)"),
            ResultsSource::File(name) => name.clone(),
            ResultsSource::Url(url) => url.clone(),
        }
    }
}

/// A loaded `results.json`.
#[derive(Clone, Debug)]
pub struct OpenResults {
    pub source: ResultsSource,
    pub view: ResultsView,
}

impl TawdiApp {
    /// Shared by the web and native shells.
    pub fn new(cc: &eframe::CreationContext<'_>) -> Self {
        let stored: Settings = cc.storage.and_then(|s| eframe::get_value(s, eframe::APP_KEY)).unwrap_or_default();
        let hash = platform::read_hash().unwrap_or_default();
        let (asked, problem) = crate::hash::hash_count(&hash, "workers", MAX_WORKERS);
        let mut app = Self::with_settings(stored).with_workers(asked);
        if let Some(problem) = problem {
            // Beside the notice that no worker started, if there is one.
            let text = match app.message.take() {
                Some(earlier) => format!("{problem} {earlier}"),
                None => problem,
            };
            app.notify(Notice::Error(text));
        }
        app
    }

    /// Run on workers: `Some(n)` exactly `n` (`#workers=N`, at most
    /// `MAX_WORKERS`; 0: in the frame), `None` one per core, at most
    /// `MAX_WORKERS`; while the scene animates one of them sits out if they
    /// take every core ([`crate::workers::worker_count`]).
    /// Where none start the run stays in the frame, with a notice.
    pub fn with_workers(mut self, asked: Option<usize>) -> Self {
        if asked == Some(0) {
            return self;
        }
        match platform::spawn_workers(asked, MAX_WORKERS) {
            Ok(pool) => self.runner.use_pool(Some(pool)),
            Err(e) => {
                self.notify(Notice::Info(format!(
                    "No workers here ({e}): the run computes in the page's frames, more slowly, and the page answers between slices."
                )));
            }
        }
        self
    }

    pub fn with_settings(mut settings: Settings) -> Self {
        let mut message = None;
        let mut start = false;
        let hash = platform::read_hash().unwrap_or_default();
        let link = Link::parse(&hash, &settings.run);
        let wanted_url = link.results.clone();
        if hash.len() > 1 && !link.only_results {
            // A link opened: its run on top of the task's defaults.
            let link = Link::parse(&hash, &RunConfig::for_task(settings.run.task)).apply(&mut settings);
            message = link.problem_text().map(Notice::Error);
            settings.run = link.run;
            start = link.start;
        }
        let mut runner = Runner::new(settings.run.clone());
        if start {
            runner.run();
        }
        Self {
            settings,
            runner,
            human: None,
            num_human_demos: 0,
            message,
            frames: FrameStats::default(),
            picker: platform::FilePicker::default(),
            last_hash: hash,
            import_path: String::new(),
            first_frame_ms: None,
            title: String::new(),
            saved_lesson: None,
            results: None,
            show_results: false,
            results_error: None,
            results_picker: platform::FilePicker::default(),
            fetcher: platform::Fetcher::default(),
            wanted_url,
            fetching: None,
            redraw_delay: Duration::ZERO,
        }
    }

    // --- results files ---------------------------------------------------

    /// Show `bytes` (a `results.json` from `source`) in the Results view, or
    /// say why not and leave everything as it was.
    pub fn open_results(&mut self, source: ResultsSource, bytes: &[u8]) {
        match ResultsView::from_json(bytes) {
            Ok(view) => {
                self.notify(Notice::Info(format!(
                    "Showing {}: {}, {} methods, {} seeds.",
                    source.label(),
                    view.task.name(),
                    view.methods.len(),
                    view.results.seeds.len()
                )));
                self.results = Some(OpenResults { source, view });
                self.show_results = true;
                self.results_error = None;
            }
            Err(e) => self.refuse_results(&source.label(), &e.to_string()),
        }
    }

    /// Say that the results file `what` could not be shown, and why.
    fn refuse_results(&mut self, what: &str, why: &str) {
        self.results_refused(&format!("{what} was not opened: {why}"));
    }

    /// Show `problem` and that the state is as it was.
    fn results_refused(&mut self, problem: &str) {
        let kept = if self.show_results { "the results shown stay" } else { "nothing changed" };
        let text = format!("{problem}; {kept}.");
        self.results_error = Some(text.clone());
        self.notify(Notice::Error(text));
    }

    /// Open one of the committed reproductions: fetched like a link's
    /// (`results/<name>/results.json`, the bundle's copy; natively the
    /// source tree's), shown when it arrives.
    pub fn open_example(&mut self, ctx: &egui::Context, example: &crate::examples::Example) {
        let source = ResultsSource::Example(example.name);
        self.fetch(ctx, example.url(), source);
    }

    /// Start fetching `url` (from `#results=`) if it is on this site.
    fn fetch_results(&mut self, ctx: &egui::Context, url: String) {
        let source = ResultsSource::Url(url.clone());
        self.fetch(ctx, url, source);
    }

    /// Fetch the results file at `url` (on this site only) to show it as
    /// `source`, unless it is shown or on its way.
    fn fetch(&mut self, ctx: &egui::Context, url: String, source: ResultsSource) {
        if self.results.as_ref().is_some_and(|r| r.source == source) {
            self.show_results = true;
            return;
        }
        if self.fetching.as_ref().is_some_and(|(_, s)| *s == source) {
            return;
        }
        match results_view::same_origin_url(&url, platform::origin().as_deref()) {
            Ok(url) => {
                self.fetcher.get(ctx, &url, results_view::MAX_BYTES);
                self.fetching = Some((url, source));
            }
            Err(why) => self.results_refused(&why),
        }
    }

    /// A file picked or dropped: a results file goes to the Results view
    /// (everything does while it is open), the rest into the live run.
    fn receive(&mut self, name: &str, bytes: &[u8]) {
        if self.show_results || results_view::is_results_candidate(name, bytes) {
            self.open_results(ResultsSource::File(name.to_string()), bytes);
        } else {
            self.import(name, bytes);
        }
    }

    /// The URL of the results shown, if they were opened by URL.
    fn shown_url(&self) -> Option<&str> {
        match &self.results {
            Some(OpenResults { source: ResultsSource::Url(url), .. }) if self.show_results => Some(url),
            _ => None,
        }
    }

    /// Go to a lesson step: its configuration is set, not yet run.
    fn go_to_step(&mut self, step: usize) {
        self.settings.lesson_step = step.min(STEPS.len() - 1);
        let config = lesson::step_config(self.settings.lesson_step, &self.settings.run);
        if config != self.runner.config {
            self.settings.run = config;
            self.reset();
        }
    }

    /// The numbers and the verdict of the current lesson step, once its run
    /// has finished with the step's own configuration.
    pub fn lesson_result(&self) -> Option<(Vec<Numbers>, Vec<String>)> {
        let step = self.settings.lesson_step;
        let run = STEPS.get(step)?.run?;
        if self.runner.status != Status::Finished || self.runner.config != run.config() {
            return None;
        }
        let numbers: Vec<Numbers> = run
            .methods
            .iter()
            .filter_map(|m| {
                let s = self.runner.session_of(*m)?;
                lesson::numbers(run.task, *m, s.learner().history(), s.learner().dataset(), &s.last_tests)
            })
            .collect();
        let verdict = lesson::verdict(step, &numbers);
        Some((numbers, verdict))
    }

    fn reset(&mut self) {
        self.human = None;
        let pool = self.runner.take_pool();
        self.runner = Runner::new(self.settings.run.clone()).with_pool(pool);
        self.frames.run_intervals.clear();
    }

    /// Show `notice` under the top bar (an error is logged too).
    fn notify(&mut self, notice: Notice) {
        if notice.is_error() {
            log::warn!("{notice}");
        }
        self.message = Some(notice);
    }

    // --- the frame -------------------------------------------------------

    /// Apply the URL hash if the student (or a test) edited it, else write
    /// the current state into it.
    fn sync_hash(&mut self) {
        let Some(hash) = platform::read_hash() else { return };
        if hash != self.last_hash {
            self.last_hash = hash.clone();
            let link = Link::parse(&hash, &self.settings.run);
            if let Some(url) = &link.results {
                self.wanted_url = Some(url.clone());
            }
            if link.only_results {
                return;
            }
            if let Some(text) = link.problem_text() {
                self.notify(Notice::Error(text));
            }
            let link = link.apply(&mut self.settings);
            if link.run != self.runner.config || link.start != (self.runner.status != Status::Ready) {
                self.settings.run = link.run;
                self.reset();
                if link.start {
                    self.runner.run();
                }
            }
            return;
        }
        let wanted = crate::hash::format(&self.settings, self.runner.status != Status::Ready, self.shown_url());
        if wanted != self.last_hash {
            platform::write_hash(&wanted[1..]);
            self.last_hash = wanted;
        }
    }

    fn human_input(ctx: &egui::Context) -> HumanInput {
        let mut axes = platform::gamepad_axes().unwrap_or_default();
        ctx.input(|i| {
            let axis = |neg: &[Key], pos: &[Key]| -> f32 {
                let down = |keys: &[Key]| keys.iter().any(|k| i.key_down(*k));
                f32::from(u8::from(down(pos))) - f32::from(u8::from(down(neg)))
            };
            let keys = [
                axis(&[Key::ArrowLeft, Key::A], &[Key::ArrowRight, Key::D]),
                axis(&[Key::ArrowDown, Key::S], &[Key::ArrowUp, Key::W]),
                axis(&[Key::J], &[Key::L]),
                axis(&[Key::K], &[Key::I]),
            ];
            for (a, k) in axes.iter_mut().zip(keys) {
                if k != 0.0 {
                    *a = k;
                }
            }
        });
        HumanInput { axes }
    }

    fn update_human(&mut self, ctx: &egui::Context) {
        let Some(demo) = self.human.as_mut() else { return };
        let input = Self::human_input(ctx);
        let dt = ctx.input(|i| i.stable_dt as f64);
        if let Some(tau) = demo.update(dt, &input) {
            let r = tau.achievement();
            self.runner.add_external_trajectory(&tau);
            self.human = None;
            self.num_human_demos += 1;
            self.notify(Notice::Info(format!(
                "Your demonstration scored R = {r:.3}; it joined the data set and will be weighted like the others."
            )));
        }
        ctx.request_repaint();
    }

    fn import(&mut self, name: &str, bytes: &[u8]) {
        let notice = files::import(&mut self.runner, name, bytes);
        self.notify(notice);
    }

    pub(crate) fn status_json(&self) -> String {
        let s = self.runner.focused();
        // The latest iteration whose tests are in (π^k's tests may still
        // be running beside iteration k+1).
        let last = s
            .learner()
            .history()
            .iter()
            .rev()
            .find(|r| !r.test_achievements.is_empty())
            .map(|r| r.test_achievements.iter().sum::<f64>() / r.test_achievements.len() as f64);
        let last_violation_rate = crate::plots::task_limit(s)
            .and_then(|(key, _)| s.learner().history().last().and_then(|r| crate::plots::metric_rate(r, key)));
        serde_json::json!({
            "app": "tawdi",
            "frames": self.frames.count,
            "first_frame_ms": self.first_frame_ms,
            "task": self.runner.config.task.name(),
            "method": s.learner().method().name(),
            "compare": self.runner.config.compare,
            "status": self.runner.status.name(),
            "workers": self.runner.workers(),
            "workers_active": self.runner.active_workers(),
            "worker_stats": self.runner.worker_stats(),
            "run_error": self.runner.error,
            "iteration": self.runner.completed_iterations(),
            "iterations": self.runner.iterations(),
            "trajectories": s.learner().dataset().len(),
            "ticks": self.frames.ticks,
            "fps_median": self.frames.fps_median(),
            "fps_p5": self.frames.fps_percentile(0.05),
            "run_frames": self.frames.run_intervals.len(),
            "work_ms_median": self.frames.work_ms_median(),
            "compute_ms_median": self.frames.compute_ms_median(),
            "work_ms_p95": self.frames.work_ms_p95(),
            "training_work_ms_median": self.frames.training_work_ms().0,
            "training_work_ms_p95": self.frames.training_work_ms().1,
            "steps_per_frame": self.settings.steps_per_frame,
            "fast_forward": self.settings.fast_forward,
            "last_test_achievement": last,
            "last_violation_rate": last_violation_rate,
            "human": self.human.is_some(),
            "message": self.message.as_ref().map(Notice::text),
            "lesson": self.lesson_status(),
            "results": self.results.as_ref().filter(|_| self.show_results).map(|r| {
                let mut status = r.view.status();
                status["source"] = r.source.label().into();
                status
            }),
            "results_error": self.results_error,
            "results_loading": self.fetching.as_ref().map(|(url, _)| url),
        })
        .to_string()
    }

    /// The wait before the next frame in fast-forward on workers: three
    /// times what the last frame cost beyond the wait asked for before it,
    /// between `FAST_FORWARD_REDRAW_MIN` and `FAST_FORWARD_REDRAW_MAX`:
    /// fast-forward shows progress about once a second (input still redraws
    /// at once) and leaves the cores to the workers. Measured with software
    /// WebGL, where painting a frame takes ≈ 0.1–0.3 s of the main thread
    /// and more of the rasteriser's threads on the cores the workers need
    /// (docs/browser-bench.md).
    fn fast_forward_redraw(&mut self) -> Duration {
        let interval = Duration::from_secs_f32(self.frames.last_interval.unwrap_or(0.0).max(0.0));
        let cost = interval.saturating_sub(self.redraw_delay);
        self.redraw_delay = (3 * cost).clamp(FAST_FORWARD_REDRAW_MIN, FAST_FORWARD_REDRAW_MAX);
        self.redraw_delay
    }

    /// The lesson's part of the status: the step (1-based), whether the run
    /// is the step's own configuration, and once it has finished the
    /// numbers and sentences the panel shows.
    fn lesson_status(&self) -> serde_json::Value {
        let step = self.settings.lesson_step;
        let config = STEPS[step].run.map(|r| r.config().to_hash(false));
        let result = self.lesson_result();
        serde_json::json!({
            "shown": self.settings.show_lesson,
            "step": step + 1,
            "steps": STEPS.len(),
            "config": config,
            "is_step_config": STEPS[step].run.is_some_and(|r| r.config() == self.runner.config),
            "numbers": result.as_ref().map(|r| &r.0),
            "verdict": result.as_ref().map(|r| &r.1),
        })
    }

    /// The lesson's "Run this step": the step's configuration, from scratch.
    pub(crate) fn run_lesson_step(&mut self) {
        let Some(run) = STEPS[self.settings.lesson_step].run else { return };
        self.settings.run = run.config();
        self.reset();
        self.runner.run();
    }
}

impl eframe::App for TawdiApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        self.frame_ui(ui);
        // The lesson step survives a reload at once, not only at eframe's
        // next auto-save (every 30 s).
        let lesson = (self.settings.show_lesson, self.settings.lesson_step);
        if self.saved_lesson != Some(lesson)
            && let Some(storage) = frame.storage_mut()
        {
            self.save(storage);
            storage.flush();
            self.saved_lesson = Some(lesson);
        }
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.settings);
    }
}

impl TawdiApp {
    /// One frame: input, a slice of work, then the panels.
    pub fn frame_ui(&mut self, ui: &mut egui::Ui) {
        let work_start = Instant::now();
        let ctx = ui.ctx().clone();
        if self.first_frame_ms.is_none() {
            self.first_frame_ms = platform::page_time_ms();
        }
        self.frames.tick(self.runner.status == Status::Running && !self.show_results);
        self.sync_hash();
        platform::read_dropped_files(&ctx, &self.picker);
        for (name, bytes) in self.picker.take() {
            match bytes {
                Ok(bytes) => self.receive(&name, &bytes),
                Err(e) => self.notify(Notice::Error(format!("reading {name}: {e}"))),
            }
        }
        for (name, bytes) in self.results_picker.take() {
            match bytes {
                Ok(bytes) => self.open_results(ResultsSource::File(name), &bytes),
                Err(e) => self.refuse_results(&name, &e.to_string()),
            }
        }
        if let Some(url) = self.wanted_url.take() {
            self.fetch_results(&ctx, url);
        }
        for (url, bytes) in self.fetcher.take() {
            let source = match self.fetching.take_if(|(wanted, _)| *wanted == url) {
                Some((_, source)) => source,
                None => ResultsSource::Url(url.clone()),
            };
            match bytes {
                Ok(bytes) => self.open_results(source, &bytes),
                Err(e) => self.refuse_results(&url, &e.to_string()),
            }
        }
        if self.show_results {
            // The live demo waits, exactly as it was, until the view closes.
            self.results_frame(ui);
            platform::set_status(&self.status_json());
            return;
        }

        self.update_human(&ctx);
        let budget = if self.settings.fast_forward {
            let half_interval = Duration::from_secs_f32(0.5 * self.frames.last_interval.unwrap_or(0.0));
            half_interval.clamp(FAST_BUDGET, FAST_BUDGET_MAX)
        } else {
            BUDGET
        };
        let compute_start = Instant::now();
        self.frames.ticks +=
            self.runner.advance(budget, self.settings.steps_per_frame, self.settings.fast_forward) as u64;
        let compute = compute_start.elapsed().as_secs_f32();
        if let Some(e) = self.runner.new_error() {
            self.notify(Notice::Error(format!("The run stopped: {e}. Reset starts it again.")));
        }
        if self.runner.status == Status::Running {
            if self.runner.workers() > 0 && self.settings.fast_forward {
                ctx.request_repaint_after(self.fast_forward_redraw());
            } else {
                ctx.request_repaint();
            }
        } else {
            self.redraw_delay = Duration::ZERO;
        }

        egui::Panel::top("top").show(ui, |ui| self.top_bar_ui(ui));
        egui::Panel::left("side").resizable(true).default_size(300.0).show(ui, |ui| self.side_panel_ui(ui));
        egui::Panel::right("plots").resizable(true).default_size(420.0).show(ui, |ui| self.plots_ui(ui));
        egui::CentralPanel::default().show(ui, |ui| self.scene_ui(ui));

        let s = self.runner.focused();
        let title = format!(
            "tawdi · {} · {} · {} {}/{}",
            self.runner.config.task.name(),
            s.learner().method().name(),
            self.runner.status.name(),
            self.runner.completed_iterations(),
            self.runner.iterations()
        );
        if title != self.title {
            platform::set_title(&ctx, &title);
            self.title = title;
        }
        platform::set_status(&self.status_json());
        if self.runner.status == Status::Running {
            self.frames.push_work(work_start.elapsed().as_secs_f32(), compute, self.runner.training());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::{Method, TaskKind};

    fn small_app(task: TaskKind, compare: bool) -> TawdiApp {
        let run = RunConfig {
            compare,
            ..RunConfig::for_task(task).with(&tawdi::parameter::ITERATIONS, 2).with(&tawdi::parameter::EPOCHS, 3)
        };
        TawdiApp::with_settings(Settings { run, fast_forward: true, ..Default::default() })
    }

    fn frame(ctx: &egui::Context, app: &mut TawdiApp) -> egui::FullOutput {
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(1400.0, 860.0))),
            ..Default::default()
        };
        let mut out = ctx.run_ui(input, |ui| app.frame_ui(ui));
        out.textures_delta.clear(); // no renderer here
        out
    }

    #[test]
    fn every_task_draws_and_runs_to_the_end_headless() {
        for task in TaskKind::ALL {
            for compare in [false, true] {
                if compare && *task == TaskKind::Excavation {
                    continue; // seven excavation runs: too slow for a unit test
                }
                let ctx = egui::Context::default();
                let mut app = small_app(*task, compare);
                let out = frame(&ctx, &mut app);
                assert!(!out.shapes.is_empty());
                app.runner.run();
                let mut frames = 0;
                while app.runner.status == Status::Running && frames < 20_000 {
                    frame(&ctx, &mut app);
                    frames += 1;
                }
                assert_eq!(
                    app.runner.status,
                    Status::Finished,
                    "{} compare={compare} after {frames} frames",
                    task.name()
                );
                let status: serde_json::Value = serde_json::from_str(&app.status_json()).unwrap();
                assert_eq!(status["iteration"], 2);
                assert_eq!(status["status"], "finished");
                assert!(status["last_test_achievement"].is_number());
                // The finished state draws too.
                assert!(!frame(&ctx, &mut app).shapes.is_empty());
            }
        }
    }

    #[test]
    fn bad_or_foreign_files_keep_the_state() {
        let mut app = small_app(TaskKind::Reaching, false);
        app.runner.step_iteration();
        while app.runner.status == Status::Running {
            app.runner.advance(Duration::from_millis(50), 1000, true);
        }
        let before = app.runner.focused().learner().dataset().clone();
        let policy_before = app.runner.focused().learner().policy().cloned();
        let dataset_text = before.to_jsonl().unwrap();
        let policy_bytes = policy_before.as_ref().unwrap().to_safetensors();

        for (name, bytes) in [
            ("garbage.jsonl", b"{not json".to_vec()),
            ("empty.jsonl", Vec::new()),
            ("cut.jsonl", dataset_text.as_bytes()[..dataset_text.len() / 2].to_vec()),
            ("garbage.safetensors", vec![7u8; 40]),
            ("cut.safetensors", policy_bytes[..policy_bytes.len() / 2].to_vec()),
        ] {
            app.import(name, &bytes);
            let notice = app.message.clone().unwrap();
            assert!(notice.is_error(), "{name}: {notice}");
            assert_eq!(app.runner.focused().learner().dataset(), &before, "{name}");
            assert_eq!(app.runner.focused().learner().policy(), policy_before.as_ref(), "{name}");
        }

        // A reaching data set is foreign to the excavation task.
        let mut other = small_app(TaskKind::Excavation, false);
        let n = other.runner.focused().learner().dataset().len();
        other.import("reaching.jsonl", dataset_text.as_bytes());
        assert!(other.message.clone().unwrap().is_error());
        assert_eq!(other.runner.focused().learner().dataset().len(), n);
        other.import("reaching.safetensors", &policy_bytes);
        assert!(other.message.clone().unwrap().is_error());
        assert!(other.runner.focused().learner().policy().is_none());

        // Our own files load back.
        let mut fresh = small_app(TaskKind::Reaching, false);
        fresh.import("mine.jsonl", dataset_text.as_bytes());
        assert!(!fresh.message.clone().unwrap().is_error(), "{:?}", fresh.message);
        assert_eq!(fresh.runner.focused().learner().dataset().len(), before.len());
        fresh.import("mine.safetensors", &policy_bytes);
        assert!(!fresh.message.clone().unwrap().is_error(), "{:?}", fresh.message);
        assert_eq!(fresh.runner.focused().learner().policy(), policy_before.as_ref());
    }

    /// What the live run is: its configuration, status and every number so far.
    fn live_state(app: &TawdiApp) -> (RunConfig, Status, usize, usize, Vec<tawdi::alg1::IterationRecord>) {
        let s = app.runner.focused();
        (
            app.runner.config.clone(),
            app.runner.status,
            app.runner.completed_iterations(),
            s.learner().dataset().len(),
            s.learner().history().to_vec(),
        )
    }

    #[test]
    fn the_results_view_shows_a_reproduction_and_closing_it_returns_to_the_live_run_as_it_was() {
        let ctx = egui::Context::default();
        // Watchable speed, so that the run is still going after a frame.
        let run = RunConfig::for_task(TaskKind::Reaching)
            .with(&tawdi::parameter::ITERATIONS, 3)
            .with(&tawdi::parameter::EPOCHS, 50);
        let mut app = TawdiApp::with_settings(Settings { run, steps_per_frame: 1, ..Default::default() });
        app.runner.run();
        frame(&ctx, &mut app);
        let before = live_state(&app);
        let ticks = app.frames.ticks;
        assert_eq!(before.1, Status::Running);
        let example = &crate::examples::EXAMPLES[1];
        app.open_example(&ctx, example);
        assert!(!app.show_results && app.fetching.is_some(), "fetched, shown when it arrives");
        frame(&ctx, &mut app);
        assert!(app.show_results && app.results_error.is_none() && app.fetching.is_none());
        for _ in 0..5 {
            let out = frame(&ctx, &mut app);
            assert!(!out.shapes.is_empty());
        }
        assert_eq!((live_state(&app), app.frames.ticks), (before.clone(), ticks), "the live run waits");
        let status: serde_json::Value = serde_json::from_str(&app.status_json()).unwrap();
        let parsed: tawdi::experiment::Results = serde_json::from_str(&example.committed_json()).unwrap();
        assert_eq!(status["results"]["task"], parsed.task);
        assert_eq!(status["results"]["findings"], serde_json::to_value(tawdi_research::findings(&parsed)).unwrap());
        assert_eq!(status["results"]["source"], "docs/results/excavation/results.json (committed example)");
        // Back to the live demo: it goes on from where it was.
        app.show_results = false;
        let status: serde_json::Value = serde_json::from_str(&app.status_json()).unwrap();
        assert!(status["results"].is_null(), "{status}");
        assert_eq!((live_state(&app), app.frames.ticks), (before, ticks));
        frame(&ctx, &mut app);
        assert!(app.frames.ticks > ticks, "the live run goes on");
    }

    #[test]
    fn a_bad_or_foreign_results_file_leaves_the_results_shown() {
        let mut app = small_app(TaskKind::Reaching, false);
        let ctx = egui::Context::default();
        let example = &crate::examples::EXAMPLES[0];
        app.open_example(&ctx, example);
        frame(&ctx, &mut app);
        let shown = app.results.as_ref().unwrap().view.clone();
        let live = live_state(&app);
        let sigma = br#"{ "format": "tawdi-sigma", "iteration": 1, "sigma": [[0.1]], "trace": 0.1 }"#;
        let json = example.committed_json();
        let cut = &json.as_bytes()[..1000];
        for (name, bytes) in [("sigma.json", &sigma[..]), ("cut.json", cut), ("empty.json", b""), ("x.json", b"{}")] {
            app.receive(name, bytes);
            let error = app.results_error.clone().unwrap_or_else(|| panic!("{name}: no error"));
            assert!(error.starts_with(&format!("{name} was not opened: it is ")), "{error}");
            assert!(error.ends_with("; the results shown stay."), "{error}");
            assert_eq!(app.message, Some(Notice::Error(error)), "{name}");
            assert_eq!(app.results.as_ref().unwrap().view, shown, "{name}");
            assert!(app.show_results);
            assert_eq!(live_state(&app), live, "{name}");
        }
        // A URL of another site is refused before anything is fetched.
        app.fetch_results(&ctx, "https://example.com/results.json".into());
        assert!(app.fetching.is_none());
        assert!(app.results_error.as_deref().unwrap().contains("is on another site"), "{:?}", app.results_error);
        assert_eq!(app.results.as_ref().unwrap().view, shown);
        // A good file replaces the shown one and clears the error.
        app.receive("excavation.json", crate::examples::EXAMPLES[1].committed_json().as_bytes());
        assert_eq!(app.results.as_ref().unwrap().view.task, TaskKind::Excavation);
        assert!(app.results_error.is_none());
    }

    #[test]
    fn with_the_results_view_closed_a_foreign_json_changes_nothing_and_a_data_set_still_imports() {
        let mut app = small_app(TaskKind::Reaching, false);
        app.receive("sigma.json", br#"{ "format": "tawdi-sigma", "sigma": [[0.1]] }"#);
        assert!(!app.show_results && app.results.is_none());
        assert!(app.results_error.as_deref().unwrap().ends_with("; nothing changed."), "{:?}", app.results_error);
        // A data set, even one named .json, joins the live run.
        let mut other = small_app(TaskKind::Reaching, false);
        other.runner.step_iteration();
        while other.runner.status == Status::Running {
            other.runner.advance(Duration::from_millis(50), 1000, true);
        }
        let text = other.runner.focused().learner().dataset().to_jsonl().unwrap();
        app.receive("demo.json", text.as_bytes());
        assert!(!app.show_results);
        assert_eq!(app.runner.focused().learner().dataset().len(), other.runner.focused().learner().dataset().len());
    }

    #[test]
    fn a_hash_change_restarts_the_run_it_describes() {
        let mut app = small_app(TaskKind::Reaching, false);
        let wanted = RunConfig { seed: 42, method: Method::DartAll, ..app.settings.run.clone() };
        // What sync_hash does when the URL changes (natively there is no URL).
        let (run, go, problems) = RunConfig::from_hash(&format!("#{}", wanted.to_hash(true)), &app.settings.run);
        assert!(problems.is_empty() && go);
        app.settings.run = run;
        app.reset();
        app.runner.run();
        assert_eq!(app.runner.config, wanted);
        assert_eq!(app.runner.focused().learner().method(), Method::DartAll);
        assert_eq!(app.runner.status, Status::Running);
    }

    /// Prints the native cost of one frame of the UI code (layout, scene,
    /// plots; no rendering), idle and with a finished run on screen.
    /// `cargo test -p tawdi-app --release -- --ignored --nocapture frame_cost`
    #[test]
    #[ignore = "a measurement, not a check"]
    fn frame_cost() {
        for task in TaskKind::ALL {
            let ctx = egui::Context::default();
            let mut app = small_app(*task, true);
            let time = |app: &mut TawdiApp| {
                let mut v: Vec<f64> = (0..60)
                    .map(|_| {
                        let t = Instant::now();
                        frame(&ctx, app);
                        t.elapsed().as_secs_f64() * 1000.0
                    })
                    .collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let idle = time(&mut app);
            app.runner.run();
            while app.runner.status == Status::Running {
                app.runner.advance(Duration::from_millis(100), 1000, true);
            }
            let done = time(&mut app);
            println!(
                "{}: frame code {idle:.2} ms idle, {done:.2} ms with a finished compare run (medians of 60)",
                task.name()
            );
        }
    }
}
