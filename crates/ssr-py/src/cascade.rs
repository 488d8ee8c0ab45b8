//! `ssr.Cascade`: the trained `ssr-detector` agent, deciding on a recorded
//! episode or on camera arrays, with the GIL released while it works.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use candle_core::Device;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use ssr_core::{HeightmapGrid, Observation};
use ssr_geometry::episode::camera_from_entry_json;
use ssr_geometry::{Episode, RgbdFrame};
use ssr_pipeline::TrainedCascade;

use crate::arrays::{depth_image, rgb_image};
use crate::decision::Decision;
use crate::errors::{invalid, OrPyErr, SsrError};
use crate::program::Program;

/// The trained cascade (detector, reasoner, attention map, affordance
/// network) on the CPU.
///
/// Build it with `Cascade.shipped()` or `Cascade.from_dirs(reasoner,
/// affordance)`, then call `decide`. One cascade may be shared by threads:
/// decisions run one at a time, without the GIL.
#[pyclass(module = "ssr", frozen)]
pub struct Cascade {
    policy: Mutex<TrainedCascade>,
}

/// The settings a caller may replace when building a cascade (`None`
/// keeps the checkpoint's or the default).
#[derive(Debug, Clone, Default)]
struct Settings {
    min_confidence: Option<f32>,
    exposure_strength: Option<f32>,
    naming_margin: Option<f32>,
    same_color_spread: Option<f32>,
    joined_lead: Option<f32>,
    min_light: Option<f32>,
    joined_gap: Option<f32>,
    word_colors: Option<PathBuf>,
}

impl Settings {
    /// Applies the given settings to `policy`, naming any out of range.
    fn apply(self, policy: &mut TrainedCascade) -> PyResult<()> {
        let unit = |name: &str, v: f32| {
            if v.is_finite() && (0.0..=1.0).contains(&v) {
                Ok(v)
            } else {
                Err(invalid(format!("`{name}` must lie in [0, 1], found {v}")))
            }
        };
        if let Some(c) = self.min_confidence {
            policy.min_confidence = unit("min_confidence", c)?;
        }
        if let Some(s) = self.exposure_strength {
            let s = unit("exposure_strength", s)?;
            if let Some(exposure) = &mut policy.exposure {
                exposure.strength = s;
            }
        }
        let mut naming = policy.naming.clone();
        if let Some(path) = &self.word_colors {
            let colors = ssr_core::word_colors::WordColors::from_file(path)
                .map_err(|e| invalid(format!("`word_colors` {}: {e}", path.display())))?;
            naming.colors = Some(std::sync::Arc::new(colors));
        }
        if let Some(m) = self.naming_margin {
            naming.margin = m;
        }
        if let Some(s) = self.same_color_spread {
            naming.same_color_spread = s;
        }
        if let Some(l) = self.joined_lead {
            naming.joined_lead = l;
        }
        if let Some(l) = self.min_light {
            naming.min_light = l;
        }
        if let Some(g) = self.joined_gap {
            naming.joined_gap = g;
        }
        naming.validate().py_err()?;
        policy.set_naming(naming);
        Ok(())
    }
}

impl Cascade {
    fn load(
        py: Python<'_>,
        load: impl FnOnce() -> ssr_core::Result<TrainedCascade> + Send,
        settings: Settings,
    ) -> PyResult<Self> {
        let mut policy = py.detach(load).py_err()?;
        settings.apply(&mut policy)?;
        Ok(Self {
            policy: Mutex::new(policy),
        })
    }
}

