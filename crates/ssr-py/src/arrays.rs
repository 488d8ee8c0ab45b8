//! numpy arrays in and out: validated conversions to the crates' grids,
//! each error naming the argument, the expected dtype and shape, and what
//! was found.

use numpy::ndarray::{Array2, Array3};
use numpy::{
    dtype, IntoPyArray, PyArray2, PyArray3, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use ssr_core::{FloatImage, Grid, RgbImage};

use crate::errors::invalid;

fn untyped<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    expected: &str,
) -> PyResult<Bound<'py, PyUntypedArray>> {
    obj.cast::<PyUntypedArray>().cloned().map_err(|_| {
        let found = obj
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "an unknown type".into());
        invalid(format!(
            "`{name}` must be a numpy array ({expected}), found {found}"
        ))
    })
}

/// An RGB image from a `uint8` array of shape `(H, W, 3)`.
pub fn rgb_image(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<RgbImage> {
    let expected = "uint8, shape (H, W, 3)";
    let array = untyped(obj, name, expected)?;
    let py = obj.py();
    let found_dtype = array.dtype();
    if !found_dtype.is_equiv_to(&dtype::<u8>(py)) {
        return Err(invalid(format!(
            "`{name}` must have dtype uint8, found {found_dtype}"
        )));
    }
    let shape = array.shape().to_vec();
    if shape.len() != 3 || shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(invalid(format!(
            "`{name}` must have shape (H, W, 3) with H, W >= 1, found {shape:?}"
        )));
    }
    let typed = array.cast::<PyArray3<u8>>()?.readonly();
    let view = typed.as_array();
    Ok(Grid::from_fn(shape[0], shape[1], |p| {
        [
            view[[p.row, p.col, 0]],
            view[[p.row, p.col, 1]],
            view[[p.row, p.col, 2]],
        ]
    }))
}

/// A depth image in metres from a `float32` or `float64` array of shape
/// `(H, W)`: every value finite and non-negative, 0 meaning no reading.
pub fn depth_image(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<FloatImage> {
    let expected = "float32 or float64 metres, shape (H, W)";
    let array = untyped(obj, name, expected)?;
    let py = obj.py();
    let shape = array.shape().to_vec();
    if shape.len() != 2 || shape[0] == 0 || shape[1] == 0 {
        return Err(invalid(format!(
            "`{name}` must have shape (H, W) with H, W >= 1, found {shape:?}"
        )));
    }
    let found_dtype = array.dtype();
    let values: Vec<f32> = if found_dtype.is_equiv_to(&dtype::<f32>(py)) {
        array
            .cast::<PyArray2<f32>>()?
            .readonly()
            .as_array()
            .iter()
            .copied()
            .collect()
    } else if found_dtype.is_equiv_to(&dtype::<f64>(py)) {
        array
            .cast::<PyArray2<f64>>()?
            .readonly()
            .as_array()
            .iter()
            .map(|&v| v as f32)
            .collect()
    } else {
        return Err(invalid(format!(
            "`{name}` must have dtype float32 or float64 (metres), found {found_dtype}"
        )));
    };
    if let Some(i) = values.iter().position(|v| !v.is_finite() || *v < 0.0) {
        let (row, col) = (i / shape[1], i % shape[1]);
        return Err(invalid(format!(
            "`{name}` holds {} at row {row}, column {col}: depth must be finite and >= 0 \
             metres (0 means no reading)",
            values[i]
        )));
    }
    Grid::from_vec(shape[0], shape[1], values).map_err(crate::errors::to_py)
}

/// A float grid as a `float32` array of shape `(H, W)`.
pub fn float_array<'py>(py: Python<'py>, grid: &FloatImage) -> PyResult<Bound<'py, PyArray2<f32>>> {
    Array2::from_shape_vec((grid.rows(), grid.cols()), grid.as_slice().to_vec())
        .map(|a| a.into_pyarray(py))
        .map_err(|e| invalid(e.to_string()))
}

/// Float grids of one shape as a `float32` array of shape `(N, H, W)`.
pub fn float_stack<'py>(
    py: Python<'py>,
    grids: &[FloatImage],
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let (rows, cols) = grids.first().map_or((0, 0), |g| (g.rows(), g.cols()));
    let data: Vec<f32> = grids
        .iter()
        .flat_map(|g| g.as_slice().iter().copied())
        .collect();
    Array3::from_shape_vec((grids.len(), rows, cols), data)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| invalid(e.to_string()))
}

/// An RGB grid as a `uint8` array of shape `(H, W, 3)`.
pub fn rgb_array<'py>(py: Python<'py>, grid: &RgbImage) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let data: Vec<u8> = grid.as_slice().iter().flatten().copied().collect();
    Array3::from_shape_vec((grid.rows(), grid.cols(), 3), data)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| invalid(e.to_string()))
}

/// A mask as a `bool` array of shape `(H, W)`.
pub fn mask_array<'py>(py: Python<'py>, grid: &Grid<bool>) -> PyResult<Bound<'py, PyArray2<bool>>> {
    Array2::from_shape_vec((grid.rows(), grid.cols()), grid.as_slice().to_vec())
        .map(|a| a.into_pyarray(py))
        .map_err(|e| invalid(e.to_string()))
}
