//! The two object kinds, their shapes, and surface queries over them.

use nalgebra::{Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};
use ssr_core::ObjectKind;

use crate::palette::Color;

/// Side of a block (Ravens `stacking/block.urdf`).
pub const BLOCK_SIZE_M: f64 = 0.04;

/// The Ravens bowl (`bowl/bowl.urdf` at scale 1.25 x 1.25 x 0.25), as a
/// surface of revolution: a flat inner bottom, a straight wall up to the
/// rim, and a vertical outer side.
///
/// Measured from the reference mesh: rim about 0.114 m across, about
/// 0.035 m tall, flat bottom about 0.086 m across.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BowlShape {
    /// Radius of the rim (and of the footprint).
    pub rim_radius_m: f64,
    /// Radius of the flat inner bottom.
    pub bottom_radius_m: f64,
    /// Height of the rim above the table.
    pub height_m: f64,
    /// Height of the inner bottom above the table (the bowl's thickness).
    pub bottom_z_m: f64,
}

/// The bowl of the task.
pub const BOWL: BowlShape = BowlShape {
    rim_radius_m: 0.057,
    bottom_radius_m: 0.043,
    height_m: 0.035,
    bottom_z_m: 0.003,
};

impl BowlShape {
    /// Rise of the inner wall per metre of radius.
    pub fn wall_slope(&self) -> f64 {
        (self.height_m - self.bottom_z_m) / (self.rim_radius_m - self.bottom_radius_m)
    }

    /// Height of the inner surface (what is seen from straight above) at
    /// distance `r` from the axis; `None` outside the rim.
    pub fn inner_height(&self, r: f64) -> Option<f64> {
        if r <= self.bottom_radius_m {
            Some(self.bottom_z_m)
        } else if r <= self.rim_radius_m {
            Some(self.bottom_z_m + (r - self.bottom_radius_m) * self.wall_slope())
        } else {
            None
        }
    }
}

/// One object on the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableObject {
    /// Identifier, 1 to 12 within a scene (0 means "no object" in masks).
    pub id: u32,
    /// Block or bowl.
    pub kind: ObjectKind,
    /// Palette colour.
    pub color: Color,
    /// Block: its centre. Bowl: the centre of its footprint, on the table.
    pub position: Point3<f64>,
    /// Rotation about world z, radians.
    pub yaw_rad: f64,
}

/// What lies highest at a point of the table, seen from above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// Height above the table, metres.
    pub height_m: f64,
    /// The object, or `None` for the bare table.
    pub object: Option<u32>,
    /// Upward-facing unit normal of the surface.
    pub normal: Vector3<f64>,
    /// True when the point is on a block's top face.
    pub block_top: bool,
}

impl TableObject {
    /// Extent `[x, y, z]` of the object's bounding box in its own frame.
    pub fn size(&self) -> [f64; 3] {
        match self.kind {
            ObjectKind::Block => [BLOCK_SIZE_M; 3],
            ObjectKind::Bowl => [
                2.0 * BOWL.rim_radius_m,
                2.0 * BOWL.rim_radius_m,
                BOWL.height_m,
            ],
        }
    }

    /// Radius of a circle around `position` that contains the footprint.
    pub fn footprint_radius(&self) -> f64 {
        match self.kind {
            ObjectKind::Block => BLOCK_SIZE_M * std::f64::consts::FRAC_1_SQRT_2,
            ObjectKind::Bowl => BOWL.rim_radius_m,
        }
    }

    /// Orientation as an `[x, y, z, w]` quaternion (yaw only).
    pub fn orientation_xyzw(&self) -> [f64; 4] {
        let h = self.yaw_rad / 2.0;
        [0.0, 0.0, h.sin(), h.cos()]
    }

    /// Footprint corners (blocks) in the world xy plane.
    pub fn block_corners(&self) -> [Point2<f64>; 4] {
        let (s, c) = self.yaw_rad.sin_cos();
        let h = BLOCK_SIZE_M / 2.0;
        [(-h, -h), (h, -h), (h, h), (-h, h)].map(|(u, v)| {
            Point2::new(
                self.position.x + c * u - s * v,
                self.position.y + s * u + c * v,
            )
        })
    }

    /// Whether `(x, y)` lies inside the footprint.
    pub fn footprint_contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.position.x, y - self.position.y);
        match self.kind {
            ObjectKind::Block => {
                let (s, c) = self.yaw_rad.sin_cos();
                let h = BLOCK_SIZE_M / 2.0;
                (c * dx + s * dy).abs() <= h && (-s * dx + c * dy).abs() <= h
            }
            ObjectKind::Bowl => dx * dx + dy * dy <= BOWL.rim_radius_m * BOWL.rim_radius_m,
        }
    }

    /// The object's own surface seen from above at `(x, y)`, if the point is
    /// inside its footprint.
    pub fn surface_at(&self, x: f64, y: f64) -> Option<Surface> {
        if !self.footprint_contains(x, y) {
            return None;
        }
        match self.kind {
            ObjectKind::Block => Some(Surface {
                height_m: self.position.z + BLOCK_SIZE_M / 2.0,
                object: Some(self.id),
                normal: Vector3::z(),
                block_top: true,
            }),
            ObjectKind::Bowl => {
                let (dx, dy) = (x - self.position.x, y - self.position.y);
                let r = (dx * dx + dy * dy).sqrt();
                let h = BOWL.inner_height(r)?;
                let normal = if r <= BOWL.bottom_radius_m || r == 0.0 {
                    Vector3::z()
                } else {
                    // The inner wall faces the axis and up.
                    Vector3::new(-dx / r, -dy / r, 1.0 / BOWL.wall_slope()).normalize()
                };
                Some(Surface {
                    height_m: self.position.z + h,
                    object: Some(self.id),
                    normal,
                    block_top: false,
                })
            }
        }
    }
}

/// The highest surface at `(x, y)` among `objects` (the table, height 0,
/// where no object covers the point).
pub fn surface_at<'a>(
    objects: impl IntoIterator<Item = &'a TableObject>,
    x: f64,
    y: f64,
) -> Surface {
    let table = Surface {
        height_m: 0.0,
        object: None,
        normal: Vector3::z(),
        block_top: false,
    };
    objects
        .into_iter()
        .filter_map(|o| o.surface_at(x, y))
        .fold(
            table,
            |best, s| if s.height_m > best.height_m { s } else { best },
        )
}
