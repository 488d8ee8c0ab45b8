//! Visual perturbations of the camera path: what a real RGB-D rig does to
//! a scene that our renderer does not. Each is seeded, so a perturbed
//! render is a pure function of (scene, perturbations, seed), and the empty
//! set renders exactly what [`render_view`](crate::render_view) renders
//! through the cameras.
//!
//! | perturbation | what it does |
//! |---|---|
//! | `depth-noise` | Gaussian depth noise growing with range, RealSense-like (1 mm at 0.5 m, 4 mm at 1 m) |
//! | `missing-depth` | 2% of readings dropped at random, and half of those at depth edges (jumps over 1 cm) |
//! | `color-noise` | Gaussian sensor noise on each colour channel (sigma 4 of 255) |
//! | `lighting` | one intensity gain (0.75 to 1.25) and a white-balance tint (+-6% per channel) per camera |
//! | `object-colors` | each object's colour scaled per channel by up to +-10%, the same in every view |
//! | `table-color` | the table recoloured (grey to beige) with a fine texture |
//! | `camera-pose` | each camera moved by up to 3 mm and turned by up to 0.5 degree, fused with the nominal calibration |
//! | `shadows` | cast shadows of the scene's light on the table and inside the bowls (bowl walls on their bottoms) |
//! | `floor` | a checkered floor 1 mm below the table top, so that every pixel looking down has depth (Ravens' ground plane) |
//! | `arm` | a robot arm parked above the workspace at a seeded pose: it hides parts of the table from a camera and casts its shadow |
//! | `light-direction` | the scene's one light moved to a seeded direction, 35 to 75 degrees above the table from any side: every face is shaded under it, and shadows (`shadows`, `arm`) fall away from it |
//!
//! Domain randomisation for training ([`random_perturbations`]) draws from
//! [`Perturbation::RANDOMIZED`] by default. `shadows`, `floor`, `arm` and
//! `light-direction` stay out of that set, to measure perturbations never
//! trained on; [`draw_perturbations`] over [`Perturbation::ALL`] (what
//! `ProceduralDataset::with_randomization_over` and the CLI's
//! `--randomize-all` use) trains with every one.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use ssr_core::{Error, HeightmapGrid, Result, Rgb};
use ssr_geometry::{fuse_heightmap, Camera, RgbdFrame};

use crate::objects::TableObject;
use crate::render::{
    darken_shadowed, fuse_object_ids, in_shadow, render_cameras_lit, CameraView, Light, TopDown,
};
use crate::rng::SimRng;
use crate::surroundings::{add_floor, Arm};

/// One way a real rig's images differ from the renderer's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Perturbation {
    /// Range-dependent Gaussian depth noise.
    DepthNoise,
    /// Dropped depth readings, at random and at depth edges.
    MissingDepth,
    /// Colour sensor noise.
    ColorNoise,
    /// Intensity and white balance per camera.
    Lighting,
    /// Per-object colour jitter.
    ObjectColors,
    /// Table colour and texture.
    TableColor,
    /// Small camera-pose error against the nominal calibration.
    CameraPose,
    /// Cast shadows on the table and inside the bowls.
    Shadows,
    /// A floor beyond the table: depth over the whole image.
    Floor,
    /// A robot arm above the workspace, occluding and casting a shadow.
    Arm,
    /// The scene's light from another direction.
    LightDirection,
}

impl Perturbation {
    /// Every perturbation.
    pub const ALL: [Perturbation; 11] = [
        Perturbation::DepthNoise,
        Perturbation::MissingDepth,
        Perturbation::ColorNoise,
        Perturbation::Lighting,
        Perturbation::ObjectColors,
        Perturbation::TableColor,
        Perturbation::CameraPose,
        Perturbation::Shadows,
        Perturbation::Floor,
        Perturbation::Arm,
        Perturbation::LightDirection,
    ];

    /// The perturbations that domain randomisation trains with (all but
    /// [`Perturbation::Shadows`], [`Perturbation::Floor`],
    /// [`Perturbation::Arm`] and [`Perturbation::LightDirection`]).
    pub const RANDOMIZED: [Perturbation; 7] = [
        Perturbation::DepthNoise,
        Perturbation::MissingDepth,
        Perturbation::ColorNoise,
        Perturbation::Lighting,
        Perturbation::ObjectColors,
        Perturbation::TableColor,
        Perturbation::CameraPose,
    ];

