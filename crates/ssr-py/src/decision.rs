//! What a decision gives back: poses, detections, the selection, the
//! confidence, and the heatmaps and heightmap as numpy arrays.

use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use ssr_core::instruction::COLOR_WORDS;
use ssr_core::{Heightmap, SceneObject};
use ssr_pipeline::{explanation_panel, CascadeDecision, PanelInputs};

use crate::arrays::{float_array, float_stack, mask_array, rgb_array};
use crate::errors::OrPyErr;
use crate::program::Program;

/// Python's repr of a bool.
pub fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

/// Python's repr of an optional string.
fn py_str(s: Option<&str>) -> String {
    s.map_or_else(|| "None".into(), |s| format!("'{s}'"))
}

/// A gripper pose: a world-frame position in metres (x forward from the
/// robot base, y left, z up, table top at z = 0) and a rotation about
/// world +z in radians.
#[pyclass(module = "ssr", frozen, from_py_object)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// `(x, y, z)`, metres.
    #[pyo3(get)]
    pub position: (f64, f64, f64),
    /// Rotation about world +z, radians.
    #[pyo3(get)]
    pub yaw: f64,
}

#[pymethods]
impl Pose {
    /// A pose from a position `(x, y, z)` in metres and a yaw in radians.
    #[new]
    #[pyo3(signature = (position, yaw = 0.0))]
    fn py_new(position: (f64, f64, f64), yaw: f64) -> Self {
        Self { position, yaw }
    }

    fn __repr__(&self) -> String {
        let (x, y, z) = self.position;
        format!(
            "Pose(position=({x:.4}, {y:.4}, {z:.4}), yaw={:.4})",
            self.yaw
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self == other
    }
}

impl From<ssr_core::Pose> for Pose {
    fn from(p: ssr_core::Pose) -> Self {
        Self {
            position: (p.position.x, p.position.y, p.position.z),
            yaw: p.yaw_rad,
        }
    }
}

impl From<Pose> for ssr_core::Pose {
    fn from(p: Pose) -> Self {
        let (x, y, z) = p.position;
        ssr_core::Pose {
            position: nalgebra::Point3::new(x, y, z),
            yaw_rad: p.yaw,
        }
    }
}

/// One object the detector found, with what it measured and the reasoner's
/// score.
#[pyclass(module = "ssr", frozen)]
#[derive(Debug, Clone)]
pub struct DetectedObject {
    object: SceneObject,
    /// The object's id within this decision.
    #[pyo3(get)]
    id: u32,
    /// Its centre cell on the heightmap, `(row, col)`.
    #[pyo3(get)]
    pixel: (usize, usize),
    /// Its centre in the world frame, metres.
    #[pyo3(get)]
    position: (f64, f64, f64),
    /// The reasoner's relevance score for the place (0 to 1).
    #[pyo3(get)]
    score: f32,
    /// True when the selection kept it (it shapes the attention map).
    #[pyo3(get)]
    selected: bool,
}

#[pymethods]
impl DetectedObject {
    /// `"block"` or `"bowl"`, as measured from its shape; `None` when the
    /// detector reports no appearance.
    #[getter]
    fn kind(&self) -> Option<&'static str> {
        self.object.appearance.map(|a| a.kind.noun())
    }

    /// Its colour in CIELAB (D65) after white balance against the table,
    /// `(L, a, b)`; `None` when the detector reports no appearance.
    #[getter]
    fn lab(&self) -> Option<(f32, f32, f32)> {
        self.object
            .appearance
            .map(|a| (a.lab[0], a.lab[1], a.lab[2]))
    }

    /// The colour word whose lexicon colour lies nearest its measured one.
    #[getter]
    fn color(&self) -> Option<&'static str> {
        self.object
            .appearance
            .and_then(|a| a.nearest_color(COLOR_WORDS))
    }

    /// Its highest surface above the table, metres.
    #[getter]
    fn height_m(&self) -> Option<f32> {
        self.object.appearance.map(|a| a.height_m)
    }

    /// The area of its footprint, square metres.
    #[getter]
    fn footprint_m2(&self) -> Option<f32> {
        self.object.appearance.map(|a| a.footprint_m2)
    }

    /// Its cells on the heightmap, a `bool` array of the heightmap's shape.
    #[getter]
    fn mask<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        mask_array(py, &self.object.mask)
    }

    fn __repr__(&self) -> String {
        format!(
            "DetectedObject(id={}, kind={}, color={}, score={:.3}, selected={})",
            self.id,
            py_str(self.kind()),
            py_str(self.color()),
            self.score,
            py_bool(self.selected)
        )
    }
}

/// One decision of the cascade: where to pick and place, and everything it
/// was decided from.
#[pyclass(module = "ssr", frozen)]
#[derive(Debug, Clone)]
pub struct Decision {
    decision: CascadeDecision,
    heightmap: Heightmap,
    instruction: String,
    program: Program,
}

impl Decision {
    /// Wraps a cascade decision on `heightmap` for `instruction`, read as
    /// (or given) `program`.
    pub fn new(
        decision: CascadeDecision,
        heightmap: Heightmap,
        instruction: String,
        program: Program,
    ) -> Self {
        Self {
            decision,
            heightmap,
            instruction,
            program,
        }
    }

