//! What a real rig's cameras see around the objects and our renderer does
//! not: a floor beyond the table, and a robot arm above the workspace. Both
//! are drawn into camera views after the objects, so that they occlude
//! (and, for the arm, shadow) what lies behind and below them, and neither
//! carries an object id.

use nalgebra::{Point3, Vector3};
use ssr_core::Rgb;
use ssr_geometry::synthetic::SceneBox;
use ssr_geometry::{Camera, PixelRays};

use crate::render::{darken_shadowed, CameraView, Light};
use crate::rng::SimRng;

/// Height of the floor: Ravens' ground plane sits 1 mm below the table top.
pub const FLOOR_Z_M: f64 = -0.001;

/// Side of one square of the floor's checker texture.
pub const FLOOR_CHECKER_M: f64 = 0.25;

/// Light grey of the arm's links (a UR5's housing).
pub const ARM_RGB: Rgb = [190, 192, 196];

/// Gives every pixel without a reading the floor: a plane at [`FLOOR_Z_M`]
/// with a checker texture of two seeded greys, as Ravens' ground plane
/// gives depth over the whole image, lit by `light`. Pixels already
/// showing the table or an object keep what they show.
pub(crate) fn add_floor(view: &mut CameraView, camera: &Camera, light: &Light, rng: &mut SimRng) {
    let bright = [0; 3].map(|_| rng.uniform(150.0, 215.0));
    let dark = bright.map(|c| c * rng.uniform(0.55, 0.8));
    let to_rgb = |c: [f64; 3]| c.map(|v| v.round().clamp(0.0, 255.0) as u8);
    let (bright, dark) = (
        light.shade(to_rgb(bright), &Vector3::z()),
        light.shade(to_rgb(dark), &Vector3::z()),
    );
    let (rows, cols) = camera.image_size();
    let rays = PixelRays::new(camera);
    let origin = camera.position();
    let [near, far] = camera.z_range();
    for row in 0..rows {
        for col in 0..cols {
            if view.frame.depth[(row, col)] > 0.0 {
                continue;
            }
            let dir = rays.at(row, col);
            if dir.z >= 0.0 {
                continue;
            }
            let t = (FLOOR_Z_M - origin.z) / dir.z;
            if !(near..=far).contains(&t) {
                continue;
            }
            let p = origin + dir * t;
            let square = (p.x / FLOOR_CHECKER_M).floor() + (p.y / FLOOR_CHECKER_M).floor();
            view.frame.depth[(row, col)] = t as f32;
            view.frame.color[(row, col)] = if square.rem_euclid(2.0) < 1.0 {
                bright
            } else {
                dark
            };
        }
    }
}

/// A robot arm parked above the workspace, as boxes: a column on the
/// robot's base at the world origin (where Ravens mounts its UR5, beside
/// the workspace), a horizontal link from the column's top to a wrist over
/// the workspace, and the tool hanging from the wrist. Its lowest point
/// stays above the heightmap's top (0.28 m), as the arm's home pose is,
/// so it hides parts of the table from a camera without standing on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    /// The column, the link and the tool.
    pub links: [SceneBox; 3],
}

impl Arm {
    /// A seeded pose: wrist over x in [0.30, 0.65] m and y in [-0.30,
    /// 0.30] m, link height 0.45 to 0.60 m, tool tip 0.30 to 0.42 m.
    pub fn sample(rng: &mut SimRng) -> Self {
        let wrist = (rng.uniform(0.30, 0.65), rng.uniform(-0.30, 0.30));
        let height = rng.uniform(0.45, 0.60);
        let tip = rng.uniform(0.30, 0.42);
        let link_half = 0.04;
        let length = wrist.0.hypot(wrist.1);
        let column = SceneBox {
            center: Point3::new(0.0, 0.0, (height + link_half) / 2.0),
            half_extents: Vector3::new(0.06, 0.06, (height + link_half) / 2.0),
            yaw_rad: 0.0,
            color: ARM_RGB,
        };
        let link = SceneBox {
            center: Point3::new(wrist.0 / 2.0, wrist.1 / 2.0, height),
            half_extents: Vector3::new(length / 2.0, link_half, link_half),
            yaw_rad: wrist.1.atan2(wrist.0),
            color: ARM_RGB,
        };
        let tool = SceneBox {
            center: Point3::new(wrist.0, wrist.1, (height + tip) / 2.0),
            half_extents: Vector3::new(0.03, 0.03, (height - tip) / 2.0),
            yaw_rad: wrist.1.atan2(wrist.0),
            color: ARM_RGB,
        };
        Self {
            links: [column, link, tool],
        }
    }

