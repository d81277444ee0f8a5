//! `render_mode="rgb_array"`: the app's scene of each task, drawn by a small
//! software rasteriser into an `H × W × 3` RGB image.
//!
//! The same world windows, colours and layers as the app's views
//! (`app/src/tasks/reaching.rs`, `app/src/tasks/excavation.rs`): reaching's
//! grid, start region, goal and threshold circle, the episode's path and the
//! point; the excavation's ground, pit floor, dangerous depth, dump bin and
//! its sensor area, soil particles, observed surface profile, the episode's
//! bucket-tip path and the machine. The app's text, legends and Σ insets are
//! left out (an image for a video, not a lesson).

use tawdi::TaskKind;
use tawdi::excavation::Excavation;
use tawdi::reaching::Reaching;

use crate::task::EnvTask;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// The scene's background (the app's `SCENE_BACKGROUND`).
pub const BACKGROUND: Rgb = [24, 28, 36];
/// The learner's path (the app's colour of a running policy).
pub const PATH: Rgb = [130, 190, 255];
/// The optimal demonstrator's green: the goal, the dump area.
pub const GREEN: Rgb = [60, 170, 90];
/// The excavation's soil.
pub const SOIL: Rgb = [176, 132, 80];
/// The excavation's hard ground.
pub const GROUND: Rgb = [70, 58, 46];
/// The excavator's boom, arm and bucket.
pub const MACHINE: Rgb = [235, 180, 40];
/// The dangerous depth's dashes and Σ's ellipses.
pub const RED: Rgb = [240, 80, 80];
/// The point of the reaching task.
pub const WHITE: Rgb = [255, 255, 255];

const fn gray(v: u8) -> Rgb {
    [v, v, v]
}

