//! Rendering a scene, two ways that agree:
//!
//! - [`render_topdown`]: the heightmap, colour map and object-id mask
//!   directly (the fast path for training): per cell, the highest surface
//!   over a 2 x 2 set of sample points, so that it means what a fused
//!   heightmap means (the highest point that falls in the cell);
//! - [`render_camera`]: a perspective camera's colour, z-depth and
//!   object-id segmentation by ray casting, to be fused by `ssr-geometry`
//!   like any real rig.
//!
//! Both shade with the same model: ambient plus Lambertian diffuse under one
//! directional [`Light`], so the faces of a block differ as in a real
//! image. The top-down path and [`render_camera`] use the fixed
//! [`Light::default`]; [`render_camera_lit`] takes another one.

use nalgebra::{Point3, Vector3};
use ssr_core::{Grid, Heightmap, HeightmapGrid, ObjectKind, Pixel, Rgb};
use ssr_geometry::synthetic::SceneBox;
use ssr_geometry::{view_heightmap, Camera, PixelRays, RgbdFrame};

use crate::objects::{TableObject, BLOCK_SIZE_M, BOWL};

/// Colour of Ravens' workspace quad (RGB 0.2, 0.2, 0.2).
pub const TABLE_RGB: Rgb = [51, 51, 51];
/// The table quad, `[[x_min, x_max], [y_min, y_max]]` (Ravens'
/// `ur5/workspace.urdf`, slightly larger than the workspace).
pub const TABLE_EXTENT: [[f64; 2]; 2] = [[0.2495, 0.7505], [-0.4995, 0.4995]];

/// Ambient share of the shading.
pub const AMBIENT: f64 = 0.55;
/// Diffuse share of the shading.
pub const DIFFUSE: f64 = 0.45;

/// Direction towards the light (from above, a little behind and to the
/// right): `(0.3, -0.25, 1.0)` normalised.
pub fn light_direction() -> Vector3<f64> {
    // Precomputed: this sits in the per-cell shading loop.
    const NORM: f64 = 1.073_545_527_679_194_5; // sqrt(0.3^2 + 0.25^2 + 1)
    Vector3::new(0.3 / NORM, -0.25 / NORM, 1.0 / NORM)
}

/// `base` lit on a surface with unit `normal` by [`Light::default`].
pub fn shade(base: Rgb, normal: &Vector3<f64>) -> Rgb {
    Light::default().shade(base, normal)
}

/// A directional light: where it comes from. The shading is ambient plus
/// Lambertian diffuse ([`AMBIENT`], [`DIFFUSE`]); cast shadows keep the
/// ambient share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    direction: Vector3<f64>,
}

impl Default for Light {
    /// The renderer's fixed light, [`light_direction`].
    fn default() -> Self {
        Self {
            direction: light_direction(),
        }
    }
}

impl Light {
    /// A light from `towards` (any length; normalised here), which must
    /// come from above the table (positive z).
    pub fn from_direction(towards: Vector3<f64>) -> ssr_core::Result<Self> {
        let norm = towards.norm();
        if !norm.is_finite() || norm == 0.0 || towards.z <= 0.0 {
            return Err(ssr_core::Error::invalid_argument(
                "light direction",
                format!(
                    "({}, {}, {}) must be finite and point up (z > 0): the light shines onto the table from above",
                    towards.x, towards.y, towards.z
                ),
            ));
        }
        Ok(Self {
            direction: towards / norm,
        })
    }

    /// A light at `elevation_rad` above the table plane (0 < elevation <=
    /// pi/2) and `azimuth_rad` anticlockwise from +x.
    pub fn from_angles(elevation_rad: f64, azimuth_rad: f64) -> ssr_core::Result<Self> {
        let (sin_e, cos_e) = elevation_rad.sin_cos();
        let (sin_a, cos_a) = azimuth_rad.sin_cos();
        Self::from_direction(Vector3::new(cos_e * cos_a, cos_e * sin_a, sin_e))
    }

    /// The unit direction towards the light.
    pub fn direction(&self) -> Vector3<f64> {
        self.direction
    }

