//! Analytic RGB-D rendering of simple scenes (a table and boxes) by ray
//! casting: exact depth for testing fusion and calibrations, and input for
//! benchmarks, with no simulator involved.

use nalgebra::{Point3, Vector3};
use ssr_core::{Grid, Rgb};

use crate::camera::{Camera, PixelRays};
use crate::point_cloud::RgbdFrame;

/// A box resting anywhere, rotated about world z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneBox {
    /// Centre, world frame.
    pub center: Point3<f64>,
    /// Half the side lengths along the box's own x, y, z.
    pub half_extents: Vector3<f64>,
    /// Rotation about world z, radians.
    pub yaw_rad: f64,
    /// Flat colour of every face.
    pub color: Rgb,
}

impl SceneBox {
    /// Whether the world point `(x, y)` lies inside the box's footprint.
    pub fn footprint_contains(&self, x: f64, y: f64) -> bool {
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (x - self.center.x, y - self.center.y);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        lx.abs() <= self.half_extents.x && ly.abs() <= self.half_extents.y
    }

    /// The first hit of the ray `origin + t * dir` (t > 0) on the box's
    /// surface: `t` and the world-frame outward normal of the face hit
    /// (slab test in the box frame).
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
    ) -> Option<(f64, Vector3<f64>)> {
        let (s, c) = self.yaw_rad.sin_cos();
        let to_local = |v: Vector3<f64>| Vector3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z);
        let o = to_local(origin - self.center);
        let d = to_local(*dir);
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut entry_axis = (2, 1.0);
        for k in 0..3 {
            let h = self.half_extents[k];
            if d[k].abs() < 1e-15 {
                if o[k].abs() > h {
                    return None;
                }
                continue;
            }
            let (a, b) = ((-h - o[k]) / d[k], (h - o[k]) / d[k]);
            let near = a.min(b);
            if near > t0 {
                t0 = near;
                // Entering through the face that the ray moves against.
                entry_axis = (k, if d[k] > 0.0 { -1.0 } else { 1.0 });
            }
            t1 = t1.min(a.max(b));
        }
        if !(t0 <= t1 && t0 > 0.0) {
            return None;
        }
        let mut n_local = Vector3::zeros();
        n_local[entry_axis.0] = entry_axis.1;
        // Back to the world frame (rotation by +yaw about z).
        let normal = Vector3::new(
            c * n_local.x - s * n_local.y,
            s * n_local.x + c * n_local.y,
            n_local.z,
        );
        Some((t0, normal))
    }
}

/// A table top at z = 0 (a rectangle) with boxes on it; everything else is
/// empty space (no depth reading).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxScene {
    /// Table rectangle `[[x_min, x_max], [y_min, y_max]]` at z = 0.
    pub table: [[f64; 2]; 2],
    /// Table colour.
    pub table_color: Rgb,
    /// The boxes.
    pub boxes: Vec<SceneBox>,
}

impl BoxScene {
    /// Ravens' dark grey workspace quad (x in [0.2495, 0.7505], y in
    /// [-0.4995, 0.4995], RGB 0.2 x 255) with no box.
    pub fn ravens_table() -> Self {
        Self {
            table: [[0.2495, 0.7505], [-0.4995, 0.4995]],
            table_color: [51, 51, 51],
            boxes: Vec::new(),
        }
    }

    /// The table with two boxes: a red 10 x 6 x 5 cm box and a yawed blue
    /// 4 cm cube. Used by examples, tests and benchmarks.
    pub fn demo() -> Self {
        let mut scene = Self::ravens_table();
        scene.boxes = vec![
            SceneBox {
                center: Point3::new(0.5, 0.1, 0.025),
                half_extents: Vector3::new(0.05, 0.03, 0.025),
                yaw_rad: 0.0,
                color: [255, 87, 89],
            },
            SceneBox {
                center: Point3::new(0.4, -0.2, 0.02),
                half_extents: Vector3::new(0.02, 0.02, 0.02),
                yaw_rad: 0.5,
                color: [78, 121, 167],
            },
        ];
        scene
    }

    /// Renders the camera's colour and z-depth images (flat colours, exact
    /// depth; pixels whose ray hits nothing within the camera's z range get
    /// depth 0 and colour black).
    pub fn render(&self, camera: &Camera) -> RgbdFrame {
        let (rows, cols) = camera.image_size();
        let origin = camera.position();
        let [near, far] = camera.z_range();
        let mut depth = Grid::new(rows, cols, 0.0_f32);
        let mut color = Grid::new(rows, cols, [0u8; 3]);
        let rays = PixelRays::new(camera);
        for row in 0..rows {
            for col in 0..cols {
                // `ray` has camera-frame z = 1, so the hit parameter is the z-depth.
                let dir = rays.at(row, col);
                let mut best: Option<(f64, Rgb)> = None;
                if dir.z < 0.0 {
                    let t = -origin.z / dir.z;
                    let p = origin + dir * t;
                    let [[x0, x1], [y0, y1]] = self.table;
                    if x0 <= p.x && p.x <= x1 && y0 <= p.y && p.y <= y1 {
                        best = Some((t, self.table_color));
                    }
                }
                for b in &self.boxes {
                    if let Some((t, _)) = b.intersect(&origin, &dir) {
                        if best.is_none_or(|(bt, _)| t < bt) {
                            best = Some((t, b.color));
                        }
                    }
                }
                if let Some((t, rgb)) = best.filter(|(t, _)| (near..=far).contains(t)) {
                    depth[(row, col)] = t as f32;
                    color[(row, col)] = rgb;
                }
            }
        }
        RgbdFrame { color, depth }
    }

    /// The true height of the scene's top surface at world `(x, y)`.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        // Only boxes resting on the table are handled exactly; a floating
        // box reports its top as well.
        self.boxes
            .iter()
            .filter(|b| b.footprint_contains(x, y))
            .map(|b| b.center.z + b.half_extents.z)
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intersect_reports_the_face_normal() {
        let b = SceneBox {
            center: Point3::new(0.0, 0.0, 0.02),
            half_extents: Vector3::new(0.02, 0.02, 0.02),
            yaw_rad: std::f64::consts::FRAC_PI_4,
            color: [0; 3],
        };
        // Straight down onto the top face.
        let (t, n) = b
            .intersect(&Point3::new(0.0, 0.0, 1.0), &-Vector3::z())
            .unwrap();
        assert!((t - 0.96).abs() < 1e-12 && (n - Vector3::z()).norm() < 1e-12);
        // Along world +x into a face rotated by 45 degrees.
        let (_, n) = b
            .intersect(&Point3::new(-1.0, 0.01, 0.02), &Vector3::x())
            .unwrap();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(
            (n - Vector3::new(-h, -h, 0.0)).norm() < 1e-9
                || (n - Vector3::new(-h, h, 0.0)).norm() < 1e-9,
            "{n:?}"
        );
        // Missing it.
        assert!(b
            .intersect(&Point3::new(1.0, 1.0, 1.0), &Vector3::z())
            .is_none());
    }
}
