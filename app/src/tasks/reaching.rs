//! The 2-D reaching task: a point mass, a goal, a laterally unstable plant.

use eframe::egui::{self, Color32, Pos2, Rect, Stroke, pos2, vec2};
use tawdi::TaskKind;
use tawdi::reaching::Reaching;
use tawdi::task::Task;

use super::{Actor, HumanInput, SCENE_BACKGROUND, Scene, TaskView, ellipse_axes, ellipse_points, source_color};

/// Metres of arrow per m/s of action, for the demonstrator's action and Σ.
const ACTION_SCALE: f32 = 0.25;

pub struct ReachingView;

impl TaskView for ReachingView {
    fn kind(&self) -> TaskKind {
        TaskKind::Reaching
    }

    fn description(&self) -> &'static str {
        "Move the dot to the green goal. The plant is unstable sideways: any lateral error grows by itself, \
         so a policy that never saw how to recover drifts away. Achievement R = −(final distance to the goal), in metres."
    }

    fn controls_help(&self) -> &'static str {
        "Arrow keys or WASD (or the left stick of a gamepad): commanded velocity. Push back against the sideways drift!"
    }

    fn human_action(&self, task: &dyn Task, input: &HumanInput) -> Vec<f32> {
        let limits = task.info().action_limits();
        vec![input.axes[0] * limits[0], input.axes[1] * limits[1]]
    }

    fn scene_ui(&self, ui: &mut egui::Ui, scene: &Scene<'_>) {
        let Some(reaching) = scene.task.as_any().downcast_ref::<Reaching>() else {
            ui.label("(not a reaching task)");
            return;
        };
        let (response, painter) = ui.allocate_painter(ui.available_size(), egui::Sense::hover());
        let rect = response.rect;
        painter.rect_filled(rect, 4.0, SCENE_BACKGROUND);
        // World window: x ∈ [-0.4, 1.6] m, y ∈ [-0.9, 0.9] m, equal scales.
        let world = Rect::from_min_max(pos2(-0.4, -0.9), pos2(1.6, 0.9));
        let scale = (rect.width() / world.width()).min(rect.height() / world.height());
        let origin = rect.center() - vec2(world.center().x, -world.center().y) * scale;
        let to_screen = |x: f64, y: f64| -> Pos2 { origin + vec2(x as f32, -(y as f32)) * scale };

        // Grid every 0.5 m.
        let grid = Stroke::new(1.0, Color32::from_gray(45));
        for i in -2..=4 {
            let v = i as f64 * 0.5;
            painter.line_segment([to_screen(v, -0.9), to_screen(v, 0.9)], grid);
        }
        for i in -1..=1 {
            let v = i as f64 * 0.5;
            painter.line_segment([to_screen(-0.4, v), to_screen(1.6, v)], grid);
        }
        let params = &reaching.params;
        // Start region and goal (the circle is the BC*/DART* threshold).
        let s = params.start_noise;
        painter.rect_stroke(
            Rect::from_two_pos(
                to_screen(params.start[0] - s, params.start[1] - s),
                to_screen(params.start[0] + s, params.start[1] + s),
            ),
            0.0,
            Stroke::new(1.0, Color32::from_gray(110)),
            egui::StrokeKind::Middle,
        );
        let goal = to_screen(params.goal[0], params.goal[1]);
        painter.circle_stroke(goal, 0.1 * scale, Stroke::new(1.0, Color32::from_rgb(60, 170, 90)));
        painter.circle_filled(goal, 5.0, Color32::from_rgb(60, 170, 90));

        // The point's path (the core's plot projection).
        let project = self.kind().info().plane.project;
        let path = |obs: &[f32], dim: usize| -> Vec<Pos2> {
            obs.chunks(dim).map(project).filter(|p| p[0].is_finite()).map(|[x, y]| to_screen(x, y)).collect()
        };
        // Collected demonstrations, faded by their weight; older iterations
        // faint (unless all are shown), drawn first.
        for n in scene.draw_order() {
            let tau = &scene.dataset.trajectories[n];
            let (alpha, width) = scene.emphasis(n);
            let color = source_color(&tau.header.demonstrator).gamma_multiply(alpha);
            painter.add(egui::Shape::line(path(&tau.obs, tau.header.obs_dim), Stroke::new(1.0 + width, color)));
        }
        // The learned policy's latest tests.
        for tau in scene.tests {
            let pts = path(&tau.obs, tau.header.obs_dim);
            let last = pts.last().copied();
            painter.add(egui::Shape::line(pts, Stroke::new(2.0, Color32::from_rgb(90, 160, 255))));
            if let Some(last) = last {
                painter.circle_filled(last, 3.0, Color32::from_rgb(90, 160, 255));
            }
        }
        // The episode in progress.
        let agent = to_screen(reaching.position[0], reaching.position[1]);
        if let Some((tau, actor)) = scene.current {
            let color = match actor {
                Actor::Demonstrator => source_color(&tau.header.demonstrator),
                Actor::Human => source_color(crate::human::NAME),
                Actor::Learner | Actor::Test => Color32::from_rgb(130, 190, 255),
            };
            let mut pts = path(&tau.obs, tau.header.obs_dim);
            pts.push(agent);
            painter.add(egui::Shape::line(pts, Stroke::new(3.0, color)));
            // The demonstrator's action a^D and the 1σ / 2σ ellipses of the
            // injected N(0, Σ) around it.
            if matches!(actor, Actor::Demonstrator | Actor::Human) && !tau.is_empty() {
                let a = tau.label_at(tau.len() - 1);
                let tip = agent + vec2(a[0], -a[1]) * ACTION_SCALE * scale;
                painter.arrow(agent, tip - agent, Stroke::new(2.0, Color32::WHITE));
                let (r1, r2, angle) = ellipse_axes(&scene.sigma, 0, 1);
                if r1 > 0.0 {
                    for k in [1.0, 2.0] {
                        let pts = ellipse_points(
                            tip,
                            k * r1 as f32 * ACTION_SCALE * scale,
                            k * r2 as f32 * ACTION_SCALE * scale,
                            angle as f32,
                            true,
                        );
                        painter.add(egui::Shape::closed_line(pts, Stroke::new(1.5, Color32::from_rgb(240, 80, 80))));
                    }
                }
            }
        }
        painter.circle_filled(agent, 7.0, Color32::WHITE);

        let legend = "green: optimal demo · orange: sub-optimal demo · purple: human · blue: learned policy tests\n\
                      latest iteration strong, older faint · faded: little weight · white arrow: demonstrator's action · red: Σ (1σ, 2σ)";
        painter.text(
            rect.left_top() + vec2(8.0, 6.0),
            egui::Align2::LEFT_TOP,
            legend,
            egui::FontId::proportional(12.0),
            Color32::from_gray(200),
        );
        painter.text(
            rect.left_bottom() + vec2(8.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            format!(
                "t = {} / {}   distance to goal {:.3} m",
                reaching.t(),
                reaching.info().horizon,
                reaching.distance_to_goal()
            ),
            egui::FontId::monospace(12.0),
            Color32::from_gray(200),
        );
    }
}
