//! The soil surface from an overhead depth camera: a depth image → the
//! 25-column height profile of the excavation observation.
//!
//! Pure code. Each valid pixel `(u, v)` with depth `z` (m, along the optical
//! axis) is back-projected with the pinhole intrinsics,
//! `p_cam = ((u − c_x)·z/f_x, (v − c_y)·z/f_y, z)`, and moved to the world
//! frame, `p = R·p_cam + c` (`R` = world_from_camera rotation, `c` the
//! camera position). Pixels whose world point lies in the digging strip
//! `|y − y_0| ≤ half_width` and `x ∈ [x_min, x_max)` fall into one of the
//! `columns` equal bins along `x`; a column's height is the median `z` of its
//! points. Empty columns are filled by linear interpolation from their
//! neighbours (or the nearest filled column at the ends); an image with no
//! valid point in the strip is an error.
//!
//! No camera backend is provided (no RealSense either: librealsense2 is not
//! packaged in Debian). A depth source plugs in by producing [`DepthImage`]s
//! from its SDK and calling [`height_profile`] with its [`DepthCamera`]
//! intrinsics and pose; see `docs/bridge.md`.

use serde::{Deserialize, Serialize};

/// A depth image in raw sensor units.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    pub width: usize,
    pub height: usize,
    /// Row-major, `0` = no data.
    pub data: Vec<u16>,
}

/// Pinhole camera with its pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DepthCamera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Metres per depth unit (RealSense: 0.001).
    pub depth_scale: f64,
    /// world_from_camera rotation, row-major 3×3.
    pub rotation: [[f64; 3]; 3],
    /// Camera centre in the world frame (m).
    pub position: [f64; 3],
}

impl DepthCamera {
    /// A camera at `height` m above the origin looking straight down, image
    /// `u` along world `+x`, image `v` along world `−y`.
    pub fn overhead(width: usize, height_px: usize, fov_x_rad: f64, height: f64) -> Self {
        let fx = (width as f64 / 2.0) / (fov_x_rad / 2.0).tan();
        Self {
            fx,
            fy: fx,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height_px as f64 - 1.0) / 2.0,
            depth_scale: 0.001,
            // Columns are the camera axes in the world: x_cam → +x, y_cam → −y, z_cam → −z.
            rotation: [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
            position: [0.0, 0.0, height],
        }
    }

    /// World point of pixel `(u, v)` at depth `z` (m).
    pub fn world_point(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        let pc = [(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z];
        let r = &self.rotation;
        [
            r[0][0] * pc[0] + r[0][1] * pc[1] + r[0][2] * pc[2] + self.position[0],
            r[1][0] * pc[0] + r[1][1] * pc[1] + r[1][2] * pc[2] + self.position[1],
            r[2][0] * pc[0] + r[2][1] * pc[1] + r[2][2] * pc[2] + self.position[2],
        ]
    }
}

/// The strip and its columns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfileConfig {
    pub columns: usize,
    pub x_min: f64,
    pub x_max: f64,
    pub y_center: f64,
    pub half_width: f64,
}

impl Default for ProfileConfig {
    fn default() -> Self {
        Self { columns: 25, x_min: 0.0, x_max: 1.0, y_center: 0.0, half_width: 0.05 }
    }
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DepthError {
    #[error("image is {width}x{height} but holds {len} values")]
    Size { width: usize, height: usize, len: usize },
    #[error("no valid depth in the digging strip")]
    Empty,
    #[error("invalid profile configuration")]
    Config,
}

/// Column centres (m) of a profile.
pub fn column_centres(cfg: &ProfileConfig) -> Vec<f64> {
    let w = (cfg.x_max - cfg.x_min) / cfg.columns as f64;
    (0..cfg.columns).map(|i| cfg.x_min + (i as f64 + 0.5) * w).collect()
}

/// The height profile (m) of a depth image.
pub fn height_profile(cam: &DepthCamera, image: &DepthImage, cfg: &ProfileConfig) -> Result<Vec<f32>, DepthError> {
    if image.data.len() != image.width * image.height {
        return Err(DepthError::Size { width: image.width, height: image.height, len: image.data.len() });
    }
    if cfg.columns == 0 || cfg.x_max.partial_cmp(&cfg.x_min) != Some(std::cmp::Ordering::Greater) {
        return Err(DepthError::Config);
    }
    let bin_w = (cfg.x_max - cfg.x_min) / cfg.columns as f64;
    let mut bins: Vec<Vec<f64>> = vec![Vec::new(); cfg.columns];
    for v in 0..image.height {
        for u in 0..image.width {
            let raw = image.data[v * image.width + u];
            if raw == 0 {
                continue;
            }
            let p = cam.world_point(u as f64, v as f64, raw as f64 * cam.depth_scale);
            if (p[1] - cfg.y_center).abs() > cfg.half_width || p[0] < cfg.x_min || p[0] >= cfg.x_max {
                continue;
            }
            let i = (((p[0] - cfg.x_min) / bin_w) as usize).min(cfg.columns - 1);
            bins[i].push(p[2]);
        }
    }
    let mut heights: Vec<Option<f64>> = bins
        .into_iter()
        .map(|mut b| {
            if b.is_empty() {
                return None;
            }
            b.sort_by(|a, c| a.total_cmp(c));
            let n = b.len();
            Some(if n % 2 == 1 { b[n / 2] } else { 0.5 * (b[n / 2 - 1] + b[n / 2]) })
        })
        .collect();
    let filled: Vec<usize> = (0..heights.len()).filter(|i| heights[*i].is_some()).collect();
    if filled.is_empty() {
        return Err(DepthError::Empty);
    }
    for i in 0..heights.len() {
        if heights[i].is_some() {
            continue;
        }
        let left = filled.iter().rev().find(|j| **j < i).copied();
        let right = filled.iter().find(|j| **j > i).copied();
        heights[i] = Some(match (left, right) {
            (Some(l), Some(r)) => {
                let (hl, hr) = (heights[l].unwrap_or(0.0), heights[r].unwrap_or(0.0));
                hl + (hr - hl) * (i - l) as f64 / (r - l) as f64
            }
            (Some(l), None) => heights[l].unwrap_or(0.0),
            (None, Some(r)) => heights[r].unwrap_or(0.0),
            (None, None) => 0.0,
        });
    }
    Ok(heights.into_iter().map(|h| h.unwrap_or(0.0) as f32).collect())
}

/// Render a synthetic depth image of a height field `h(x)` (m) seen by `cam`:
/// each pixel's ray is intersected with the surface by bisection. Test
/// fixture, and a reference for what the sensor sees.
pub fn render_height_field(cam: &DepthCamera, width: usize, height: usize, h: &dyn Fn(f64) -> f64) -> DepthImage {
    let mut data = vec![0u16; width * height];
    for v in 0..height {
        for u in 0..width {
            // Along the ray, f(z) = point.z − h(point.x) decreases with depth z.
            let f = |z: f64| {
                let p = cam.world_point(u as f64, v as f64, z);
                p[2] - h(p[0])
            };
            let (mut lo, mut hi) = (0.0, 20.0);
            if f(lo) < 0.0 || f(hi) > 0.0 {
                continue;
            }
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if f(mid) > 0.0 { lo = mid } else { hi = mid }
            }
            let z = 0.5 * (lo + hi) / cam.depth_scale;
            data[v * width + u] = z.round().clamp(1.0, u16::MAX as f64) as u16;
        }
    }
    DepthImage { width, height, data }
}