    /// The light's elevation above the table plane, in radians.
    pub fn elevation_rad(&self) -> f64 {
        self.direction.z.asin()
    }

    /// `base` lit on a surface with unit `normal`.
    pub fn shade(&self, base: Rgb, normal: &Vector3<f64>) -> Rgb {
        let f = AMBIENT + DIFFUSE * normal.dot(&self.direction).max(0.0);
        // `+ 0.5` then a saturating cast rounds these non-negative values
        // without a libm call (this runs per cell).
        base.map(|c| (f64::from(c) * f + 0.5).min(255.0) as u8)
    }

    /// What a cast shadow leaves of a lit horizontal surface's colour: its
    /// ambient share.
    pub fn shadow_factor(&self) -> f64 {
        AMBIENT / (AMBIENT + DIFFUSE * self.direction.z)
    }
}

/// A top-down render: the heightmap and which object is at each cell.
#[derive(Debug, Clone, PartialEq)]
pub struct TopDown {
    /// Heights and shaded colours.
    pub heightmap: Heightmap,
    /// Object id per cell, 0 for the bare table.
    pub object_ids: Grid<u8>,
}

impl TopDown {
    /// The mask of object `id`.
    pub fn mask(&self, id: u32) -> ssr_core::Mask {
        self.object_ids.map(|&v| u32::from(v) == id)
    }

    /// The masks of objects `0..=max_id` in one pass over the cells
    /// (entry 0 is the bare table).
    pub fn masks(&self, max_id: u8) -> Vec<ssr_core::Mask> {
        let (rows, cols) = self.object_ids.shape();
        let mut masks = vec![vec![false; rows * cols]; usize::from(max_id) + 1];
        for (i, &id) in self.object_ids.as_slice().iter().enumerate() {
            if let Some(m) = masks.get_mut(usize::from(id)) {
                m[i] = true;
            }
        }
        masks
            .into_iter()
            .map(|m| Grid::from_vec(rows, cols, m).unwrap_or_else(|_| Grid::new(rows, cols, false)))
            .collect()
    }
}

/// Renders the heightmap, colour map and id mask straight from the objects.
pub fn render_topdown(objects: &[TableObject], grid: &HeightmapGrid) -> TopDown {
    let (rows, cols) = grid.shape();
    let table = shade(TABLE_RGB, &Vector3::z());
    let mut height = Grid::new(rows, cols, 0.0f32);
    let mut color = Grid::new(rows, cols, table);
    let mut ids = Grid::new(rows, cols, 0u8);
    let s = grid.pixel_size_m();
    let z0 = grid.bounds().z[0];
    for o in objects {
        let sampler = TopSampler::new(o);
        // Block tops are flat: one shade per block.
        let top_color = shade(o.color.rgb(), &Vector3::z());
        let r = o.footprint_radius();
        let lo =
            grid.world_to_pixel_clamped(&nalgebra::Point2::new(o.position.x - r, o.position.y - r));
        let hi =
            grid.world_to_pixel_clamped(&nalgebra::Point2::new(o.position.x + r, o.position.y + r));
        for row in lo.row..=hi.row {
            for col in lo.col..=hi.col {
                let c = grid.pixel_to_world(Pixel::new(row, col));
                let h = sampler.cell_max(c.x, c.y, s / 2.0);
                let h32 = (h - z0) as f32;
                let i = row * cols + col;
                if h32 > height.as_slice()[i] {
                    height.as_mut_slice()[i] = h32;
                    color.as_mut_slice()[i] = match sampler.wall_normal(c.x, c.y) {
                        None => top_color,
                        Some(n) => shade(o.color.rgb(), &n),
                    };
                    ids.as_mut_slice()[i] = o.id as u8;
                }
            }
        }
    }
    TopDown {
        // The maps were built with the grid's shape.
        heightmap: Heightmap::new(*grid, color, height).unwrap_or_else(|_| Heightmap::empty(*grid)),
        object_ids: ids,
    }
}

