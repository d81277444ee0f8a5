//! Soil stripping with a 2-D excavator: machine, soil particles, surface
//! profile, dump bin and moved mass.

use eframe::egui::{self, Color32, Pos2, Rect, Stroke, pos2, vec2};
use tawdi::TaskKind;
use tawdi::excavation::Excavation;
use tawdi::task::Task;

use super::{Actor, HumanInput, SCENE_BACKGROUND, Scene, TaskView, ellipse_axes, ellipse_points, source_color};

const SOIL: Color32 = Color32::from_rgb(176, 132, 80);
const GROUND: Color32 = Color32::from_rgb(70, 58, 46);
const MACHINE: Color32 = Color32::from_rgb(235, 180, 40);
/// Height of the Σ inset, in the strip below the world.
const INSET_HEIGHT: f32 = 96.0;

pub struct ExcavationView;

impl TaskView for ExcavationView {
    fn kind(&self) -> TaskKind {
        TaskKind::Excavation
    }

    fn description(&self) -> &'static str {
        "Strip the soil from the pit with three scoops and dump it into the bin. The optimal demonstrator digs \
         about 1 m deep, the sub-optimal one only 0.3 m. Achievement R = soil mass in the bin (kg). The pit \
         floor is hard and the soil slows the bucket; digging deeper than the dangerous depth of 1.5 m is \
         not scored but counted as a violation (below the plots)."
    }

    fn controls_help(&self) -> &'static str {
        "W/S or ↑/↓: arm · I/K: boom · A/D, ←/→ or J/L: bucket (gamepad: left stick y arm, right stick y boom, \
         x axes bucket). The episode lasts 60 s."
    }

    fn human_slowdown(&self) -> f64 {
        1.0
    }

    fn human_action(&self, task: &dyn Task, input: &HumanInput) -> Vec<f32> {
        let limits = task.info().action_limits();
        let bucket = (input.axes[0] + input.axes[2]).clamp(-1.0, 1.0);
        vec![input.axes[3] * limits[0], input.axes[1] * limits[1], bucket * limits[2]]
    }

    fn scene_ui(&self, ui: &mut egui::Ui, scene: &Scene<'_>) {
        let Some(task) = scene.task.as_any().downcast_ref::<Excavation>() else {
            ui.label("(not an excavation task)");
            return;
        };
        let (response, scene_painter) = ui.allocate_painter(ui.available_size(), egui::Sense::hover());
        let rect = response.rect;
        scene_painter.rect_filled(rect, 4.0, SCENE_BACKGROUND);
        // The world between the caption and a strip of its own for the Σ
        // inset and the status lines, clipped, so that the machine (which
        // can rise above the world window) never covers them.
        let strip = Rect::from_min_max(pos2(rect.left(), rect.bottom() - INSET_HEIGHT - 12.0), rect.max);
        let view = Rect::from_min_max(rect.min + vec2(0.0, 34.0), pos2(rect.right(), strip.top()));
        let painter = scene_painter.with_clip_rect(view.intersect(scene_painter.clip_rect()));
        let world = Rect::from_min_max(pos2(-1.8, -3.3), pos2(10.2, 5.4));
        let scale = (view.width() / world.width()).min(view.height() / world.height());
        let origin = view.center() - vec2(world.center().x, -world.center().y) * scale;
        let to_screen = |p: [f64; 2]| -> Pos2 { origin + vec2(p[0] as f32, -(p[1] as f32)) * scale };
        let p = &task.params;

        // Ground: the bench on both sides of the pit, and below the pit floor.
        let bottom = world.min.y as f64;
        let floor = p.pit_floor();
        for r in [
            [world.min.x as f64, bottom, p.pit_extent()[0], 0.0],
            [p.pit_extent()[1], bottom, world.max.x as f64, 0.0],
            [p.pit_extent()[0], bottom, p.pit_extent()[1], floor],
        ] {
            painter.rect_filled(Rect::from_two_pos(to_screen([r[0], r[1]]), to_screen([r[2], r[3]])), 0.0, GROUND);
        }
        let ground: Vec<Pos2> = task.ground_outline().into_iter().map(to_screen).collect();
        painter.add(egui::Shape::line(ground, Stroke::new(1.5, Color32::from_gray(150))));
        // The dangerous depth.
        let danger = p.soil_surface - p.dangerous_depth;
        painter.add(egui::Shape::dashed_line(
            &[to_screen([p.pit_x[0], danger]), to_screen([p.pit_x[1], danger])],
            Stroke::new(1.0, Color32::from_rgb(240, 80, 80)),
            6.0,
            4.0,
        ));
        // Bin and its mass sensor area.
        for w in task.bin_walls() {
            painter.rect_filled(
                Rect::from_two_pos(to_screen([w[0], w[1]]), to_screen([w[2], w[3]])),
                0.0,
                Color32::from_gray(140),
            );
        }
        let d = task.dump_area();
        painter.rect_stroke(
            Rect::from_two_pos(to_screen([d[0], d[1]]), to_screen([d[2], d[3]])),
            0.0,
            Stroke::new(1.0, Color32::from_rgb(60, 170, 90)),
            egui::StrokeKind::Middle,
        );
        // Soil particles and the observed surface profile.
        let r = task.particle_radius() as f32 * scale;
        for c in task.particle_positions() {
            painter.circle_filled(to_screen(c), r.max(1.0), SOIL);
        }
        let profile: Vec<Pos2> =
            task.surface_columns().iter().zip(task.surface_heights()).map(|(x, h)| to_screen([*x, h])).collect();
        painter.add(egui::Shape::line(profile, Stroke::new(2.0, Color32::from_rgb(255, 230, 120))));

        // Bucket-tip paths (the core's plot projection): collected
        // demonstrations (faded by weight), tests.
        let project = self.kind().info().plane.project;
        let tip_path = |obs: &[f32], dim: usize| -> Vec<Pos2> {
            obs.chunks(dim).map(project).filter(|t| t[0].is_finite()).map(to_screen).collect()
        };
        for n in scene.draw_order() {
            let tau = &scene.dataset.trajectories[n];
            let (alpha, width) = scene.emphasis(n);
            let color = source_color(&tau.header.demonstrator).gamma_multiply(alpha);
            painter
                .add(egui::Shape::line(tip_path(&tau.obs, tau.header.obs_dim), Stroke::new(1.0 + 0.7 * width, color)));
        }
        // The latest tests, translucent: there are many, and they overlap.
        for tau in scene.tests {
            painter.add(egui::Shape::line(
                tip_path(&tau.obs, tau.header.obs_dim),
                Stroke::new(1.2, Color32::from_rgb(90, 160, 255).gamma_multiply(0.55)),
            ));
        }
        if let Some((tau, actor)) = scene.current {
            let color = match actor {
                Actor::Demonstrator => source_color(&tau.header.demonstrator),
                Actor::Human => source_color(crate::human::NAME),
                Actor::Learner | Actor::Test => Color32::from_rgb(130, 190, 255),
            };
            painter.add(egui::Shape::line(tip_path(&tau.obs, tau.header.obs_dim), Stroke::new(2.5, color)));
        }

        // The machine.
        let m = task.machine_outline();
        let cab: Vec<Pos2> = m.cab.iter().copied().map(to_screen).collect();
        painter.add(egui::Shape::convex_polygon(
            cab,
            Color32::from_rgb(90, 90, 100),
            Stroke::new(1.0, Color32::from_gray(40)),
        ));
        for (seg, radius) in [(m.boom, m.link_radii[0]), (m.arm, m.link_radii[1])] {
            painter.line_segment(
                [to_screen(seg[0]), to_screen(seg[1])],
                Stroke::new((2.0 * radius as f32 * scale).max(3.0), MACHINE),
            );
            painter.circle_filled(to_screen(seg[0]), 4.0, Color32::from_gray(40));
        }
        let bucket: Vec<Pos2> = m.bucket.iter().copied().map(to_screen).collect();
        painter.add(egui::Shape::closed_line(bucket, Stroke::new(3.0, MACHINE)));

        let painter = scene_painter;
        self.sigma_inset_ui(&painter, strip, scene);

        let text = format!(
            "t = {:.1} / {:.0} s\nmoved soil {:.0} kg   R = {:.0}\ndeepest cut {:.2} m{}",
            task.t() as f64 * p.dt,
            p.horizon as f64 * p.dt,
            task.moved_mass(),
            task.achievement(),
            task.max_depth(),
            if task.dangerous_depth_reached() { " (beyond 1.5 m!)" } else { "" },
        );
        painter.text(
            strip.left_top() + vec2(8.0, 8.0),
            egui::Align2::LEFT_TOP,
            text,
            egui::FontId::monospace(12.0),
            Color32::from_gray(220),
        );
        let legend = "bucket-tip paths — green: optimal demo · orange: sub-optimal · purple: human · blue: learned policy tests\n\
                      faded: little weight · yellow: observed soil surface · red dashes: dangerous depth · green box: bin sensor";
        painter.text(
            rect.left_top() + vec2(8.0, 6.0),
            egui::Align2::LEFT_TOP,
            legend,
            egui::FontId::proportional(12.0),
            Color32::from_gray(200),
        );
    }
}