    /// The perturbations that change colours only, so that they apply to
    /// a top-down render as well ([`perturb_topdown_colors`]).
    pub const PHOTOMETRIC: [Perturbation; 4] = [
        Perturbation::ColorNoise,
        Perturbation::Lighting,
        Perturbation::ObjectColors,
        Perturbation::TableColor,
    ];

    /// Whether it changes colours only.
    pub fn is_photometric(self) -> bool {
        Self::PHOTOMETRIC.contains(&self)
    }

    /// Whether domain randomisation trains with it.
    pub fn is_randomized(self) -> bool {
        Self::RANDOMIZED.contains(&self)
    }

    /// The perturbation's name (`depth-noise`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Perturbation::DepthNoise => "depth-noise",
            Perturbation::MissingDepth => "missing-depth",
            Perturbation::ColorNoise => "color-noise",
            Perturbation::Lighting => "lighting",
            Perturbation::ObjectColors => "object-colors",
            Perturbation::TableColor => "table-color",
            Perturbation::CameraPose => "camera-pose",
            Perturbation::Shadows => "shadows",
            Perturbation::Floor => "floor",
            Perturbation::Arm => "arm",
            Perturbation::LightDirection => "light-direction",
        }
    }

    /// A stream of random numbers of its own, so that adding one
    /// perturbation does not change the draws of another.
    fn rng(self, seed: u64, stream: u64) -> SimRng {
        SimRng::new(
            seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ (self as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03)
                ^ stream.wrapping_mul(0x8CB9_2BA7_2F3D_8DD7),
        )
    }
}

impl std::str::FromStr for Perturbation {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|p| p.name()).collect();
                Error::invalid_argument(
                    "perturbation",
                    format!("unknown `{s}`; expected one of {}", names.join(", ")),
                )
            })
    }
}

/// Reads a set of perturbations as a person types it: names separated by
/// commas (`arm,light-direction`), `all` for [`Perturbation::ALL`],
/// `randomized` for [`Perturbation::RANDOMIZED`], or `none`. The error
/// names the unknown word and lists the known ones.
///
/// ```
/// use ssr_tabletop::{parse_perturbations, Perturbation};
///
/// assert_eq!(parse_perturbations("all")?, Perturbation::ALL.to_vec());
/// assert_eq!(
///     parse_perturbations(" arm, shadows ")?,
///     vec![Perturbation::Arm, Perturbation::Shadows]
/// );
/// assert!(parse_perturbations("none")?.is_empty());
/// assert!(parse_perturbations("arm,fog").unwrap_err().to_string().contains("fog"));
/// # Ok::<(), ssr_core::Error>(())
/// ```
pub fn parse_perturbations(text: &str) -> Result<Vec<Perturbation>> {
    match text.trim() {
        "all" => Ok(Perturbation::ALL.to_vec()),
        "randomized" => Ok(Perturbation::RANDOMIZED.to_vec()),
        "none" | "" => Ok(Vec::new()),
        list => {
            let mut set: Vec<Perturbation> = Vec::new();
            for name in list.split(',').map(str::trim) {
                let p: Perturbation = name.parse()?;
                if !set.contains(&p) {
                    set.push(p);
                }
            }
            Ok(set)
        }
    }
}

/// Probability with which [`random_perturbations`] applies each perturbation.
pub const PERTURBATION_PROBABILITY: f64 = 0.35;

/// Domain randomisation: a seeded subset of [`Perturbation::RANDOMIZED`], each
/// perturbation drawn with [`PERTURBATION_PROBABILITY`] (about 5% of the
/// draws are clean).
pub fn random_perturbations(seed: u64) -> Vec<Perturbation> {
    draw_perturbations(&Perturbation::RANDOMIZED, seed)
}

/// A seeded subset of `candidates`, each drawn with
/// [`PERTURBATION_PROBABILITY`] in the order given (so
/// [`random_perturbations`] is this over [`Perturbation::RANDOMIZED`]).
///
/// ```
/// use ssr_tabletop::{draw_perturbations, random_perturbations, Perturbation};
///
/// assert_eq!(draw_perturbations(&Perturbation::RANDOMIZED, 9), random_perturbations(9));
/// let all = draw_perturbations(&Perturbation::ALL, 9);
/// assert!(all.iter().all(|p| Perturbation::ALL.contains(p)));
/// ```
pub fn draw_perturbations(candidates: &[Perturbation], seed: u64) -> Vec<Perturbation> {
    let mut rng = SimRng::new(seed ^ 0xA076_1D64_78BD_642F);
    candidates
        .iter()
        .copied()
        .filter(|_| rng.unit() < PERTURBATION_PROBABILITY)
        .collect()
}