/// Fuses the camera arrays of `decide` into the Ravens heightmap grid (or
/// the given one).
#[allow(clippy::too_many_arguments)]
fn episode_from_arrays(
    py: Python<'_>,
    instruction: &str,
    colors: &Bound<'_, PyAny>,
    depths: &Bound<'_, PyAny>,
    cameras: &Bound<'_, PyAny>,
    workspace_bounds: Option<[[f64; 2]; 3]>,
    pixel_size: Option<f64>,
) -> PyResult<Episode> {
    fn as_list<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Vec<Bound<'py, PyAny>>> {
        if obj.is_instance_of::<PyList>() || obj.is_instance_of::<pyo3::types::PyTuple>() {
            obj.try_iter()?.collect()
        } else {
            Err(invalid(format!(
                "`{name}` must be a list with one entry per camera"
            )))
        }
    }
    let (colors, depths, cameras) = (
        as_list(colors, "colors")?,
        as_list(depths, "depths")?,
        as_list(cameras, "cameras")?,
    );
    if colors.len() != cameras.len() || depths.len() != cameras.len() {
        return Err(invalid(format!(
            "`colors`, `depths` and `cameras` need one entry per camera each, found {}, {} and {}",
            colors.len(),
            depths.len(),
            cameras.len()
        )));
    }
    // Camera entries may hold numpy arrays: json.dumps turns them into
    // lists through `tolist`.
    let dumps = py.import("json")?.getattr("dumps")?;
    let tolist = py
        .import("operator")?
        .getattr("methodcaller")?
        .call1(("tolist",))?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("default", tolist)?;
    let mut parsed = Vec::with_capacity(cameras.len());
    let mut frames = Vec::with_capacity(cameras.len());
    for (i, ((color, depth), camera)) in colors.iter().zip(&depths).zip(&cameras).enumerate() {
        if !camera.is_instance_of::<PyDict>() {
            return Err(invalid(format!(
                "`cameras[{i}]` must be a dict of the episode format (image_size, intrinsics, \
                 position, rotation, zrange)"
            )));
        }
        let text: String = dumps
            .call((camera,), Some(&kwargs))
            .map_err(|e| invalid(format!("`cameras[{i}]` is not JSON-like: {e}")))?
            .extract()?;
        let camera = camera_from_entry_json(&text, &format!("cameras[{i}]")).py_err()?;
        let frame = RgbdFrame::new(
            rgb_image(color, &format!("colors[{i}]"))?,
            depth_image(depth, &format!("depths[{i}]"))?,
        )
        .py_err()?;
        frame
            .check_size(&camera, &format!("cameras[{i}]"))
            .py_err()?;
        parsed.push(camera);
        frames.push(frame);
    }
    let grid = match (workspace_bounds, pixel_size) {
        (None, None) => HeightmapGrid::ravens(),
        (bounds, size) => {
            let ravens = HeightmapGrid::ravens();
            let bounds = match bounds {
                Some(b) => ssr_core::WorkspaceBounds::from_array(b).py_err()?,
                None => *ravens.bounds(),
            };
            HeightmapGrid::new(bounds, size.unwrap_or(ravens.pixel_size_m())).py_err()?
        }
    };
    Episode::from_cameras(instruction, &parsed, frames, grid).py_err()
}

#[pymethods]
impl Cascade {
    /// The cascade with the shipped weights (`weights/reasoner` and
    /// `weights/cliport-oracle` of the checkout the package was built
    /// from, or under `$SSR_WEIGHTS`).
    ///
    /// `min_confidence` replaces the default refusal threshold (0.0002; 0
    /// refuses nothing on confidence); `exposure_strength` how much of the
    /// light's change to undo in the patches (0-1); `naming_margin`,
    /// `same_color_spread`, `joined_lead`, `min_light` and `joined_gap` how
    /// measured colours are named (see `ssr_core::color_match::Naming`); `word_colors` a JSON file of the
    /// colour words' measured colours for another renderer or camera, in
    /// the form of `crates/ssr-core/data/word_colors.json` (default: that
    /// file, measured on the task simulator's training renders).
    #[staticmethod]
    #[pyo3(signature = (*, min_confidence = None, exposure_strength = None, naming_margin = None, same_color_spread = None, joined_lead = None, min_light = None, joined_gap = None, word_colors = None))]
    #[allow(clippy::too_many_arguments)] // one per Python keyword
    fn shipped(
        py: Python<'_>,
        min_confidence: Option<f32>,
        exposure_strength: Option<f32>,
        naming_margin: Option<f32>,
        same_color_spread: Option<f32>,
        joined_lead: Option<f32>,
        min_light: Option<f32>,
        joined_gap: Option<f32>,
        word_colors: Option<PathBuf>,
    ) -> PyResult<Self> {
        let settings = Settings {
            min_confidence,
            exposure_strength,
            naming_margin,
            same_color_spread,
            joined_lead,
            min_light,
            joined_gap,
            word_colors,
        };
        Self::load(py, || TrainedCascade::shipped(&Device::Cpu), settings)
    }