impl ExcavationView {
    /// The demonstrator's joint-velocity command with ±σ whiskers per joint,
    /// and the Σ ellipse of (boom, arm).
    fn sigma_inset_ui(&self, painter: &egui::Painter, strip: Rect, scene: &Scene<'_>) {
        let inset = Rect::from_min_size(strip.right_top() + vec2(-300.0, 4.0), vec2(292.0, INSET_HEIGHT));
        painter.rect_filled(inset, 4.0, Color32::from_black_alpha(120));
        painter.text(
            inset.left_top() + vec2(6.0, 4.0),
            egui::Align2::LEFT_TOP,
            "action a^D ± √Σ_ii (rad/s)",
            egui::FontId::proportional(11.0),
            Color32::from_gray(220),
        );
        let label = scene
            .current
            .filter(|(_, a)| matches!(a, Actor::Demonstrator | Actor::Human))
            .and_then(|(tau, _)| (!tau.is_empty()).then(|| tau.label_at(tau.len() - 1).to_vec()));
        let zero = inset.left_center().x + 95.0;
        let per_unit = 70.0;
        for (i, name) in ["boom", "arm", "bucket"].iter().enumerate() {
            let y = inset.top() + 30.0 + 20.0 * i as f32;
            painter.text(
                pos2(inset.left() + 6.0, y),
                egui::Align2::LEFT_CENTER,
                *name,
                egui::FontId::proportional(11.0),
                Color32::from_gray(200),
            );
            painter.line_segment([pos2(zero, y - 6.0), pos2(zero, y + 6.0)], Stroke::new(1.0, Color32::from_gray(120)));
            let a = label.as_ref().map_or(0.0, |l| l.get(i).copied().unwrap_or(0.0));
            let tip = zero + a * per_unit;
            painter.line_segment([pos2(zero, y), pos2(tip, y)], Stroke::new(4.0, Color32::WHITE));
            let s = scene.sigma.get(i, i).max(0.0).sqrt() as f32 * per_unit;
            if s > 0.0 {
                painter.line_segment(
                    [pos2(tip - s, y), pos2(tip + s, y)],
                    Stroke::new(1.5, Color32::from_rgb(240, 80, 80)),
                );
            }
        }
        // The (boom, arm) ellipse on the right, clipped to the inset.
        let (r1, r2, angle) = ellipse_axes(&scene.sigma, 0, 1);
        let c = pos2(inset.right() - 52.0, inset.center().y + 6.0);
        if r1 > 0.0 {
            let pts = ellipse_points(c, r1 as f32 * per_unit, r2 as f32 * per_unit, angle as f32, true);
            painter
                .with_clip_rect(inset)
                .add(egui::Shape::closed_line(pts, Stroke::new(1.5, Color32::from_rgb(240, 80, 80))));
        }
        painter.text(
            pos2(c.x, inset.top() + 4.0),
            egui::Align2::CENTER_TOP,
            format!("Σ (boom, arm)\ntr Σ = {:.4}", scene.sigma.trace()),
            egui::FontId::proportional(10.0),
            Color32::from_gray(200),
        );
    }
}
