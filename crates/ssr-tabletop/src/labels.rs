//! Ground-truth objects in the shared vocabulary: what the oracle detector
//! (the paper's "all mask") hands to the reasoner.

use ssr_core::{Grid, ObjectLabel, Result, Role, SceneObject, PATCH_SIZE};
use ssr_geometry::crop_patch;

use crate::objects::TableObject;
use crate::relations::RelationScene;
use crate::render::TopDown;
use crate::scene::Scene;

/// Every object of `scene` with its mask (from the top-down render), centre
/// cell, 50 x 50 colour patch and label (kind, colour, roles), and the
/// appearance measured from the render
/// ([`ssr_geometry::appearance::measure_objects`]).
///
/// Objects whose footprint covers no cell are skipped.
pub fn ground_truth_objects(scene: &Scene, topdown: &TopDown) -> Result<Vec<SceneObject>> {
    labelled_objects(&scene.objects, &|id| scene.roles(id), topdown)
}

/// [`ground_truth_objects`] of a relations-family scene: the block to pick
/// has role `Pick`, the references role `Place`; anchors, which the place
/// is not relative to, have none.
pub fn relation_ground_truth_objects(
    scene: &RelationScene,
    topdown: &TopDown,
) -> Result<Vec<SceneObject>> {
    let roles = |id: u32| {
        scene
            .roles(id)
            .into_iter()
            .filter_map(|r| match r {
                "pick" => Some(Role::Pick),
                "place" => Some(Role::Place),
                _ => None,
            })
            .collect()
    };
    labelled_objects(&scene.objects, &roles, topdown)
}

pub(crate) fn labelled_objects(
    objects: &[TableObject],
    roles: &dyn Fn(u32) -> Vec<Role>,
    topdown: &TopDown,
) -> Result<Vec<SceneObject>> {
    let grid = topdown.heightmap.grid();
    let max_id = objects.iter().map(|o| o.id).max().unwrap_or(0).min(255) as u8;
    let mut masks = topdown.masks(max_id);
    let mut out = Vec::with_capacity(objects.len());
    for o in objects {
        let Some(slot) = masks.get_mut(o.id as usize) else {
            continue;
        };
        let mask: Grid<bool> = std::mem::replace(slot, Grid::new(0, 0, false));
        if !mask.as_slice().iter().any(|&m| m) {
            continue;
        }
        let center = grid.world_to_pixel_clamped(&o.position.xy());
        let patch = crop_patch(topdown.heightmap.color(), center, PATCH_SIZE)?;
        let label = ObjectLabel {
            kind: o.kind,
            color: o.color.name().to_string(),
            roles: roles(o.id),
        };
        out.push(SceneObject::new(o.id, mask, center, patch)?.with_label(label));
    }
    // What a detector would measure of each (kind and colour from the
    // render, not from the label).
    ssr_geometry::appearance::measure_objects(&topdown.heightmap, &mut out);
    Ok(out)
}