/// An RGB image, row-major, 3 bytes per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `height × width × 3` bytes.
    pub pixels: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `color`.
    pub fn new(width: usize, height: usize, color: Rgb) -> Self {
        let mut pixels = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            pixels.extend_from_slice(&color);
        }
        Self { width, height, pixels }
    }

    /// The colour at pixel `(x, y)`.
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        let i = 3 * (y * self.width + x);
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    fn set(&mut self, x: usize, y: usize, c: Rgb) {
        let i = 3 * (y * self.width + x);
        self.pixels[i..i + 3].copy_from_slice(&c);
    }

    /// Pixels whose centres lie in `[x0, x1] × [y0, y1]`, clipped.
    fn span(&self, x0: f32, x1: f32, y0: f32, y1: f32) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let clip = |v: f32, n: usize| -> usize { if v.is_nan() { 0 } else { v.clamp(0.0, n as f32) as usize } };
        let xs = clip((x0 - 0.5).ceil(), self.width)..clip((x1 - 0.5).floor() + 1.0, self.width);
        let ys = clip((y0 - 0.5).ceil(), self.height)..clip((y1 - 0.5).floor() + 1.0, self.height);
        (xs, ys)
    }

    /// Colour every pixel of the bounding box `[x0, x1] × [y0, y1]` whose
    /// centre `inside` accepts.
    fn fill_where(&mut self, bbox: [f32; 4], c: Rgb, inside: impl Fn(f32, f32) -> bool) {
        let [x0, y0, x1, y1] = bbox;
        let (xs, ys) = self.span(x0, x1, y0, y1);
        for y in ys {
            for x in xs.clone() {
                if inside(x as f32 + 0.5, y as f32 + 0.5) {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// A filled axis-aligned rectangle between two corners.
    pub fn fill_rect(&mut self, a: [f32; 2], b: [f32; 2], c: Rgb) {
        self.fill_where([a[0].min(b[0]), a[1].min(b[1]), a[0].max(b[0]), a[1].max(b[1])], c, |_, _| true);
    }

    /// A filled disc.
    pub fn fill_circle(&mut self, p: [f32; 2], r: f32, c: Rgb) {
        self.fill_where([p[0] - r, p[1] - r, p[0] + r, p[1] + r], c, |x, y| {
            (x - p[0]).powi(2) + (y - p[1]).powi(2) <= r * r
        });
    }

    /// A ring of line width `w` and radius `r`.
    pub fn stroke_circle(&mut self, p: [f32; 2], r: f32, w: f32, c: Rgb) {
        let (lo, hi) = ((r - 0.5 * w).max(0.0), r + 0.5 * w);
        self.fill_where([p[0] - hi, p[1] - hi, p[0] + hi, p[1] + hi], c, |x, y| {
            let d2 = (x - p[0]).powi(2) + (y - p[1]).powi(2);
            d2 >= lo * lo && d2 <= hi * hi
        });
    }

    /// A segment of width `w` with round caps.
    pub fn line(&mut self, a: [f32; 2], b: [f32; 2], w: f32, c: Rgb) {
        let h = 0.5 * w.max(1.0);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let bbox = [a[0].min(b[0]) - h, a[1].min(b[1]) - h, a[0].max(b[0]) + h, a[1].max(b[1]) + h];
        self.fill_where(bbox, c, |x, y| {
            let t = if len2 > 0.0 { (((x - a[0]) * dx + (y - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let (px, py) = (a[0] + t * dx - x, a[1] + t * dy - y);
            px * px + py * py <= h * h
        });
    }

    /// Segments through `points` (closed: back to the first).
    pub fn polyline(&mut self, points: &[[f32; 2]], w: f32, c: Rgb, closed: bool) {
        for s in points.windows(2) {
            self.line(s[0], s[1], w, c);
        }
        if closed && points.len() > 2 {
            self.line(points[points.len() - 1], points[0], w, c);
        }
    }

    /// A dashed segment: `on` pixels drawn, `off` pixels skipped.
    pub fn dashed_line(&mut self, a: [f32; 2], b: [f32; 2], w: f32, on: f32, off: f32, c: Rgb) {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let mut s = 0.0;
        while s < len {
            let e = (s + on).min(len);
            let at = |u: f32| [a[0] + (b[0] - a[0]) * u / len, a[1] + (b[1] - a[1]) * u / len];
            self.line(at(s), at(e), w, c);
            s += on + off;
        }
    }

    /// A filled simple polygon (even–odd rule).
    pub fn fill_polygon(&mut self, points: &[[f32; 2]], c: Rgb) {
        if points.len() < 3 {
            return;
        }
        let xs = points.iter().map(|p| p[0]);
        let ys = points.iter().map(|p| p[1]);
        let bbox = [
            xs.clone().fold(f32::MAX, f32::min),
            ys.clone().fold(f32::MAX, f32::min),
            xs.fold(f32::MIN, f32::max),
            ys.fold(f32::MIN, f32::max),
        ];
        self.fill_where(bbox, c, |x, y| {
            let mut inside = false;
            let mut j = points.len() - 1;
            for i in 0..points.len() {
                let (pi, pj) = (points[i], points[j]);
                if (pi[1] > y) != (pj[1] > y) && x < pj[0] + (y - pj[1]) * (pi[0] - pj[0]) / (pi[1] - pj[1]) {
                    inside = !inside;
                }
                j = i;
            }
            inside
        });
    }
}

/// World coordinates (m, `y` up) to pixels: the world window fitted into
/// the image with equal scales, centred (the app's `to_screen`).
#[derive(Clone, Copy, Debug)]
struct View {
    scale: f32,
    origin: [f32; 2],
}

impl View {
    fn fit(window: [f32; 4], width: usize, height: usize) -> Self {
        let [x0, y0, x1, y1] = window;
        let scale = (width as f32 / (x1 - x0)).min(height as f32 / (y1 - y0));
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        Self { scale, origin: [0.5 * width as f32 - cx * scale, 0.5 * height as f32 + cy * scale] }
    }

    fn px(&self, p: [f64; 2]) -> [f32; 2] {
        [self.origin[0] + p[0] as f32 * self.scale, self.origin[1] - p[1] as f32 * self.scale]
    }
}

/// The reaching task's world window `[x0, y0, x1, y1]` (m), the app's.
pub const REACHING_WINDOW: [f32; 4] = [-0.4, -0.9, 1.6, 0.9];
/// The excavation's world window (m), the app's.
pub const EXCAVATION_WINDOW: [f32; 4] = [-1.8, -3.3, 10.2, 5.4];

/// The scene of `env` as a `width × height` image.
pub fn render(env: &EnvTask, width: usize, height: usize) -> Canvas {
    let mut canvas = Canvas::new(width, height, BACKGROUND);
    // Pixel sizes of the app's strokes are for a window about 600 px wide.
    let px = (width.min(height * 4 / 3) as f32 / 600.0).max(0.5);
    let path: Vec<[f64; 2]> = env
        .path()
        .chunks(env.info().obs_dim)
        .map(env.info().plane.project)
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    match env.kind() {
        TaskKind::Reaching => {
            if let Some(task) = env.task().as_any().downcast_ref::<Reaching>() {
                reaching(&mut canvas, task, &path, px);
            }
        }
        TaskKind::Excavation => {
            if let Some(task) = env.task().as_any().downcast_ref::<Excavation>() {
                excavation(&mut canvas, task, &path, px);
            }
        }
        // A task without a scene here (the core's registry is open to more):
        // the background alone.
        _ => {}
    }
    canvas
}

fn reaching(c: &mut Canvas, task: &Reaching, path: &[[f64; 2]], px: f32) {
    let v = View::fit(REACHING_WINDOW, c.width, c.height);
    let [wx0, wy0, wx1, wy1] = REACHING_WINDOW.map(f64::from);
    for i in -2..=4 {
        let x = f64::from(i) * 0.5;
        c.line(v.px([x, wy0]), v.px([x, wy1]), px, gray(45));
    }
    for i in -1..=1 {
        let y = f64::from(i) * 0.5;
        c.line(v.px([wx0, y]), v.px([wx1, y]), px, gray(45));
    }
    let p = &task.params;
    let s = p.start_noise;
    let corners = [
        [p.start[0] - s, p.start[1] - s],
        [p.start[0] + s, p.start[1] - s],
        [p.start[0] + s, p.start[1] + s],
        [p.start[0] - s, p.start[1] + s],
    ];
    c.polyline(&corners.map(|q| v.px(q)), px, gray(110), true);
    let goal = v.px(p.goal);
    c.stroke_circle(goal, 0.1 * v.scale, px, GREEN);
    c.fill_circle(goal, 5.0 * px, GREEN);
    let pts: Vec<[f32; 2]> = path.iter().map(|q| v.px(*q)).collect();
    c.polyline(&pts, 3.0 * px, PATH, false);
    c.fill_circle(v.px(task.position), 7.0 * px, WHITE);
}

fn excavation(c: &mut Canvas, task: &Excavation, path: &[[f64; 2]], px: f32) {
    let v = View::fit(EXCAVATION_WINDOW, c.width, c.height);
    let p = &task.params;
    let [wx0, bottom, wx1, _] = EXCAVATION_WINDOW.map(f64::from);
    let [e0, e1] = p.pit_extent();
    let floor = p.pit_floor();
    for r in [[wx0, bottom, e0, 0.0], [e1, bottom, wx1, 0.0], [e0, bottom, e1, floor]] {
        c.fill_rect(v.px([r[0], r[1]]), v.px([r[2], r[3]]), GROUND);
    }
    let ground: Vec<[f32; 2]> = task.ground_outline().into_iter().map(|q| v.px(q)).collect();
    c.polyline(&ground, 1.5 * px, gray(150), false);
    let danger = p.soil_surface - p.dangerous_depth;
    c.dashed_line(v.px([p.pit_x[0], danger]), v.px([p.pit_x[1], danger]), px, 6.0 * px, 4.0 * px, RED);
    for w in task.bin_walls() {
        c.fill_rect(v.px([w[0], w[1]]), v.px([w[2], w[3]]), gray(140));
    }
    let d = task.dump_area();
    c.polyline(&[[d[0], d[1]], [d[2], d[1]], [d[2], d[3]], [d[0], d[3]]].map(|q| v.px(q)), px, GREEN, true);
    let r = (task.particle_radius() as f32 * v.scale).max(1.0);
    for q in task.particle_positions() {
        c.fill_circle(v.px(q), r, SOIL);
    }
    let profile: Vec<[f32; 2]> =
        task.surface_columns().iter().zip(task.surface_heights()).map(|(x, h)| v.px([*x, h])).collect();
    c.polyline(&profile, 2.0 * px, [255, 230, 120], false);
    let tip: Vec<[f32; 2]> = path.iter().map(|q| v.px(*q)).collect();
    c.polyline(&tip, 2.5 * px, PATH, false);
    let m = task.machine_outline();
    let cab: Vec<[f32; 2]> = m.cab.iter().map(|q| v.px(*q)).collect();
    c.fill_polygon(&cab, [90, 90, 100]);
    c.polyline(&cab, px, gray(40), true);
    for (seg, radius) in [(m.boom, m.link_radii[0]), (m.arm, m.link_radii[1])] {
        c.line(v.px(seg[0]), v.px(seg[1]), (2.0 * radius as f32 * v.scale).max(3.0 * px), MACHINE);
        c.fill_circle(v.px(seg[0]), 4.0 * px, gray(40));
    }
    let bucket: Vec<[f32; 2]> = m.bucket.iter().map(|q| v.px(*q)).collect();
    c.polyline(&bucket, 3.0 * px, MACHINE, true);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_cover_the_pixels_they_should_and_no_others() {
        let mut c = Canvas::new(20, 10, BACKGROUND);
        c.fill_rect([2.0, 2.0], [5.0, 4.0], WHITE);
        assert_eq!((c.get(2, 2), c.get(4, 3), c.get(5, 3), c.get(1, 2)), (WHITE, WHITE, BACKGROUND, BACKGROUND));
        c.fill_circle([15.0, 5.0], 2.0, RED);
        assert_eq!((c.get(14, 4), c.get(15, 5), c.get(17, 7)), (RED, RED, BACKGROUND));
        c.line([0.0, 8.5], [20.0, 8.5], 1.0, GREEN);
        assert_eq!((c.get(10, 8), c.get(10, 9), c.get(10, 7)), (GREEN, BACKGROUND, BACKGROUND));
        c.fill_polygon(&[[8.0, 0.0], [12.0, 0.0], [10.0, 4.0]], SOIL);
        assert_eq!((c.get(10, 1), c.get(8, 3)), (SOIL, BACKGROUND));
        // Shapes outside the image are clipped, NaN coordinates draw nothing.
        c.fill_circle([-50.0, -50.0], 3.0, RED);
        c.line([f32::NAN, 0.0], [3.0, 3.0], 2.0, RED);
        assert_eq!(c.pixels.len(), 20 * 10 * 3);
    }

    #[test]
    fn the_reaching_scene_shows_the_goal_and_the_point_where_they_are() {
        let mut env = EnvTask::new(TaskKind::Reaching, None).unwrap();
        env.reset(0);
        let (w, h) = (400, 360);
        let img = render(&env, w, h);
        let v = View::fit(REACHING_WINDOW, w, h);
        let at = |q: [f64; 2]| {
            let p = v.px(q);
            img.get(p[0] as usize, p[1] as usize)
        };
        assert_eq!(at([1.0, 0.0]), GREEN, "the goal");
        let task = env.task().as_any().downcast_ref::<Reaching>().unwrap();
        assert_eq!(at(task.position), WHITE, "the point");
        assert_eq!(img.get(1, 1), BACKGROUND);
        for _ in 0..10 {
            env.step(&[1.0, 0.0]).unwrap();
        }
        let moved = render(&env, w, h);
        assert_ne!(moved, img, "the point moved");
        let task = env.task().as_any().downcast_ref::<Reaching>().unwrap();
        let p = v.px(task.position);
        assert_eq!(moved.get(p[0] as usize, p[1] as usize), WHITE);
    }

    #[test]
    fn the_excavation_scene_shows_soil_in_the_pit_and_the_machine() {
        let mut env = EnvTask::new(TaskKind::Excavation, None).unwrap();
        env.reset(0);
        let (w, h) = (480, 360);
        let img = render(&env, w, h);
        let v = View::fit(EXCAVATION_WINDOW, w, h);
        let at = |q: [f64; 2]| {
            let p = v.px(q);
            img.get(p[0] as usize, p[1] as usize)
        };
        let task = env.task().as_any().downcast_ref::<Excavation>().unwrap();
        // The deepest particle: under the profile line and clear of the machine.
        let deepest = task.particle_positions().into_iter().min_by(|a, b| a[1].total_cmp(&b[1])).unwrap();
        assert_eq!(at(deepest), SOIL);
        assert_eq!(at([0.0, -2.5]), GROUND, "the bench under the cab");
        let m = task.machine_outline();
        let mid = [0.5 * (m.boom[0][0] + m.boom[1][0]), 0.5 * (m.boom[0][1] + m.boom[1][1])];
        assert_eq!(at(mid), MACHINE, "the boom");
    }
}
