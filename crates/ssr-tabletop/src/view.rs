//! How an agent sees a scene: the direct top-down render, or the Ravens
//! rig's three RGB-D cameras fused into a heightmap.

use ssr_core::View;
use ssr_core::{HeightmapGrid, Result};
use ssr_geometry::{fuse_heightmap, Camera, RgbdFrame};

use crate::objects::TableObject;
use crate::render::{fuse_object_ids, render_cameras, render_topdown, TopDown};

/// The heightmap of `objects` as `view` sees it, with the object id of
/// each cell (from the segmentation renders, fused like the colours, for
/// [`View::Cameras`]).
pub fn render_view(objects: &[TableObject], grid: &HeightmapGrid, view: View) -> Result<TopDown> {
    match view {
        View::TopDown => Ok(render_topdown(objects, grid)),
        View::Cameras => {
            let cameras = Camera::ravens_rig();
            let views = render_cameras(objects, &cameras);
            // Ids first, so the frames can then move out of the views.
            let object_ids = fuse_object_ids(grid, &cameras, &views)?;
            let frames: Vec<RgbdFrame> = views.into_iter().map(|v| v.frame).collect();
            Ok(TopDown {
                heightmap: fuse_heightmap(grid, &cameras, &frames)?.heightmap,
                object_ids,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ColorSplit, Scene};

    #[test]
    fn both_views_see_every_object_and_names_round_trip() {
        let scene = Scene::sample(ColorSplit::Seen, 5).unwrap();
        let grid = HeightmapGrid::ravens();
        for view in [View::TopDown, View::Cameras] {
            assert_eq!(view.name().parse::<View>().unwrap(), view);
            let seen = render_view(&scene.objects, &grid, view).unwrap();
            for o in &scene.objects {
                let cells = seen
                    .object_ids
                    .as_slice()
                    .iter()
                    .filter(|&&id| u32::from(id) == o.id)
                    .count();
                assert!(cells > 30, "{view}: object {} covers {cells} cells", o.id);
            }
        }
        let cams = render_view(&scene.objects, &grid, View::Cameras).unwrap();
        let top = render_view(&scene.objects, &grid, View::TopDown).unwrap();
        assert_ne!(cams.heightmap, top.heightmap);
        assert!("fused"
            .parse::<View>()
            .unwrap_err()
            .to_string()
            .contains("topdown"));
    }
}
