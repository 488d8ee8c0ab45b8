//! `ssr.TaskScene`: a task of several moves from Python, played in the
//! closed loop: render the table, decide, execute, render again.

use std::sync::Mutex;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use ssr_tabletop::{execute_on, Partition, TableObject, Task, TaskScene as Scene};

use crate::decision::Decision;
use crate::errors::{invalid, OrPyErr, SsrError};
use crate::scene::{cameras_dict, split_of};

/// A task of several moves (`"blocks-in-bowls"`, `"sequence"`, `"stack"`,
/// `"pyramid"`, or the held-out `"sequence-of-three"` and
/// `"stack-of-four"`): its starting table, instruction and goals, and the
/// table as the moves made so far left it.
#[pyclass(module = "ssr", frozen)]
pub struct TaskScene {
    scene: Scene,
    table: Mutex<(Vec<TableObject>, usize)>,
}

impl TaskScene {
    fn table(&self) -> PyResult<std::sync::MutexGuard<'_, (Vec<TableObject>, usize)>> {
        self.table
            .lock()
            .map_err(|_| SsrError::new_err("the table was poisoned by a panic in another thread"))
    }
}

#[pymethods]
impl TaskScene {
    /// The scene of `seed` of `task` drawn from `split` (`"seen"` or
    /// `"unseen"`); seeds from 2,000,000,000 on are the test set.
    #[staticmethod]
    fn sample(task: &str, split: &str, seed: u64) -> PyResult<Self> {
        let task = Task::parse(task).py_err()?;
        let scene = Scene::sample(task, split_of(split)?, seed).py_err()?;
        let table = Mutex::new((scene.objects.clone(), 0));
        Ok(Self { scene, table })
    }

    /// Test episode `index` (0 to 99) of `task` in `split`.
    #[staticmethod]
    fn test(task: &str, split: &str, index: u64) -> PyResult<Self> {
        Self::sample(task, split, Partition::Test.first_seed() + index)
    }

    /// The task's name.
    #[getter]
    fn task(&self) -> &'static str {
        self.scene.task.name()
    }

    /// The instruction.
    #[getter]
    fn instruction(&self) -> String {
        self.scene.instruction.clone()
    }

    /// The most moves the task allows.
    #[getter]
    fn move_limit(&self) -> usize {
        self.scene.move_limit
    }

    /// The oracle's number of moves for this scene.
    #[getter]
    fn oracle_moves(&self) -> usize {
        self.scene.plan.len()
    }

    /// Moves made so far.
    #[getter]
    fn moves(&self) -> PyResult<usize> {
        Ok(self.table()?.1)
    }

    /// The table as it stands, through the three cameras: the keyword
    /// arguments of `Cascade.decide` (`colors`, `depths`, `cameras`).
    fn render_cameras<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let objects = self.table()?.0.clone();
        cameras_dict(py, &objects)
    }

    /// Makes a decision's move on the table (the suction executor; a block
    /// released over another rests on it) and returns the id of the block
    /// moved, `None` when the cup touched no block. A done decision has no
    /// move: `ssr.InvalidInput`.
    fn execute(&self, decision: &Decision) -> PyResult<Option<u32>> {
        let action = decision
            .action()
            .map_err(|_| invalid("the decision is done: it has no move to execute"))?;
        let mut table = self.table()?;
        let executed = execute_on(&table.0, &action).py_err()?;
        table.0 = executed.objects;
        table.1 += 1;
        Ok(executed.picked.map(|(id, _)| id))
    }

    /// How many of the task's goals the table meets, of how many.
    fn goals_met(&self) -> PyResult<(usize, usize)> {
        Ok((
            self.scene.goals_met(&self.table()?.0),
            self.scene.goals.len(),
        ))
    }

    /// True when the table meets every goal of the task.
    fn succeeded(&self) -> PyResult<bool> {
        Ok(self.scene.succeeded(&self.table()?.0))
    }

    fn __repr__(&self) -> String {
        format!(
            "TaskScene(task={:?}, seed={}, instruction={:?})",
            self.scene.task.name(),
            self.scene.seed,
            self.scene.instruction
        )
    }
}