/// An object's surface seen from above with its trigonometry done once:
/// the same surface as [`TableObject::surface_at`], fast enough for the
/// per-cell loop of [`render_topdown`].
enum TopSampler {
    Block {
        x: f64,
        y: f64,
        s: f64,
        c: f64,
        top: f64,
    },
    Bowl {
        x: f64,
        y: f64,
        z: f64,
    },
}

impl TopSampler {
    fn new(o: &TableObject) -> Self {
        match o.kind {
            ObjectKind::Block => {
                let (s, c) = o.yaw_rad.sin_cos();
                Self::Block {
                    x: o.position.x,
                    y: o.position.y,
                    s,
                    c,
                    top: o.position.z + BLOCK_SIZE_M / 2.0,
                }
            }
            ObjectKind::Bowl => Self::Bowl {
                x: o.position.x,
                y: o.position.y,
                z: o.position.z,
            },
        }
    }

    /// The highest point of the surface over the square cell of half-side
    /// `half` centred on `(cx, cy)` (`-inf` when the footprint misses the
    /// cell): what a fused heightmap holds where a camera sees the cell
    /// well. Exact: a separating-axis test for blocks, nearest and farthest
    /// points of the cell for bowls (whose height grows with the radius).
    #[inline]
    fn cell_max(&self, cx: f64, cy: f64, half: f64) -> f64 {
        match *self {
            Self::Block { x, y, s, c, top } => {
                let (dx, dy) = (cx - x, cy - y);
                let h = BLOCK_SIZE_M / 2.0;
                let spread = s.abs() + c.abs();
                let overlaps = dx.abs() <= h * spread + half
                    && dy.abs() <= h * spread + half
                    && (c * dx + s * dy).abs() <= h + half * spread
                    && (-s * dx + c * dy).abs() <= h + half * spread;
                if overlaps {
                    top
                } else {
                    f64::NEG_INFINITY
                }
            }
            Self::Bowl { x, y, z } => {
                let (dx, dy) = ((cx - x).abs(), (cy - y).abs());
                let (nx, ny) = ((dx - half).max(0.0), (dy - half).max(0.0));
                let rr = BOWL.rim_radius_m;
                if nx * nx + ny * ny > rr * rr {
                    return f64::NEG_INFINITY;
                }
                let far = ((dx + half).powi(2) + (dy + half).powi(2)).sqrt().min(rr);
                z + BOWL.inner_height(far).unwrap_or(BOWL.height_m)
            }
        }
    }

    /// The normal at `(px, py)` where it is not +z (a bowl's inner wall).
    fn wall_normal(&self, px: f64, py: f64) -> Option<Vector3<f64>> {
        let Self::Bowl { x, y, .. } = *self else {
            return None;
        };
        let (dx, dy) = (px - x, py - y);
        let r = (dx * dx + dy * dy).sqrt();
        (r > BOWL.bottom_radius_m && r <= BOWL.rim_radius_m)
            .then(|| Vector3::new(-dx / r, -dy / r, 1.0 / BOWL.wall_slope()).normalize())
    }
}

/// One perspective camera's render.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraView {
    /// Shaded colour and z-depth (0 where the ray hits nothing).
    pub frame: RgbdFrame,
    /// Object id per pixel, 0 for the table and the background.
    pub segmentation: Grid<u8>,
}

/// Ray-casts the table and the objects into `camera`, lit by
/// [`Light::default`].
///
/// Each object is only tested on the pixels inside its projected bounding
/// box, which keeps a 640 x 480 view at a few milliseconds.
pub fn render_camera(objects: &[TableObject], camera: &Camera) -> CameraView {
    render_camera_lit(objects, camera, &Light::default())
}