/// A standard normal draw (Box-Muller).
fn normal(rng: &mut SimRng) -> f64 {
    let u = rng.unit().max(f64::MIN_POSITIVE);
    let v = rng.unit();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn scale_u8(c: u8, f: f64) -> u8 {
    (f64::from(c) * f).round().clamp(0.0, 255.0) as u8
}

/// The three cameras' views of `objects` under `perturbations` (seeded by
/// `seed`), with the cameras to fuse them with: the nominal rig, also when
/// the views were taken from jittered poses.
pub fn render_cameras_perturbed(
    objects: &[TableObject],
    perturbations: &[Perturbation],
    seed: u64,
) -> Result<(Vec<CameraView>, [Camera; 3])> {
    let nominal = Camera::ravens_rig();
    let has = |p: Perturbation| perturbations.contains(&p);
    let taken_from: Vec<Camera> = if has(Perturbation::CameraPose) {
        nominal
            .iter()
            .enumerate()
            .map(|(i, c)| jitter_pose(c, &mut Perturbation::CameraPose.rng(seed, i as u64)))
            .collect::<Result<_>>()?
    } else {
        nominal.to_vec()
    };
    // One light for every camera.
    let light = if has(Perturbation::LightDirection) {
        random_light(&mut Perturbation::LightDirection.rng(seed, 0))?
    } else {
        Light::default()
    };
    let mut views = render_cameras_lit(objects, &taken_from, &light);
    // A fixed order, whatever order the caller listed them in.
    let mut ordered: Vec<Perturbation> = perturbations.to_vec();
    ordered.sort();
    ordered.dedup();
    // One arm pose for every camera.
    let arm = has(Perturbation::Arm).then(|| Arm::sample(&mut Perturbation::Arm.rng(seed, 0)));
    for (i, view) in views.iter_mut().enumerate() {
        // The scene around the objects, then shadows: they darken the
        // surface before the sensor sees it.
        if has(Perturbation::Floor) {
            // One floor texture for every camera.
            add_floor(
                view,
                &taken_from[i],
                &light,
                &mut Perturbation::Floor.rng(seed, 0),
            );
        }
        if let Some(arm) = &arm {
            arm.draw(view, &taken_from[i], &light);
            arm.cast_shadow(view, &taken_from[i], &light);
        }
        if has(Perturbation::Shadows) {
            shadows(view, &taken_from[i], objects, &light);
        }
        for &p in &ordered {
            let mut rng = p.rng(seed, i as u64);
            match p {
                Perturbation::DepthNoise => depth_noise(view, &mut rng),
                Perturbation::MissingDepth => missing_depth(view, &mut rng),
                Perturbation::CameraPose
                | Perturbation::Shadows
                | Perturbation::Floor
                | Perturbation::Arm
                | Perturbation::LightDirection => {}
                _ => {
                    let ids = view.segmentation.as_slice();
                    let depth = view.frame.depth.as_slice();
                    // The texture's stream as the camera path has always drawn it.
                    let texture_stream = 1 + view.frame.color.cols() as u64;
                    // The table is what the sensor saw without an object id.
                    let table = |i: usize| ids[i] == 0 && depth[i] > 0.0;
                    let colors = view.frame.color.as_mut_slice();
                    recolor(p, colors, ids, table, seed, texture_stream, &mut rng);
                }
            }
        }
    }
    Ok((views, nominal))
}

/// The fused heightmap of `objects` through the perturbed cameras, with
/// the object id of each cell: [`render_view`](crate::render_view)'s camera
/// path with `perturbations` applied.
pub fn render_perturbed(
    objects: &[TableObject],
    grid: &HeightmapGrid,
    perturbations: &[Perturbation],
    seed: u64,
) -> Result<TopDown> {
    let (views, cameras) = render_cameras_perturbed(objects, perturbations, seed)?;
    let object_ids = fuse_object_ids(grid, &cameras, &views)?;
    let frames: Vec<RgbdFrame> = views.into_iter().map(|v| v.frame).collect();
    Ok(TopDown {
        heightmap: fuse_heightmap(grid, &cameras, &frames)?.heightmap,
        object_ids,
    })
}

/// Applies the colour perturbations among `perturbations` (the
/// [`Perturbation::PHOTOMETRIC`] ones) to a top-down render, as if one
/// camera had taken it: what trains a model that reads top-down patches to
/// the colours a real rig shows. Seeded like the camera path; the table is
/// every cell without an object. A perturbation of the geometry (depth,
/// pose, shadows) or of the shading (the light's direction, which needs
/// the surfaces' normals) needs the cameras and is refused, by name.
pub fn perturb_topdown_colors(
    topdown: &mut TopDown,
    perturbations: &[Perturbation],
    seed: u64,
) -> Result<()> {
    if let Some(p) = perturbations.iter().find(|p| !p.is_photometric()) {
        return Err(Error::invalid_argument(
            "top-down perturbation",
            format!(
                "`{}` needs the cameras (it changes what they measure or how surfaces are shaded), not just the colours; only {} apply to a top-down render",
                p.name(),
                Perturbation::PHOTOMETRIC.map(Perturbation::name).join(", ")
            ),
        ));
    }
    let mut ordered: Vec<Perturbation> = perturbations.to_vec();
    ordered.sort();
    ordered.dedup();
    let (color, _) = topdown.heightmap.maps_mut();
    let colors = color.as_mut_slice();
    let ids = topdown.object_ids.as_slice();
    for p in ordered {
        let table = |i: usize| ids[i] == 0;
        recolor(p, colors, ids, table, seed, 1, &mut p.rng(seed, 0));
    }
    Ok(())
}

fn jitter_pose(camera: &Camera, rng: &mut SimRng) -> Result<Camera> {
    let shift = Vector3::new(
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
    ) * (0.003 / 3f64.sqrt());
    let axis = Vector3::new(normal(rng), normal(rng), normal(rng));
    let angle = rng.uniform(-0.5, 0.5).to_radians();
    let turn = UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
    let pose = camera.world_from_camera();
    let moved = Isometry3::from_parts(
        Translation3::from(pose.translation.vector + shift),
        turn * pose.rotation,
    );
    Camera::new(
        camera.image_size(),
        *camera.intrinsics(),
        camera.z_range(),
        moved,
    )
}

/// Darkens the surface points near the table (the table, bowl bottoms)
/// that an object hides from `light` to the ambient share of their
/// shading.
fn shadows(view: &mut CameraView, camera: &Camera, objects: &[TableObject], light: &Light) {
    darken_shadowed(view, camera, light, |p| {
        p.z < 0.01 && in_shadow(objects, p, light)
    });
}

/// A light 35 to 75 degrees above the table, from any side (the renderer's
/// fixed light is at 69 degrees).
fn random_light(rng: &mut SimRng) -> Result<Light> {
    let elevation = rng.uniform(35.0, 75.0).to_radians();
    let azimuth = rng.uniform(0.0, 360.0).to_radians();
    Light::from_angles(elevation, azimuth)
}

/// Applies photometric perturbation `p` to `colors` (object ids `ids`,
/// table cells where `table` holds); other perturbations are left to the
/// camera path.
fn recolor(
    p: Perturbation,
    colors: &mut [Rgb],
    ids: &[u8],
    table: impl Fn(usize) -> bool,
    seed: u64,
    texture_stream: u64,
    rng: &mut SimRng,
) {
    match p {
        Perturbation::ObjectColors => object_colors(colors, ids, seed),
        Perturbation::TableColor => table_color(colors, table, seed, texture_stream),
        Perturbation::Lighting => lighting(colors, rng),
        Perturbation::ColorNoise => color_noise(colors, rng),
        Perturbation::DepthNoise
        | Perturbation::MissingDepth
        | Perturbation::CameraPose
        | Perturbation::Shadows
        | Perturbation::Floor
        | Perturbation::Arm
        | Perturbation::LightDirection => {}
    }
}

fn object_colors(colors: &mut [Rgb], ids: &[u8], seed: u64) {
    // One factor per object id and channel, the same in every camera.
    let mut factors = [[1f64; 3]; 256];
    for (id, f) in factors.iter_mut().enumerate().skip(1) {
        let mut rng = Perturbation::ObjectColors.rng(seed, 1000 + id as u64);
        *f = [0; 3].map(|_| rng.uniform(0.9, 1.1));
    }
    for (px, &id) in colors.iter_mut().zip(ids) {
        if id != 0 {
            let f = factors[usize::from(id)];
            *px = [0, 1, 2].map(|c| scale_u8(px[c], f[c]));
        }
    }
}

fn table_color(colors: &mut [Rgb], table: impl Fn(usize) -> bool, seed: u64, stream: u64) {
    let mut rng = Perturbation::TableColor.rng(seed, 0);
    // Between a cool grey and a beige, the same for every camera.
    let t = rng.unit();
    let base = [0.0, 1.0, 2.0].map(|c: f64| 0.85 + t * 0.15 * (1.0 - c) + rng.uniform(-0.03, 0.03));
    let mut texture = Perturbation::TableColor.rng(seed, stream);
    for (i, px) in colors.iter_mut().enumerate() {
        if table(i) {
            let grain = 1.0 + 0.04 * normal(&mut texture);
            *px = [0, 1, 2].map(|c| scale_u8(px[c], base[c] * grain));
        }
    }
}

fn lighting(colors: &mut [Rgb], rng: &mut SimRng) {
    let gain = rng.uniform(0.75, 1.25);
    let tint = [0; 3].map(|_| gain * rng.uniform(0.94, 1.06));
    for px in colors {
        *px = [0, 1, 2].map(|c| scale_u8(px[c], tint[c]));
    }
}

fn color_noise(colors: &mut [Rgb], rng: &mut SimRng) {
    for px in colors {
        *px = px.map(|c| (f64::from(c) + 4.0 * normal(rng)).round().clamp(0.0, 255.0) as u8);
    }
}

fn depth_noise(view: &mut CameraView, rng: &mut SimRng) {
    for d in view.frame.depth.as_mut_slice() {
        if *d > 0.0 {
            let z = f64::from(*d);
            // RealSense D4xx: error grows with the square of the range.
            let sigma = 0.004 * z * z;
            *d = (z + sigma * normal(rng)).max(1e-3) as f32;
        }
    }
}

fn missing_depth(view: &mut CameraView, rng: &mut SimRng) {
    let (rows, cols) = (view.frame.depth.rows(), view.frame.depth.cols());
    let original = view.frame.depth.clone();
    let at = |r: usize, c: usize| original[(r, c)];
    for r in 0..rows {
        for c in 0..cols {
            let d = at(r, c);
            if d <= 0.0 {
                continue;
            }
            let edge = [
                (r.wrapping_sub(1), c),
                (r + 1, c),
                (r, c.wrapping_sub(1)),
                (r, c + 1),
            ]
            .into_iter()
            .any(|(rr, cc)| rr < rows && cc < cols && (at(rr, cc) - d).abs() > 0.01);
            let p = if edge { 0.5 } else { 0.02 };
            if rng.unit() < p {
                view.frame.depth[(r, c)] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{render_view, ColorSplit, Scene};
    use ssr_core::View;

    #[test]
    fn the_light_direction_reshades_without_moving_anything() {
        let scene = Scene::sample(ColorSplit::Seen, 4).unwrap();
        let (plain, _) = render_cameras_perturbed(&scene.objects, &[], 3).unwrap();
        let (lit, _) =
            render_cameras_perturbed(&scene.objects, &[Perturbation::LightDirection], 3).unwrap();
        let light = random_light(&mut Perturbation::LightDirection.rng(3, 0)).unwrap();
        assert!(light != Light::default());
        let table = light.shade(crate::render::TABLE_RGB, &Vector3::z());
        for (p, l) in plain.iter().zip(&lit) {
            assert!(p.frame.depth == l.frame.depth);
            assert!(p.segmentation == l.segmentation);
            // Every table pixel has the new light's shade of the table.
            let depth = l.frame.depth.as_slice();
            for (i, (&id, c)) in l
                .segmentation
                .as_slice()
                .iter()
                .zip(l.frame.color.as_slice())
                .enumerate()
            {
                if id == 0 && depth[i] > 0.0 {
                    assert_eq!(*c, table, "table pixel {i}");
                }
            }
        }
        // Its shadows differ from the fixed light's.
        let shadows = |extra: &[Perturbation]| {
            let mut ps = vec![Perturbation::Shadows];
            ps.extend_from_slice(extra);
            render_cameras_perturbed(&scene.objects, &ps, 3).unwrap().0
        };
        let (fixed, moved) = (shadows(&[]), shadows(&[Perturbation::LightDirection]));
        let darkened = |views: &[CameraView], reference: &[CameraView]| -> Vec<usize> {
            let (v, r) = (&views[0].frame.color, &reference[0].frame.color);
            (0..v.as_slice().len())
                .filter(|&i| v.as_slice()[i] != r.as_slice()[i])
                .collect()
        };
        let fixed_dark = darkened(&fixed, &plain);
        let moved_dark = darkened(&moved, &lit);
        assert!(!fixed_dark.is_empty() && !moved_dark.is_empty());
        assert!(fixed_dark != moved_dark, "the shadows move with the light");
    }

    #[test]
    fn no_perturbation_renders_the_camera_view_and_each_is_seeded() {
        let scene = Scene::sample(ColorSplit::Seen, 2).unwrap();
        let grid = HeightmapGrid::ravens();
        let plain = render_view(&scene.objects, &grid, View::Cameras).unwrap();
        assert!(render_perturbed(&scene.objects, &grid, &[], 7).unwrap() == plain);
        let (plain_views, _) = render_cameras_perturbed(&scene.objects, &[], 7).unwrap();
        for p in Perturbation::ALL {
            let views = |seed| {
                render_cameras_perturbed(&scene.objects, &[p], seed)
                    .unwrap()
                    .0
            };
            let (a, b, c) = (views(7), views(7), views(8));
            // (assert! rather than assert_eq!: a view is too long to print.)
            assert!(a == b, "{}: same seed, same views", p.name());
            assert!(a != plain_views, "{}: changes the views", p.name());
            // Shadows follow from the scene alone; the rest draw noise.
            let seeded = p != Perturbation::Shadows;
            assert!(
                (a != c) == seeded,
                "{}: another seed changes the views exactly when it draws noise",
                p.name()
            );
            // What the heightmap holds changes too, but for the floor:
            // it lies beyond the table, outside the workspace.
            let fused = render_perturbed(&scene.objects, &grid, &[p], 7).unwrap();
            assert_eq!(
                fused.heightmap == plain.heightmap,
                p == Perturbation::Floor,
                "{}",
                p.name()
            );
            assert_eq!(p.name().parse::<Perturbation>().unwrap(), p);
        }
        let all = render_perturbed(&scene.objects, &grid, &Perturbation::ALL, 7).unwrap();
        let reordered: Vec<Perturbation> = Perturbation::ALL.iter().rev().copied().collect();
        assert!(render_perturbed(&scene.objects, &grid, &reordered, 7).unwrap() == all);
        assert!("fog".parse::<Perturbation>().is_err());
    }

    #[test]
    fn a_top_down_render_takes_the_colour_perturbations_and_refuses_the_others() {
        let scene = Scene::sample(ColorSplit::Seen, 3).unwrap();
        let grid = HeightmapGrid::ravens();
        let plain = crate::render_topdown(&scene.objects, &grid);
        let mut same = plain.clone();
        perturb_topdown_colors(&mut same, &[], 5).unwrap();
        assert!(same == plain, "no perturbation, no change");
        for p in Perturbation::PHOTOMETRIC {
            let run = |seed| {
                let mut t = plain.clone();
                perturb_topdown_colors(&mut t, &[p], seed).unwrap();
                t
            };
            let (a, b, c) = (run(5), run(5), run(6));
            assert!(a == b, "{}: same seed, same colours", p.name());
            assert!(
                a.heightmap.color() != plain.heightmap.color(),
                "{}",
                p.name()
            );
            assert!(a.heightmap.color() != c.heightmap.color(), "{}", p.name());
            assert!(a.heightmap.height() == plain.heightmap.height());
            assert!(a.object_ids == plain.object_ids);
        }
        // Object colours touch objects only, the table colour the table only.
        let mut objects = plain.clone();
        perturb_topdown_colors(&mut objects, &[Perturbation::ObjectColors], 5).unwrap();
        let mut table = plain.clone();
        perturb_topdown_colors(&mut table, &[Perturbation::TableColor], 5).unwrap();
        let ids = plain.object_ids.as_slice();
        let before = plain.heightmap.color().as_slice();
        for (i, &id) in ids.iter().enumerate() {
            if id == 0 {
                assert_eq!(objects.heightmap.color().as_slice()[i], before[i]);
            } else {
                assert_eq!(table.heightmap.color().as_slice()[i], before[i]);
            }
        }
        for p in [
            Perturbation::DepthNoise,
            Perturbation::MissingDepth,
            Perturbation::CameraPose,
            Perturbation::Shadows,
            Perturbation::Floor,
            Perturbation::Arm,
            Perturbation::LightDirection,
        ] {
            let mut t = plain.clone();
            let err = perturb_topdown_colors(&mut t, &[Perturbation::Lighting, p], 5)
                .unwrap_err()
                .to_string();
            assert!(err.contains(p.name()), "{err}");
            assert!(t == plain, "a refused call changes nothing");
        }
    }
}
