//! One view per task: how to build its scenario from the UI's settings, how
//! to draw it, and how a human drives it. One task per file.

use eframe::egui;
use tawdi::TaskKind;
use tawdi::alg1::{Phase, Session};
use tawdi::dataset::{Dataset, Trajectory};
use tawdi::linalg::Matrix;
use tawdi::task::{Scenario, Task};

pub mod excavation;
pub mod plane;
pub mod reaching;

/// What a scene shows in one frame.
pub struct Scene<'a> {
    /// The task in its current state (the agent's pose).
    pub task: &'a dyn Task,
    /// The episode in progress, if any, and who is acting in it.
    pub current: Option<(&'a Trajectory, Actor)>,
    /// Every trajectory collected so far.
    pub dataset: &'a Dataset,
    /// The weight of each trajectory of `dataset` in the latest policy update,
    /// normalised so that the largest is 1 (missing: not yet weighted).
    pub weights: Vec<f64>,
    /// The latest test rollouts of the learned policy.
    pub tests: &'a [Trajectory],
    /// Σ injected into the demonstrator's actions right now.
    pub sigma: Matrix,
    /// Draw every iteration's demonstrations strongly, not only the latest.
    pub show_all_iterations: bool,
}

/// Who acts in the episode being drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actor {
    Demonstrator,
    Learner,
    Test,
    Human,
}

impl<'a> Scene<'a> {
    /// The scene of a session: its task and current episode.
    pub fn of_session(session: &'a Session) -> Self {
        let current = match &session.phase {
            Phase::Collect { episode, .. } => Some((
                &episode.trajectory,
                if episode.kind == tawdi::alg1::EpisodeKind::Demonstration {
                    Actor::Demonstrator
                } else {
                    Actor::Learner
                },
            )),
            Phase::Test { episode, .. } => Some((&episode.trajectory, Actor::Test)),
            _ => None,
        };
        let weights = match session.learner().history().last() {
            Some(rec) => {
                let max = rec.policy_weights.iter().copied().fold(0.0, f64::max);
                rec.policy_weights.iter().map(|w| if max > 0.0 { w / max } else { 0.0 }).collect()
            }
            None => Vec::new(),
        };
        Scene {
            task: session.scenario.task.as_ref(),
            current,
            dataset: session.learner().dataset(),
            weights,
            tests: &session.last_tests,
            sigma: session.collection_disturbance().sigma,
            show_all_iterations: false,
        }
    }

    /// The iteration whose demonstrations are drawn strongly: the latest one
    /// collected.
    pub fn latest_iteration(&self) -> Option<usize> {
        self.dataset.trajectories.iter().map(|t| t.header.iteration).max()
    }

    /// The order to draw the collected trajectories in: older iterations
    /// first, the latest one's on top.
    pub fn draw_order(&self) -> Vec<usize> {
        let latest = self.latest_iteration();
        let mut order: Vec<usize> = (0..self.dataset.len()).collect();
        order.sort_by_key(|n| Some(self.dataset.trajectories[*n].header.iteration) == latest);
        order
    }

    /// How strongly to draw collected trajectory `n`: its weight (largest 1)
    /// for the latest iteration's ones, faint for older ones unless all are
    /// shown. Returns (opacity, extra line width).
    pub fn emphasis(&self, n: usize) -> (f32, f32) {
        let w = self.weights.get(n).copied().unwrap_or(0.5) as f32;
        let latest = self.latest_iteration();
        let old = self.dataset.trajectories.get(n).is_some_and(|t| Some(t.header.iteration) != latest);
        if old && !self.show_all_iterations {
            (0.06 + 0.12 * w, 0.0)
        } else {
            ((0.15 + 0.85 * w).clamp(0.0, 1.0), 1.5 * w)
        }
    }
}

/// A human's stick input: up to four axes in `[-1, 1]` (left stick x, y;
/// right stick x, y), from the keyboard or a gamepad. `y` is up-positive.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HumanInput {
    pub axes: [f32; 4],
}