/// [`render_camera`] under `light`.
pub fn render_camera_lit(objects: &[TableObject], camera: &Camera, light: &Light) -> CameraView {
    let (rows, cols) = camera.image_size();
    let rays = PixelRays::new(camera);
    let origin = camera.position();
    let [near, far] = camera.z_range();
    let mut depth = Grid::new(rows, cols, f32::INFINITY);
    let mut color = Grid::new(rows, cols, [0u8; 3]);
    let mut seg = Grid::new(rows, cols, 0u8);
    let table = light.shade(TABLE_RGB, &Vector3::z());
    let [[x0, x1], [y0, y1]] = TABLE_EXTENT;
    for row in 0..rows {
        for col in 0..cols {
            let dir = rays.at(row, col);
            if dir.z < 0.0 {
                let t = -origin.z / dir.z;
                let p = origin + dir * t;
                if x0 <= p.x && p.x <= x1 && y0 <= p.y && p.y <= y1 && (near..=far).contains(&t) {
                    depth[(row, col)] = t as f32;
                    color[(row, col)] = table;
                }
            }
        }
    }
    for o in objects {
        let Some((r0, r1, c0, c1)) = screen_bounds(o, camera) else {
            continue;
        };
        for row in r0..=r1 {
            for col in c0..=c1 {
                let dir = rays.at(row, col);
                let hit = match o.kind {
                    ObjectKind::Block => block_box(o).intersect(&origin, &dir),
                    ObjectKind::Bowl => intersect_bowl(o, &origin, &dir),
                };
                if let Some((t, n)) = hit {
                    if (near..=far).contains(&t) && (t as f32) < depth[(row, col)] {
                        depth[(row, col)] = t as f32;
                        color[(row, col)] = light.shade(o.color.rgb(), &n);
                        seg[(row, col)] = o.id as u8;
                    }
                }
            }
        }
    }
    let depth = depth.map(|&d| if d.is_finite() { d } else { 0.0 });
    CameraView {
        frame: RgbdFrame { color, depth },
        segmentation: seg,
    }
}

/// Renders every camera of a rig.
pub fn render_cameras(objects: &[TableObject], cameras: &[Camera]) -> Vec<CameraView> {
    render_cameras_lit(objects, cameras, &Light::default())
}

/// [`render_cameras`] under `light`.
pub fn render_cameras_lit(
    objects: &[TableObject],
    cameras: &[Camera],
    light: &Light,
) -> Vec<CameraView> {
    cameras
        .iter()
        .map(|c| render_camera_lit(objects, c, light))
        .collect()
}

/// Fuses per-camera segmentations into an object id per heightmap cell:
/// the id of the highest point over all views (0 where nothing was seen or
/// the highest point is the table).
pub fn fuse_object_ids(
    grid: &HeightmapGrid,
    cameras: &[Camera],
    views: &[CameraView],
) -> ssr_core::Result<Grid<u8>> {
    let (rows, cols) = grid.shape();
    let mut best = Grid::new(rows, cols, f32::NEG_INFINITY);
    let mut ids = Grid::new(rows, cols, 0u8);
    for (camera, view) in cameras.iter().zip(views) {
        // Carry the id through the colour channel of the ordinary fusion.
        let frame = RgbdFrame {
            color: view.segmentation.map(|&id| [id, 0, 0]),
            depth: view.frame.depth.clone(),
        };
        let v = view_heightmap(grid, camera, &frame)?;
        for i in 0..rows * cols {
            if v.observed.as_slice()[i] && v.height.as_slice()[i] > best.as_slice()[i] {
                best.as_mut_slice()[i] = v.height.as_slice()[i];
                ids.as_mut_slice()[i] = v.color.as_slice()[i][0];
            }
        }
    }
    Ok(ids)
}

fn block_box(o: &TableObject) -> SceneBox {
    SceneBox {
        center: o.position,
        half_extents: Vector3::repeat(BLOCK_SIZE_M / 2.0),
        yaw_rad: o.yaw_rad,
        color: o.color.rgb(),
    }
}