    /// The poses as the crates give them.
    pub fn action(&self) -> ssr_core::Action {
        self.decision.affordance.action
    }
}

#[pymethods]
impl Decision {
    /// Where to pick.
    #[getter]
    fn pick(&self) -> Pose {
        self.action().pick.into()
    }

    /// Where to place the picked block.
    #[getter]
    fn place(&self) -> Pose {
        self.action().place.into()
    }

    /// The instruction as given.
    #[getter]
    fn instruction(&self) -> &str {
        &self.instruction
    }

    /// The instruction as the models read it (the paper's wording).
    #[getter]
    fn canonical_instruction(&self) -> String {
        self.decision.affordance.text.clone()
    }

    /// The program decided on (read from the instruction, or given).
    #[getter]
    fn program(&self) -> Program {
        self.program.clone()
    }

    /// The detected objects, with the reasoner's scores.
    #[getter]
    fn objects(&self) -> Vec<DetectedObject> {
        let d = &self.decision;
        d.objects
            .iter()
            .zip(&d.relevance.scores)
            .map(|(o, &score)| {
                let p = self.heightmap.pixel_to_world(o.center).unwrap_or_default();
                DetectedObject {
                    object: o.clone(),
                    id: o.id,
                    pixel: (o.center.row, o.center.col),
                    position: (p.x, p.y, p.z),
                    score,
                    selected: d.attention.selected.contains(&o.id),
                }
            })
            .collect()
    }

    /// Ids of the objects the selection kept for the place.
    #[getter]
    fn selected(&self) -> Vec<u32> {
        self.decision.attention.selected.clone()
    }

    /// Id of the object the pick was restricted to, if the cascade guides
    /// the pick.
    #[getter]
    fn pick_object(&self) -> Option<u32> {
        self.decision.pick_object
    }

    /// The target place `(x, y)` (world metres) computed from the selected
    /// references that weighted the place heatmap, if the cascade guides
    /// the place and the selection had the relation's number of objects.
    #[getter]
    fn place_target(&self) -> Option<(f64, f64)> {
        self.decision.place_target.map(|[x, y]| (x, y))
    }

    /// The decision's confidence: the lower of the pick and place peaks.
    #[getter]
    fn confidence(&self) -> f32 {
        self.decision.affordance.confidence()
    }

    /// The pick heatmap's peak probability.
    #[getter]
    fn pick_peak(&self) -> f32 {
        self.decision.affordance.pick_peak()
    }

    /// The place heatmap's peak probability.
    #[getter]
    fn place_peak(&self) -> f32 {
        self.decision.affordance.place_peak()
    }

    /// The lowest score of a selected object minus the highest of an
    /// unselected one.
    #[getter]
    fn relevance_margin(&self) -> f32 {
        self.decision.relevance_margin()
    }

    /// The chosen pick cell, `(row, col)` of the heightmap.
    #[getter]
    fn pick_cell(&self) -> (usize, usize) {
        let p = self.decision.affordance.pick_cell;
        (p.row, p.col)
    }

    /// The chosen place, `(rotation index, row, col)`.
    #[getter]
    fn place_cell(&self) -> (usize, usize, usize) {
        let (r, p) = self.decision.affordance.place_cell;
        (r, p.row, p.col)
    }

    /// Pick probabilities, `float32` of the heightmap's shape `(H, W)`.
    #[getter]
    fn pick_heatmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        float_array(py, &self.decision.affordance.pick.probs)
    }

    /// Place probabilities, `float32` of shape `(rotations, H, W)`.
    #[getter]
    fn place_heatmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        float_stack(py, &self.decision.affordance.place.probs)
    }

    /// The attention map the affordance network read: the selected objects'
    /// colours, `uint8` of shape `(H, W, 3)`.
    #[getter]
    fn attention<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        rgb_array(py, &self.decision.attention.image)
    }

    /// Heights above the table in metres, `float32` of shape `(H, W)`
    /// (row = world y, column = world x).
    #[getter]
    fn heightmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        float_array(py, self.heightmap.height())
    }

    /// The fused colour map, `uint8` of shape `(H, W, 3)`.
    #[getter]
    fn color_heightmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        rgb_array(py, self.heightmap.color())
    }

    /// The explanation panel (scene, detections, attention, heatmaps,
    /// poses), `uint8` of shape `(H, W, 3)`.
    fn panel<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let image = explanation_panel(&PanelInputs::from_cascade(
            &self.instruction,
            &self.heightmap,
            &self.decision,
        ));
        rgb_array(py, &image)
    }

    /// Writes the explanation panel to a PNG file.
    fn save_panel(&self, path: std::path::PathBuf) -> PyResult<()> {
        let image = explanation_panel(&PanelInputs::from_cascade(
            &self.instruction,
            &self.heightmap,
            &self.decision,
        ));
        ssr_core::io::write_rgb_png(&path, &image).py_err()
    }

    fn __repr__(&self) -> String {
        format!(
            "Decision(pick={}, place={}, selected={:?}, confidence={:.4})",
            self.pick().__repr__(),
            self.place().__repr__(),
            self.decision.attention.selected,
            self.confidence()
        )
    }
}
