//! numpy input: any array-like of shape `(n, 3)`, float32 or float64 (other real dtypes converted),
//! strided or not; index arrays of any integer dtype. Errors name the argument and the expected shape.
//! And numpy output: result columns from vectors.

use boxwood::glam::Vec3A;
use boxwood::{Aabb, Affine3A};
use glam::Vec3;
use numpy::{
    Element, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors;

/// `obj` as a numpy array of shape `(n, 3)` (lists and other array-likes go through `numpy.asarray`).
fn rows_of_three<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    let asarray = numpy::get_array_module(obj.py())?.getattr("asarray")?;
    let array = asarray
        .call1((obj,))
        .map_err(|e| errors::value(format!("{name} must be an array of shape (n, 3): {e}")))?;
    let array = array
        .cast_into::<PyUntypedArray>()
        .map_err(|_| errors::value(format!("{name} must be an array of shape (n, 3)")))?;
    if array.ndim() != 2 || array.shape()[1] != 3 {
        return Err(shape_error(name, "(n, 3)", array.shape()));
    }
    Ok(array)
}

/// "`name` must have shape `expected`, got (...)", the shape written as Python writes it.
pub fn shape_error(name: &str, expected: &str, shape: &[usize]) -> PyErr {
    let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
    errors::value(format!(
        "{name} must have shape {expected}, got ({})",
        dims.join(", ") + if dims.len() == 1 { "," } else { "" }
    ))
}

/// The error for an array that does not hold real numbers.
fn not_real(name: &str, dtype: impl std::fmt::Display) -> PyErr {
    errors::value(format!(
        "{name} must hold real numbers (float32 or float64), got dtype {dtype}"
    ))
}

/// Any real array-like as float64 values in C order, with its shape: for the inputs that are not rows
/// of three (boxes, radii, transforms), whose callers check the shape.
pub fn f64_values(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let np = numpy::get_array_module(obj.py())?;
    let array = np
        .getattr("asarray")?
        .call1((obj,))
        .map_err(|e| errors::value(format!("{name} must be an array of real numbers: {e}")))?
        .cast_into::<PyUntypedArray>()
        .map_err(|_| errors::value(format!("{name} must be an array of real numbers")))?;
    if !matches!(array.dtype().kind(), b'f' | b'i' | b'u') {
        return Err(not_real(name, array.dtype()));
    }
    let shape = array.shape().to_vec();
    let values = np
        .getattr("ascontiguousarray")?
        .call1((array, "float64"))?
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|e| errors::value(format!("{name}: {e}")))?
        .to_vec()
        .map_err(|e| errors::value(format!("{name}: {e}")))?;
    Ok((shape, values))
}

/// The rows of a `(n, 3)` array of element type `T`, each mapped by `f`.
fn rows<T: Element + Copy, U>(
    array: &Bound<'_, PyUntypedArray>,
    name: &str,
    f: impl Fn([T; 3]) -> U,
) -> PyResult<Vec<U>> {
    let typed = array
        .cast::<PyArray2<T>>()
        .map_err(|e| errors::value(format!("{name}: {e}")))?;
    let view = typed
        .try_readonly()
        .map_err(|e| errors::value(format!("{name} cannot be read: {e}")))?;
    let view = view.as_array();
    Ok(match view.as_slice() {
        Some(flat) => flat
            .chunks_exact(3)
            .map(|r| f([r[0], r[1], r[2]]))
            .collect(),
        None => view
            .rows()
            .into_iter()
            .map(|r| f([r[0], r[1], r[2]]))
            .collect(),
    })
}

/// Points or vectors: `(n, 3)`, float32 read as is, float64 and other real dtypes rounded to float32.
pub fn vec3s(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Vec3>> {
    let array = rows_of_three(obj, name)?;
    let dtype = array.dtype();
    if dtype.is_equiv_to(&numpy::dtype::<f32>(obj.py())) {
        return rows(&array, name, Vec3::from_array);
    }
    if !dtype.is_equiv_to(&numpy::dtype::<f64>(obj.py())) {
        if !matches!(dtype.kind(), b'f' | b'i' | b'u') {
            return Err(not_real(name, dtype));
        }
        let converted = array.call_method1("astype", ("float64",))?;
        return vec3s(&converted, name);
    }
    rows(&array, name, |[x, y, z]: [f64; 3]| {
        Vec3::new(x as f32, y as f32, z as f32)
    })
}

/// Boxes from `(n, 2, 3)` (minimum and maximum corners) or `(n, 6)` (`min_x, min_y, min_z,
/// max_x, max_y, max_z`) arrays.
pub fn boxes(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Aabb>> {
    let (shape, values) = f64_values(obj, name)?;
    if !matches!(shape.as_slice(), [_, 2, 3] | [_, 6]) {
        return Err(shape_error(name, "(n, 2, 3) or (n, 6)", &shape));
    }
    let corner = |c: &[f64]| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32);
    Ok(values
        .chunks_exact(6)
        .map(|b| Aabb::new(corner(&b[..3]), corner(&b[3..])))
        .collect())
}

/// An affine map from `(3, 4)` or `(4, 4)` (last row `0, 0, 0, 1`) row-major matrices; `None`: identity.
pub fn transform(obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Affine3A> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Affine3A::IDENTITY);
    };
    let (shape, m) = f64_values(obj, name)?;
    match shape.as_slice() {
        [rows @ (3 | 4), 4] => affine(&m, *rows, name),
        _ => Err(shape_error(name, "(3, 4) or (4, 4)", &shape)),
    }
}