/// A task as the app shows it.
pub trait TaskView {
    fn kind(&self) -> TaskKind;
    /// The demonstration noise σ the core's scenario uses
    /// ([`TaskKind::demonstration_noise`]).
    fn default_support_noise(&self) -> f64 {
        self.kind().demonstration_noise()
    }
    /// The scenario, with the demonstrators' noise set to σ (`None`: the
    /// core's defaults; the core's registry maps σ onto each task,
    /// [`TaskKind::scenario_with_noise`]).
    fn scenario(&self, support_noise: Option<f64>) -> Scenario {
        self.kind().scenario_with_noise(support_noise)
    }
    /// A line for the student: what the task is and what "achievement" means.
    fn description(&self) -> &'static str;
    /// Which keys / sticks do what.
    fn controls_help(&self) -> &'static str;
    /// Real seconds per simulated second when a human drives.
    fn human_slowdown(&self) -> f64 {
        2.0
    }
    /// The action for a human's input.
    fn human_action(&self, task: &dyn Task, input: &HumanInput) -> Vec<f32>;
    /// Draw the scene into the available space.
    fn scene_ui(&self, ui: &mut egui::Ui, scene: &Scene<'_>);
}

/// The view of a task: the one place in the app that lists the tasks with a
/// view of their own; any other is drawn in its plane ([`plane::PlaneView`]).
/// Sizes, timing, limits and defaults come from the core's registry
/// ([`TaskKind::info`]).
pub fn view_for(kind: TaskKind) -> Box<dyn TaskView> {
    match kind {
        TaskKind::Reaching => Box::new(reaching::ReachingView),
        TaskKind::Excavation => Box::new(excavation::ExcavationView),
        other => Box::new(plane::PlaneView(other)),
    }
}

/// Every scene paints this background first (the end-to-end test looks for it).
pub const SCENE_BACKGROUND: egui::Color32 = egui::Color32::from_rgb(24, 28, 36);

/// Colour of a trajectory by where it came from.
pub fn source_color(demonstrator: &str) -> egui::Color32 {
    match tawdi::DemonstratorRole::from_name(demonstrator) {
        Some(tawdi::DemonstratorRole::Optimal) => egui::Color32::from_rgb(60, 170, 90),
        Some(tawdi::DemonstratorRole::SubOptimal) => egui::Color32::from_rgb(230, 140, 40),
        None if demonstrator == crate::human::NAME => egui::Color32::from_rgb(170, 90, 220),
        None => egui::Color32::from_rgb(90, 140, 230),
    }
}

/// Semi-axes and angle of the 1-σ ellipse of a 2×2 covariance.
pub fn ellipse_axes(sigma: &Matrix, i: usize, j: usize) -> (f64, f64, f64) {
    let (a, b, d) = (sigma.get(i, i), 0.5 * (sigma.get(i, j) + sigma.get(j, i)), sigma.get(j, j));
    let mean = 0.5 * (a + d);
    let diff = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = ((mean + diff).max(0.0), (mean - diff).max(0.0));
    let angle = 0.5 * (2.0 * b).atan2(a - d);
    (l1.sqrt(), l2.sqrt(), angle)
}

/// Points of an ellipse with semi-axes `(r1, r2)` rotated by `angle`.
pub fn ellipse_points(center: egui::Pos2, r1: f32, r2: f32, angle: f32, flip_y: bool) -> Vec<egui::Pos2> {
    let (s, c) = angle.sin_cos();
    (0..48)
        .map(|n| {
            let t = n as f32 / 48.0 * std::f32::consts::TAU;
            let (x, y) = (r1 * t.cos(), r2 * t.sin());
            let (dx, dy) = (c * x - s * y, s * x + c * y);
            center + egui::vec2(dx, if flip_y { -dy } else { dy })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_latest_iterations_demonstrations_are_drawn_strongly() {
        let config = crate::settings::RunConfig::default()
            .with(&tawdi::parameter::ITERATIONS, 3)
            .with(&tawdi::parameter::EPOCHS, 2);
        let mut runner = crate::runner::Runner::new(config);
        runner.run();
        while runner.status == crate::runner::Status::Running {
            runner.advance(web_time::Duration::from_millis(50), 1000, true);
        }
        let mut scene = Scene::of_session(runner.focused());
        assert_eq!(scene.latest_iteration(), Some(2));
        let strong = |scene: &Scene<'_>, n: usize| scene.emphasis(n).0;
        for (n, tau) in scene.dataset.trajectories.iter().enumerate() {
            let alpha = strong(&scene, n);
            if tau.header.iteration == 2 {
                assert!(alpha >= 0.15, "τ{n} of the latest iteration: {alpha}");
            } else {
                assert!(alpha <= 0.18, "τ{n} of iteration {}: {alpha}", tau.header.iteration);
            }
        }
        // The toggle draws every iteration by its weight alone.
        scene.show_all_iterations = true;
        assert!((0..scene.dataset.len()).all(|n| strong(&scene, n) >= 0.15));
    }

    #[test]
    fn every_task_has_a_view_of_its_own_kind() {
        for &kind in TaskKind::ALL {
            assert_eq!(view_for(kind).kind(), kind);
            let run = crate::settings::RunConfig::for_task(kind);
            assert_eq!(run.real(&tawdi::parameter::TEMPERATURE), kind.info().defaults.temperature, "{kind}");
        }
    }

    #[test]
    fn ellipse_of_a_diagonal_covariance() {
        let m = Matrix::diagonal(&[4.0, 1.0]);
        let (r1, r2, a) = ellipse_axes(&m, 0, 1);
        assert!((r1 - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12 && a.abs() < 1e-12);
        let rot = Matrix::from_rows(&[vec![2.5, 1.5], vec![1.5, 2.5]]);
        let (r1, r2, a) = ellipse_axes(&rot, 0, 1);
        assert!((r1 - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        assert!((a - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    }
}