    /// The cascade from a reasoner checkpoint folder and an affordance
    /// checkpoint folder trained with the oracle attention map (as `ssr
    /// train reasoner` and `ssr train affordance --attention oracle` or
    /// `ssr export affordance` write them).
    /// The settings are `shipped`'s.
    #[staticmethod]
    #[pyo3(signature = (reasoner, affordance, *, min_confidence = None, exposure_strength = None, naming_margin = None, same_color_spread = None, joined_lead = None, min_light = None, joined_gap = None, word_colors = None))]
    #[allow(clippy::too_many_arguments)] // one per Python keyword
    fn from_dirs(
        py: Python<'_>,
        reasoner: PathBuf,
        affordance: PathBuf,
        min_confidence: Option<f32>,
        exposure_strength: Option<f32>,
        naming_margin: Option<f32>,
        same_color_spread: Option<f32>,
        joined_lead: Option<f32>,
        min_light: Option<f32>,
        joined_gap: Option<f32>,
        word_colors: Option<PathBuf>,
    ) -> PyResult<Self> {
        let settings = Settings {
            min_confidence,
            exposure_strength,
            naming_margin,
            same_color_spread,
            joined_lead,
            min_light,
            joined_gap,
            word_colors,
        };
        Self::load(
            py,
            move || TrainedCascade::from_dirs(&reasoner, &affordance, &Device::Cpu),
            settings,
        )
    }

    /// The confidence below which a decision is refused.
    #[getter]
    fn min_confidence(&self) -> PyResult<f32> {
        Ok(self.lock()?.min_confidence)
    }

    /// How much of the light's change the patches undo (`None` when the
    /// reasoner's checkpoint records no table to compensate toward).
    #[getter]
    fn exposure_strength(&self) -> PyResult<Option<f32>> {
        Ok(self.lock()?.exposure.map(|e| e.strength))
    }

    /// How much farther a colour word may lie from a detected colour than
    /// its own nearest word, for the word to still name it.
    #[getter]
    fn naming_margin(&self) -> PyResult<f32> {
        Ok(self.lock()?.naming.margin)
    }

    /// The CIELAB distance within which detections are one colour.
    #[getter]
    fn same_color_spread(&self) -> PyResult<f32> {
        Ok(self.lock()?.naming.same_color_spread)
    }

    /// How much nearer its word than any other a detection that joined a
    /// word's colour must lie to count for a phrase with nothing but colour
    /// and kind to choose by.
    #[getter]
    fn joined_lead(&self) -> PyResult<f32> {
        Ok(self.lock()?.naming.joined_lead)
    }

    /// The least share of the light a colour word's objects may be seen
    /// in (1: colours are measured as they are).
    #[getter]
    fn min_light(&self) -> PyResult<f32> {
        Ok(self.lock()?.naming.min_light)
    }

    /// How much nearer another colour word a detection may lie than one of
    /// the instruction's words and still be named by it, only possibly.
    #[getter]
    fn joined_gap(&self) -> PyResult<f32> {
        Ok(self.lock()?.naming.joined_gap)
    }