/// Pixel rectangle `(row_min, row_max, col_min, col_max)` that contains the
/// object's projection; `None` when it is entirely outside the image.
fn screen_bounds(o: &TableObject, camera: &Camera) -> Option<(usize, usize, usize, usize)> {
    let r = o.footprint_radius();
    let top = o.size()[2] + o.position.z
        - if o.kind == ObjectKind::Block {
            BLOCK_SIZE_M / 2.0
        } else {
            0.0
        };
    let bottom = top - o.size()[2];
    let (rows, cols) = camera.image_size();
    let (mut rmin, mut rmax, mut cmin, mut cmax) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (dx, dy, z) in [
        (-r, -r, bottom),
        (r, -r, bottom),
        (-r, r, bottom),
        (r, r, bottom),
        (-r, -r, top),
        (r, -r, top),
        (-r, r, top),
        (r, r, top),
    ] {
        let Some(p) = camera.project(&Point3::new(o.position.x + dx, o.position.y + dy, z)) else {
            // A corner behind the camera: test the whole image.
            return Some((0, rows - 1, 0, cols - 1));
        };
        rmin = rmin.min(p.row);
        rmax = rmax.max(p.row);
        cmin = cmin.min(p.col);
        cmax = cmax.max(p.col);
    }
    let clamp = |v: f64, n: usize| v.clamp(0.0, (n - 1) as f64) as usize;
    if rmax < 0.0 || cmax < 0.0 || rmin > (rows - 1) as f64 || cmin > (cols - 1) as f64 {
        return None;
    }
    Some((
        clamp(rmin.floor() - 1.0, rows),
        clamp(rmax.ceil() + 1.0, rows),
        clamp(cmin.floor() - 1.0, cols),
        clamp(cmax.ceil() + 1.0, cols),
    ))
}

/// First hit of a ray on a bowl (flat bottom, inner conical wall, outer
/// cylinder side): `t` and the surface normal.
fn intersect_bowl(
    o: &TableObject,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
) -> Option<(f64, Vector3<f64>)> {
    let q = origin - o.position;
    let d = dir;
    let (rb, rr, hh, zb) = (
        BOWL.bottom_radius_m,
        BOWL.rim_radius_m,
        BOWL.height_m,
        BOWL.bottom_z_m,
    );
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let mut consider = |t: f64, n: Vector3<f64>| {
        if t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, n));
        }
    };
    // Flat inner bottom.
    if d.z.abs() > 1e-15 {
        let t = (zb - q.z) / d.z;
        let (px, py) = (q.x + t * d.x, q.y + t * d.y);
        if px * px + py * py <= rb * rb {
            consider(t, Vector3::z());
        }
    }
    // Inner wall: radius w(z) = alpha + beta z for z in [zb, hh].
    let beta = 1.0 / BOWL.wall_slope();
    let alpha = rb - beta * zb;
    let w0 = alpha + beta * q.z;
    let a = d.x * d.x + d.y * d.y - beta * beta * d.z * d.z;
    let b = 2.0 * (q.x * d.x + q.y * d.y - beta * d.z * w0);
    let c = q.x * q.x + q.y * q.y - w0 * w0;
    for t in quadratic_roots(a, b, c) {
        let p = q + d * t;
        if (zb..=hh).contains(&p.z) {
            let r = (p.x * p.x + p.y * p.y).sqrt().max(1e-12);
            consider(t, Vector3::new(-p.x / r, -p.y / r, beta).normalize());
        }
    }
    // Outer side.
    let a = d.x * d.x + d.y * d.y;
    let b = 2.0 * (q.x * d.x + q.y * d.y);
    let c = q.x * q.x + q.y * q.y - rr * rr;
    for t in quadratic_roots(a, b, c) {
        let p = q + d * t;
        if (0.0..=hh).contains(&p.z) {
            consider(t, Vector3::new(p.x / rr, p.y / rr, 0.0));
        }
    }
    best
}

/// Whether an object blocks `light` from the surface point `p`: a cast
/// shadow (on the table, or from a bowl's wall onto its bottom).
pub(crate) fn in_shadow(objects: &[TableObject], p: &Point3<f64>, light: &Light) -> bool {
    let l = light.direction();
    let origin = p + l * 1e-4;
    // How far sideways the light ray travels while rising past the
    // tallest object (the 0.04 m block): farther objects cannot block it.
    let reach = BLOCK_SIZE_M * (l.x.hypot(l.y) / l.z) + 1e-3;
    objects.iter().any(|o| {
        let (dx, dy) = (o.position.x - p.x, o.position.y - p.y);
        if dx.hypot(dy) > o.footprint_radius() + reach {
            return false;
        }
        let hit = match o.kind {
            ObjectKind::Block => block_box(o).intersect(&origin, &l),
            ObjectKind::Bowl => intersect_bowl(o, &origin, &l),
        };
        hit.is_some()
    })
}