/// A batch of affine maps: `(n, 3, 4)` or `(n, 4, 4)`, each as [`transform`] takes it.
pub fn transforms(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Affine3A>> {
    let (shape, m) = f64_values(obj, name)?;
    match shape.as_slice() {
        [_, rows @ (3 | 4), 4] => m
            .chunks_exact(rows * 4)
            .enumerate()
            .map(|(i, one)| affine(one, *rows, &format!("{name}[{i}]")))
            .collect(),
        _ => Err(shape_error(name, "(n, 3, 4) or (n, 4, 4)", &shape)),
    }
}

/// The affine map of a row-major `rows x 4` matrix (`rows` 3 or 4): finite, last row `0, 0, 0, 1`.
fn affine(m: &[f64], rows: usize, name: &str) -> PyResult<Affine3A> {
    if rows == 4 && m[12..] != [0.0, 0.0, 0.0, 1.0] {
        return Err(errors::value(format!(
            "{name} must be affine: its last row must be (0, 0, 0, 1), got {:?}",
            &m[12..]
        )));
    }
    if !m[..12].iter().all(|x| x.is_finite()) {
        return Err(errors::value(format!("{name} must be finite")));
    }
    let col = |j: usize| Vec3A::new(m[j] as f32, m[4 + j] as f32, m[8 + j] as f32);
    Ok(Affine3A::from_cols(col(0), col(1), col(2), col(3)))
}

/// Unsigned 32-bit values (ids, masks): one number for all `n`, or `(n,)`; `None`: `default` for all.
pub fn u32_values(
    obj: Option<&Bound<'_, PyAny>>,
    name: &str,
    n: usize,
    default: u32,
) -> PyResult<Vec<u32>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(vec![default; n]);
    };
    let (shape, values) = f64_values(obj, name)?;
    let values: Vec<u32> = values
        .iter()
        .map(|&v| {
            (v.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&v))
                .then_some(v as u32)
                .ok_or_else(|| {
                    errors::value(format!("{name} must hold integers 0 to 2^32 - 1, got {v}"))
                })
        })
        .collect::<PyResult<_>>()?;
    match shape.as_slice() {
        [] => Ok(vec![values[0]; n]),
        [m] if *m == n => Ok(values),
        _ => Err(shape_error(name, &format!("() or ({n},)"), &shape)),
    }
}

/// Triangle indices: `(m, 3)`, any integer dtype, every index in `0 ..= u32::MAX` (the range against
/// the vertex count is the mesh's check).
pub fn faces(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<[u32; 3]>> {
    let array = rows_of_three(obj, name)?;
    let py = obj.py();
    let dtype = array.dtype();
    macro_rules! by_dtype {
        ($($t:ty),*) => {
            $(if dtype.is_equiv_to(&numpy::dtype::<$t>(py)) {
                let rows = rows(&array, name, |r: [$t; 3]| r.map(|i| u32::try_from(i).ok()))?;
                return checked_indices(rows, name);
            })*
        };
    }
    by_dtype!(u32, i64, i32, u64, u16, i16, u8, i8);
    Err(errors::value(format!(
        "{name} must hold integers, got dtype {dtype}"
    )))
}

fn checked_indices(rows: Vec<[Option<u32>; 3]>, name: &str) -> PyResult<Vec<[u32; 3]>> {
    rows.into_iter()
        .enumerate()
        .map(|(i, r)| match r {
            [Some(a), Some(b), Some(c)] => Ok([a, b, c]),
            _ => Err(errors::value(format!(
                "{name} row {i} has an index that is negative or above 2^32 - 1"
            ))),
        })
        .collect()
}

/// A distance limit: a number, not NaN.
pub fn limit(value: f64, name: &str) -> PyResult<f32> {
    if value.is_nan() {
        return Err(errors::value(format!("{name} must be a number, not NaN")));
    }
    Ok(value as f32)
}

/// Two inputs that pair up row by row: an error unless they have as many rows.
pub fn same_length((a, m): (&str, usize), (b, n): (&str, usize)) -> PyResult<()> {
    if m == n {
        return Ok(());
    }
    Err(errors::value(format!(
        "{a} and {b} must have the same length, got {m} and {n}"
    )))
}

/// A result column.
pub fn column<T: Element>(py: Python<'_>, v: Vec<T>) -> Py<PyArray1<T>> {
    PyArray1::from_vec(py, v).unbind()
}

/// A `(n, width)` result from its values row after row.
pub fn rows_of<T: Element>(
    py: Python<'_>,
    flat: Vec<T>,
    width: usize,
) -> PyResult<Py<PyArray2<T>>> {
    let n = flat.len() / width;
    Ok(PyArray1::from_vec(py, flat).reshape([n, width])?.unbind())
}

/// The entries per row of a CSR result, from its offsets: `diff(offsets)`.
pub fn counts<'py>(py: Python<'py>, offsets: &Py<PyArray1<i64>>) -> Bound<'py, PyArray1<i64>> {
    let offsets = offsets.bind(py).to_vec().unwrap_or_default();
    PyArray1::from_vec(py, offsets.windows(2).map(|w| w[1] - w[0]).collect())
}

/// Which entries of a result found something: `prim >= 0` (a numpy bool array).
pub fn found<'py>(py: Python<'py>, prim: &Py<PyArray1<i64>>) -> PyResult<Bound<'py, PyAny>> {
    prim.bind(py).call_method1("__ge__", (0,))
}

/// How many entries of a result found something.
pub fn found_count(py: Python<'_>, prim: &Py<PyArray1<i64>>) -> PyResult<usize> {
    found(py, prim)?.call_method0("sum")?.extract()
}
