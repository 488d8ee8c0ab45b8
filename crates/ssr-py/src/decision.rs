//! What a decision gives back: poses, detections, the selection, the
//! confidence, and the heatmaps and heightmap as numpy arrays.

use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use ssr_core::instruction::COLOR_WORDS;
use ssr_core::{Heightmap, SceneObject};
use ssr_pipeline::{explanation_panel, CascadeDecision, LoopDecision, PanelInputs};

use crate::arrays::{float_array, float_stack, mask_array, rgb_array};
use crate::errors::{OrPyErr, SsrError};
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

    /// Its colour in CIELAB (D65), after the detector's bounded white
    /// balance against the table, `(L, a, b)`; `None` when the detector
    /// reports no appearance.
    #[getter]
    fn lab(&self) -> Option<(f32, f32, f32)> {
        self.object
            .appearance
            .map(|a| (a.lab[0], a.lab[1], a.lab[2]))
    }

    /// The colour word that names its measured colour best (the naming's word colours: measured for the seen colours, the lexicon's for others).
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
    decision: Option<CascadeDecision>,
    heightmap: Heightmap,
    instruction: String,
    program: Program,
    step: Option<usize>,
    remaining: Program,
}

impl Decision {
    /// Wraps a closed-loop decision on `heightmap` for `instruction`, read
    /// as (or given) `program`.
    pub fn new(decided: LoopDecision, heightmap: Heightmap, instruction: String) -> Self {
        Self {
            decision: decided.decision,
            heightmap,
            instruction,
            program: Program {
                program: decided.program,
            },
            step: decided.step,
            remaining: Program {
                program: decided.remaining,
            },
        }
    }

    /// The move, or the error a done decision raises when asked for one.
    fn made(&self) -> PyResult<&CascadeDecision> {
        self.decision.as_ref().ok_or_else(|| {
            SsrError::new_err(
                "this decision is done: nothing is left to do on the table, so it has no move",
            )
        })
    }

    /// The poses as the crates give them.
    pub fn action(&self) -> PyResult<ssr_core::Action> {
        Ok(self.made()?.affordance.action)
    }
}

#[pymethods]
impl Decision {
    /// Where to pick.
    #[getter]
    fn pick(&self) -> PyResult<Pose> {
        Ok(self.action()?.pick.into())
    }

    /// Where to place the picked block.
    #[getter]
    fn place(&self) -> PyResult<Pose> {
        Ok(self.action()?.place.into())
    }

    /// The instruction as given.
    #[getter]
    fn instruction(&self) -> &str {
        &self.instruction
    }

    /// The instruction as the models read it (the paper's wording).
    #[getter]
    fn canonical_instruction(&self) -> PyResult<String> {
        Ok(self.made()?.affordance.text.clone())
    }

    /// The program decided on (read from the instruction, or given).
    #[getter]
    fn program(&self) -> Program {
        self.program.clone()
    }

    /// True when nothing is left to do on the table (the program is empty,
    /// or its set steps are all in place): the decision has no move, and
    /// asking for one raises `ssr.SsrError`.
    #[getter]
    fn done(&self) -> bool {
        self.decision.is_none()
    }

    /// The index of the program's step this move serves; `None` when done.
    #[getter]
    fn step(&self) -> Option<usize> {
        self.step
    }

    /// The program still to do after this move: pass it as `program` to
    /// the next `decide`, on the table as the move left it.
    #[getter]
    fn remaining(&self) -> Program {
        self.remaining.clone()
    }

    /// The detected objects, with the reasoner's scores.
    #[getter]
    fn objects(&self) -> PyResult<Vec<DetectedObject>> {
        let d = self.made()?;
        Ok(d.objects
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
            .collect())
    }

    /// Ids of the objects the selection kept for the place.
    #[getter]
    fn selected(&self) -> PyResult<Vec<u32>> {
        Ok(self.made()?.attention.selected.clone())
    }

    /// Id of the object the pick was restricted to, if the cascade guides
    /// the pick.
    #[getter]
    fn pick_object(&self) -> PyResult<Option<u32>> {
        Ok(self.made()?.pick_object)
    }

    /// The target place `(x, y)` (world metres) computed from the selected
    /// references that weighted the place heatmap, if the cascade guides
    /// the place and the selection had the relation's number of objects.
    #[getter]
    fn place_target(&self) -> PyResult<Option<(f64, f64)>> {
        Ok(self.made()?.place_target.map(|[x, y]| (x, y)))
    }

    /// The decision's confidence: the lower of the pick and place peaks.
    #[getter]
    fn confidence(&self) -> PyResult<f32> {
        Ok(self.made()?.affordance.confidence())
    }

    /// The pick heatmap's peak probability.
    #[getter]
    fn pick_peak(&self) -> PyResult<f32> {
        Ok(self.made()?.affordance.pick_peak())
    }

    /// The place heatmap's peak probability.
    #[getter]
    fn place_peak(&self) -> PyResult<f32> {
        Ok(self.made()?.affordance.place_peak())
    }

    /// The lowest score of a selected object minus the highest of an
    /// unselected one.
    #[getter]
    fn relevance_margin(&self) -> PyResult<f32> {
        Ok(self.made()?.relevance_margin())
    }

    /// The chosen pick cell, `(row, col)` of the heightmap.
    #[getter]
    fn pick_cell(&self) -> PyResult<(usize, usize)> {
        let p = self.made()?.affordance.pick_cell;
        Ok((p.row, p.col))
    }

    /// The chosen place, `(rotation index, row, col)`.
    #[getter]
    fn place_cell(&self) -> PyResult<(usize, usize, usize)> {
        let (r, p) = self.made()?.affordance.place_cell;
        Ok((r, p.row, p.col))
    }

    /// Pick probabilities, `float32` of the heightmap's shape `(H, W)`.
    #[getter]
    fn pick_heatmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        float_array(py, &self.made()?.affordance.pick.probs)
    }

    /// Place probabilities, `float32` of shape `(rotations, H, W)`.
    #[getter]
    fn place_heatmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        float_stack(py, &self.made()?.affordance.place.probs)
    }

    /// The attention map the affordance network read: the selected objects'
    /// colours, `uint8` of shape `(H, W, 3)`.
    #[getter]
    fn attention<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        rgb_array(py, &self.made()?.attention.image)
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
            self.made()?,
        ));
        rgb_array(py, &image)
    }

    /// Writes the explanation panel to a PNG file.
    fn save_panel(&self, path: std::path::PathBuf) -> PyResult<()> {
        let image = explanation_panel(&PanelInputs::from_cascade(
            &self.instruction,
            &self.heightmap,
            self.made()?,
        ));
        ssr_core::io::write_rgb_png(&path, &image).py_err()
    }

    fn __repr__(&self) -> String {
        match (&self.decision, self.step) {
            (Some(d), Some(step)) => format!(
                "Decision(step={step}, pick={}, place={}, selected={:?}, confidence={:.4}, remaining={} step(s))",
                Pose::from(d.affordance.action.pick).__repr__(),
                Pose::from(d.affordance.action.place).__repr__(),
                d.attention.selected,
                d.affordance.confidence(),
                self.remaining.program.steps.len()
            ),
            _ => "Decision(done=True)".to_string(),
        }
    }
}