/// Darkens every observed point of `view` for which `shadowed` holds to
/// the ambient share of a table's shading under `light`: a point the light
/// cannot reach keeps only its ambient light.
pub(crate) fn darken_shadowed(
    view: &mut CameraView,
    camera: &Camera,
    light: &Light,
    shadowed: impl Fn(&Point3<f64>) -> bool,
) {
    let factor = light.shadow_factor();
    let cols = view.frame.depth.cols();
    let depth = view.frame.depth.as_slice();
    for (i, px) in view.frame.color.as_mut_slice().iter_mut().enumerate() {
        let d = depth[i];
        if d <= 0.0 {
            continue;
        }
        let p = camera.pixel_to_world((i % cols) as f64, (i / cols) as f64, f64::from(d));
        if shadowed(&p) {
            *px = px.map(|c| (f64::from(c) * factor).round().clamp(0.0, 255.0) as u8);
        }
    }
}

/// Real roots of `a t^2 + b t + c = 0` (the linear case included).
fn quadratic_roots(a: f64, b: f64, c: f64) -> Vec<f64> {
    if a.abs() < 1e-14 {
        return if b.abs() < 1e-14 {
            Vec::new()
        } else {
            vec![-c / b]
        };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return Vec::new();
    }
    let s = disc.sqrt();
    // The numerically stable pair.
    let q = -0.5 * (b + b.signum() * s);
    let (t1, t2) = (q / a, if q != 0.0 { c / q } else { -b / (2.0 * a) });
    vec![t1.min(t2), t1.max(t2)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::palette::Color;

    fn bowl() -> TableObject {
        TableObject {
            id: 3,
            kind: ObjectKind::Bowl,
            color: Color::Green,
            position: Point3::new(0.5, 0.0, 0.0),
            yaw_rad: 0.0,
        }
    }

    #[test]
    fn a_light_shades_by_its_direction_and_is_checked() {
        // The default light is the fixed one, face for face.
        let d = Light::default();
        for n in [Vector3::z(), Vector3::x(), Vector3::new(-0.6, 0.0, 0.8)] {
            assert_eq!(d.shade([200, 100, 50], &n), shade([200, 100, 50], &n));
        }
        // A light straight above lights a flat top fully, a side not at all.
        let above = Light::from_angles(std::f64::consts::FRAC_PI_2, 0.0).unwrap();
        assert_eq!(above.shade([100, 100, 100], &Vector3::z()), [100; 3]);
        assert_eq!(above.shade([100, 100, 100], &Vector3::x()), [55; 3]);
        // Elevation and normalisation.
        let low = Light::from_angles(30f64.to_radians(), 1.0).unwrap();
        assert!((low.elevation_rad() - 30f64.to_radians()).abs() < 1e-12);
        assert!((low.direction().norm() - 1.0).abs() < 1e-12);
        let scaled = Light::from_direction(Vector3::new(0.0, 3.0, 4.0)).unwrap();
        assert!((scaled.direction() - Vector3::new(0.0, 0.6, 0.8)).norm() < 1e-12);
        // A lower light leaves more of a shadow's darkness to the ambient.
        assert!(low.shadow_factor() > above.shadow_factor());
        for bad in [
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::zeros(),
            Vector3::new(f64::NAN, 0.0, 1.0),
        ] {
            let err = Light::from_direction(bad).unwrap_err().to_string();
            assert!(err.contains("light direction"), "{err}");
        }
    }

    #[test]
    fn a_block_casts_its_shadow_away_from_the_light() {
        let block = TableObject {
            id: 1,
            kind: ObjectKind::Block,
            color: Color::Red,
            position: Point3::new(0.5, 0.0, BLOCK_SIZE_M / 2.0),
            yaw_rad: 0.0,
        };
        // 45 degrees up: the shadow is as long as the block is tall.
        for azimuth in [0.0, 90.0, 200.0] {
            let light = Light::from_angles(45f64.to_radians(), f64::to_radians(azimuth)).unwrap();
            let towards = light.direction();
            let (ux, uy) = (towards.x, towards.y);
            let norm = ux.hypot(uy);
            let at = |dist: f64| Point3::new(0.5 + dist * ux / norm, dist * uy / norm, 0.0);
            let objects = [block];
            // Behind the block, seen from the light: in shadow.
            assert!(
                in_shadow(&objects, &at(-0.035), &light),
                "azimuth {azimuth}"
            );
            // On the light's side, and beyond the shadow's end: lit.
            assert!(
                !in_shadow(&objects, &at(0.035), &light),
                "azimuth {azimuth}"
            );
            assert!(
                !in_shadow(&objects, &at(-0.075), &light),
                "azimuth {azimuth}"
            );
        }
    }

    #[test]
    fn rays_from_above_see_the_inner_surface() {
        let o = bowl();
        let origin = Point3::new(0.5, 0.0, 1.0);
        for r in [0.0, 0.02, 0.042, 0.05, 0.0565] {
            let from = Point3::new(0.5 + r, 0.0, 1.0);
            let (t, n) = intersect_bowl(&o, &from, &-Vector3::z()).unwrap();
            let want = BOWL.inner_height(r).unwrap();
            assert!(
                (1.0 - t - want).abs() < 1e-9,
                "r {r}: hit at {}, want {want}",
                1.0 - t
            );
            assert!(n.z > 0.0);
        }
        assert!(intersect_bowl(&o, &Point3::new(0.6, 0.0, 1.0), &-Vector3::z()).is_none());
        let _ = origin;
    }

    #[test]
    fn rays_from_the_side_hit_the_outer_wall() {
        let o = bowl();
        let (t, n) = intersect_bowl(&o, &Point3::new(0.0, 0.0, 0.01), &Vector3::x()).unwrap();
        assert!((t - (0.5 - BOWL.rim_radius_m)).abs() < 1e-9);
        assert!((n - -Vector3::x()).norm() < 1e-9);
    }

    #[test]
    fn cell_max_is_the_highest_point_of_the_cell() {
        let block = TableObject {
            id: 1,
            kind: ObjectKind::Block,
            color: Color::Red,
            position: Point3::new(0.4, 0.1, 0.02),
            yaw_rad: 0.7,
        };
        let half = 0.003125 / 2.0;
        for o in [bowl(), block] {
            let sampler = TopSampler::new(&o);
            let mut rng = crate::rng::SimRng::new(1);
            for _ in 0..2000 {
                let (cx, cy) = (
                    o.position.x + rng.uniform(-0.07, 0.07),
                    o.position.y + rng.uniform(-0.07, 0.07),
                );
                // Dense sampling of the exact surface over the cell.
                let mut dense = f64::NEG_INFINITY;
                for i in 0..=20 {
                    for j in 0..=20 {
                        let (x, y) = (
                            cx - half + half * 0.1 * i as f64,
                            cy - half + half * 0.1 * j as f64,
                        );
                        if let Some(s) = o.surface_at(x, y) {
                            dense = dense.max(s.height_m);
                        }
                    }
                }
                let exact = sampler.cell_max(cx, cy, half);
                assert!(exact >= dense - 1e-12, "{exact} < {dense} at ({cx}, {cy})");
                if dense > f64::NEG_INFINITY {
                    assert!(exact - dense < 5e-4, "{exact} vs {dense} at ({cx}, {cy})");
                }
            }
        }
    }

    #[test]
    fn shading_darkens_side_faces() {
        let top = shade([200, 200, 200], &Vector3::z());
        let side = shade([200, 200, 200], &Vector3::x());
        let back = shade([200, 200, 200], &-Vector3::x());
        assert!(
            top[0] > side[0] && side[0] > back[0],
            "{top:?} {side:?} {back:?}"
        );
    }
}