    /// Decides where to pick and place.
    ///
    /// Give either `episode`, the folder of a recorded episode in the
    /// external episode format (its instruction is used unless
    /// `instruction` is given), or the camera arrays: `colors` (uint8, H x
    /// W x 3 per camera), `depths` (float metres, H x W, 0 = no reading)
    /// and `cameras` (dicts of the episode format: `image_size`,
    /// `intrinsics`, `position`, `rotation` as [x, y, z, w], `zrange`).
    /// The heightmap grid is the Ravens one unless `workspace_bounds`
    /// ([[x0, x1], [y0, y1], [z0, z1]]) or `pixel_size` (metres) say
    /// otherwise.
    ///
    /// `program` (an `ssr.Program`, read by `plan` or written by a
    /// caller's own language model) decides in place of an instruction;
    /// the two are not given together.
    ///
    /// Raises `ssr.Refused` when the instruction or the scene is not one
    /// the cascade understood, and `ssr.InvalidInput` naming a malformed
    /// argument.
    #[pyo3(signature = (instruction = None, *, program = None, episode = None, colors = None, depths = None, cameras = None, workspace_bounds = None, pixel_size = None))]
    #[allow(clippy::too_many_arguments)]
    fn decide(
        &self,
        py: Python<'_>,
        instruction: Option<String>,
        program: Option<Program>,
        episode: Option<PathBuf>,
        colors: Option<Bound<'_, PyAny>>,
        depths: Option<Bound<'_, PyAny>>,
        cameras: Option<Bound<'_, PyAny>>,
        workspace_bounds: Option<[[f64; 2]; 3]>,
        pixel_size: Option<f64>,
    ) -> PyResult<Decision> {
        let episode = match (episode, colors, depths, cameras) {
            (Some(dir), None, None, None) => {
                let episode = py.detach(|| Episode::read(Path::new(&dir))).py_err()?;
                if workspace_bounds.is_some() || pixel_size.is_some() {
                    return Err(invalid(
                        "`workspace_bounds` and `pixel_size` come from the episode's own \
                         episode.json; give them only with camera arrays",
                    ));
                }
                episode
            }
            (None, Some(colors), Some(depths), Some(cameras)) => {
                let text = match (&instruction, &program) {
                    (Some(text), _) => text.clone(),
                    (None, Some(p)) => p.program.to_json(),
                    (None, None) => {
                        return Err(invalid(
                            "`instruction` or `program` is needed with camera arrays",
                        ))
                    }
                };
                episode_from_arrays(
                    py,
                    &text,
                    &colors,
                    &depths,
                    &cameras,
                    workspace_bounds,
                    pixel_size,
                )?
            }
            _ => {
                return Err(invalid(
                    "give either `episode` (a folder) or all three of `colors`, `depths` and \
                     `cameras`",
                ))
            }
        };
        if instruction.is_some() && program.is_some() {
            return Err(invalid("give `instruction` or `program`, not both"));
        }
        let instruction = match (&instruction, &program) {
            (Some(text), _) => text.clone(),
            // Refusals quote the program given.
            (None, Some(p)) => p.program.to_json(),
            (None, None) => episode.instruction().to_string(),
        };
        let program = match program {
            Some(p) => p,
            None => Program::read(&instruction)?,
        };
        // The lock is taken without the GIL, so that a thread waiting for
        // the cascade never blocks the interpreter.
        let (decided, heightmap) = py.detach(|| -> PyResult<_> {
            let policy = self.lock()?;
            let heightmap = episode.fuse().py_err()?.heightmap;
            let observation = Observation {
                instruction: instruction.clone(),
                heightmap,
                ground_truth: None,
            };
            let decided = policy
                .decide_next(&observation, &program.program)
                .py_err()?;
            Ok((decided, observation.heightmap))
        })?;
        Ok(Decision::new(decided, heightmap, instruction))
    }

    /// The program `text` reads as (`ssr.Program.read`), with no scene:
    /// what `decide` would act on. Raises `ssr.Refused` (with `words`)
    /// when the reader refuses it.
    fn plan(&self, text: &str) -> PyResult<Program> {
        Program::read(text)
    }

    fn __repr__(&self) -> String {
        "Cascade(ssr-detector)".into()
    }
}

impl Cascade {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, TrainedCascade>> {
        self.policy
            .lock()
            .map_err(|_| SsrError::new_err("the cascade was poisoned by a panic in another thread"))
    }
}
