//! The view of a task without a view of its own: its states drawn in the
//! plane the core's registry gives it ([`tawdi::task::Plane`]), so that a new
//! task is its core module and its registry entry, and the app shows it.

use eframe::egui::{self, Color32, Pos2, Stroke, vec2};
use tawdi::TaskKind;
use tawdi::task::Task;

use super::{Actor, HumanInput, SCENE_BACKGROUND, Scene, TaskView, source_color};

/// Any task, drawn in its plane.
pub struct PlaneView(pub TaskKind);

impl TaskView for PlaneView {
    fn kind(&self) -> TaskKind {
        self.0
    }

    fn description(&self) -> &'static str {
        "A task drawn in its plane: the demonstrations, the learned policy's tests and the episode in progress. \
         Achievement R as the task defines it."
    }

    fn controls_help(&self) -> &'static str {
        "Arrow keys or WASD (or the sticks of a gamepad): one axis per action, at the actuator's limit."
    }

    fn human_action(&self, task: &dyn Task, input: &HumanInput) -> Vec<f32> {
        task.info()
            .action_limits()
            .iter()
            .zip(input.axes.iter().chain(std::iter::repeat(&0.0)))
            .map(|(l, a)| a * l)
            .collect()
    }

    fn scene_ui(&self, ui: &mut egui::Ui, scene: &Scene<'_>) {
        let plane = self.0.info().plane;
        let (response, painter) = ui.allocate_painter(ui.available_size(), egui::Sense::hover());
        let rect = response.rect;
        painter.rect_filled(rect, 4.0, SCENE_BACKGROUND);
        let path = |obs: &[f32], dim: usize| -> Vec<[f64; 2]> {
            obs.chunks(dim.max(1)).map(plane.project).filter(|p| p.iter().all(|v| v.is_finite())).collect()
        };
        let current: Vec<[f64; 2]> = scene.current.map_or_else(Vec::new, |(t, _)| path(&t.obs, t.header.obs_dim));
        let paths: Vec<Vec<[f64; 2]>> = scene
            .dataset
            .trajectories
            .iter()
            .chain(scene.tests)
            .map(|t| path(&t.obs, t.header.obs_dim))
            .chain([current.clone()])
            .collect();
        // The window: every point and landmark, with a margin, equal scales.
        let all = paths.iter().flatten().copied().chain(plane.marks.iter().map(|(p, _)| *p));
        let (lo, hi) = all.fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), p| {
            ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
        });
        if !(lo[0].is_finite() && lo[1].is_finite()) {
            return;
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-3) * 1.2;
        let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let scale = rect.width().min(rect.height()) / span as f32;
        let to_screen = |p: [f64; 2]| -> Pos2 {
            rect.center() + vec2((p[0] - centre[0]) as f32, -((p[1] - centre[1]) as f32)) * scale
        };
        let line = |pts: &[[f64; 2]]| pts.iter().map(|p| to_screen(*p)).collect::<Vec<_>>();
        for n in scene.draw_order() {
            let tau = &scene.dataset.trajectories[n];
            let (alpha, width) = scene.emphasis(n);
            let color = source_color(&tau.header.demonstrator).gamma_multiply(alpha);
            painter.add(egui::Shape::line(line(&paths[n]), Stroke::new(1.0 + width, color)));
        }
        for pts in &paths[scene.dataset.len()..paths.len() - 1] {
            painter.add(egui::Shape::line(line(pts), Stroke::new(2.0, Color32::from_rgb(90, 160, 255))));
        }
        if let Some((tau, actor)) = scene.current {
            let color = match actor {
                Actor::Demonstrator => source_color(&tau.header.demonstrator),
                Actor::Human => source_color(crate::human::NAME),
                Actor::Learner | Actor::Test => Color32::from_rgb(130, 190, 255),
            };
            painter.add(egui::Shape::line(line(&current), Stroke::new(3.0, color)));
            if let Some(p) = current.last() {
                painter.circle_filled(to_screen(*p), 6.0, Color32::WHITE);
            }
        }
        for (p, label) in &plane.marks {
            painter.circle_filled(to_screen(*p), 5.0, Color32::from_rgb(60, 170, 90));
            let at = to_screen(*p) + vec2(8.0, -8.0);
            painter.text(
                at,
                egui::Align2::LEFT_BOTTOM,
                *label,
                egui::FontId::proportional(12.0),
                Color32::from_gray(200),
            );
        }
        painter.text(
            rect.left_bottom() + vec2(8.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            format!("{} · {}   t = {} / {}", plane.x_label, plane.y_label, scene.task.t(), scene.task.info().horizon),
            egui::FontId::monospace(12.0),
            Color32::from_gray(200),
        );
    }
}