    /// The first hit of a ray on the arm: `t` and the normal.
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
    ) -> Option<(f64, Vector3<f64>)> {
        self.links
            .iter()
            .filter_map(|b| b.intersect(origin, dir))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Draws the arm, lit by `light`, into `view` where it is nearer than
    /// what the view shows (segmentation 0: it is not an object).
    pub(crate) fn draw(&self, view: &mut CameraView, camera: &Camera, light: &Light) {
        let (rows, cols) = camera.image_size();
        let rays = PixelRays::new(camera);
        let origin = camera.position();
        let [near, far] = camera.z_range();
        for row in 0..rows {
            for col in 0..cols {
                let dir = rays.at(row, col);
                let Some((t, normal)) = self.intersect(&origin, &dir) else {
                    continue;
                };
                let d = view.frame.depth[(row, col)];
                if (near..=far).contains(&t) && (d <= 0.0 || (t as f32) < d) {
                    view.frame.depth[(row, col)] = t as f32;
                    view.frame.color[(row, col)] = light.shade(ARM_RGB, &normal);
                    view.segmentation[(row, col)] = 0;
                }
            }
        }
    }

    /// Darkens what the arm hides from `light` (the table, the objects,
    /// the floor) to the ambient share of a lit table's shading.
    pub(crate) fn cast_shadow(&self, view: &mut CameraView, camera: &Camera, light: &Light) {
        let l = light.direction();
        // The arm's own surfaces are above every scene surface.
        darken_shadowed(view, camera, light, |p| {
            p.z <= 0.25 && self.intersect(&(p + l * 1e-4), &l).is_some()
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::render_camera;
    use crate::{ColorSplit, Scene};

    #[test]
    fn the_floor_fills_every_pixel_that_looks_down_and_keeps_the_rest() {
        let scene = Scene::sample(ColorSplit::Seen, 1).unwrap();
        let camera = Camera::ravens_rig()[0];
        let plain = render_camera(&scene.objects, &camera);
        let mut floored = plain.clone();
        add_floor(
            &mut floored,
            &camera,
            &Light::default(),
            &mut SimRng::new(3),
        );
        let before = plain.frame.depth.as_slice();
        let after = floored.frame.depth.as_slice();
        let empty_before = before.iter().filter(|&&d| d <= 0.0).count();
        assert!(empty_before > 0, "the plain render leaves pixels empty");
        for (i, (&b, &a)) in before.iter().zip(after).enumerate() {
            if b > 0.0 {
                assert_eq!(a, b, "pixel {i} showed the table or an object");
                assert_eq!(
                    floored.frame.color.as_slice()[i],
                    plain.frame.color.as_slice()[i]
                );
            }
        }
        let empty_after = after.iter().filter(|&&d| d <= 0.0).count();
        assert!(
            empty_after * 20 < empty_before,
            "{empty_after} of {empty_before} still empty"
        );
    }

    #[test]
    fn the_arm_stays_above_the_heightmap_and_occludes_and_shadows() {
        let mut rng = SimRng::new(11);
        for _ in 0..50 {
            let arm = Arm::sample(&mut rng);
            // The column stands on the floor beside the workspace (x from
            // 0.25 m); what reaches over the workspace stays above 0.28 m.
            let [column, link, tool] = &arm.links;
            assert!(column.center.x + column.half_extents.x < 0.25);
            assert!(column.center.z - column.half_extents.z >= 0.0);
            for b in [link, tool] {
                assert!(b.center.z - b.half_extents.z >= 0.28, "{b:?}");
            }
        }
        let arm = Arm::sample(&mut SimRng::new(5));
        let scene = Scene::sample(ColorSplit::Seen, 1).unwrap();
        let camera = Camera::ravens_rig()[0];
        let plain = render_camera(&scene.objects, &camera);
        let mut drawn = plain.clone();
        arm.draw(&mut drawn, &camera, &Light::default());
        let count = |before: &[f32], after: &[f32]| {
            before.iter().zip(after).filter(|(a, b)| a != b).count()
        };
        let changed = count(plain.frame.depth.as_slice(), drawn.frame.depth.as_slice());
        assert!(changed > 1000, "the arm covers {changed} pixels");
        let mut shadowed = plain.clone();
        arm.cast_shadow(&mut shadowed, &camera, &Light::default());
        let darker = plain
            .frame
            .color
            .as_slice()
            .iter()
            .zip(shadowed.frame.color.as_slice())
            .filter(|(a, b)| b[0] < a[0])
            .count();
        assert!(darker > 100, "the arm's shadow darkens {darker} pixels");
        assert_eq!(shadowed.frame.depth, plain.frame.depth);
    }
}
