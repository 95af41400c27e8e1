//! The rays of a call, read where numpy keeps them: no `Vec<Ray>` is built (a `Ray` is about 100
//! bytes, so a million of them would be a fresh 100 MB written on one thread while the GIL is held).
//! Each worker makes the rays of its own chunk as it traces them.

use boxwood::Ray;
use glam::Vec3;
use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::{arrays, errors};

/// Rows of three float32 values, flat: a C-ordered float32 array borrowed in place, or a converted copy
/// of any other (float64, strided, Fortran-ordered, lists).
enum Rows<'py> {
    Borrowed(PyReadonlyArray2<'py, f32>),
    Copied(Vec<f32>),
}

impl<'py> Rows<'py> {
    fn new(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
        if let Ok(array) = obj.cast::<PyArray2<f32>>() {
            if array.is_c_contiguous() && array.shape()[1] == 3 {
                // Borrowed only when numpy gives the flat slice, so `flat` never falls back.
                if let Ok(view) = array.try_readonly() {
                    if view.as_slice().is_ok() {
                        return Ok(Rows::Borrowed(view));
                    }
                }
            }
        }
        let rows = arrays::vec3s(obj, name)?;
        Ok(Rows::Copied(
            rows.iter().flat_map(|v| v.to_array()).collect(),
        ))
    }

    fn flat(&self) -> &[f32] {
        match self {
            // `new` checked that the slice exists, and the read-only borrow keeps the array as it was.
            Rows::Borrowed(view) => view.as_slice().unwrap_or(&[]),
            Rows::Copied(values) => values,
        }
    }
}

/// Origins and directions `(n, 3)` of one call, with one `[t_min, t_max]` for all, checked.
pub struct RayArrays<'py> {
    origins: Rows<'py>,
    directions: Rows<'py>,
    t_min: f32,
    t_max: f32,
}

impl<'py> RayArrays<'py> {
    pub fn new(
        origins: &Bound<'py, PyAny>,
        directions: &Bound<'py, PyAny>,
        t_min: f64,
        t_max: f64,
    ) -> PyResult<Self> {
        let origins = Rows::new(origins, "origins")?;
        let directions = Rows::new(directions, "directions")?;
        let (m, n) = (origins.flat().len() / 3, directions.flat().len() / 3);
        if m != n {
            return Err(errors::value(format!(
                "origins and directions must have the same shape (n, 3), got {m} and {n} rows"
            )));
        }
        let (t_min, t_max) = (
            arrays::limit(t_min, "t_min")?,
            arrays::limit(t_max, "t_max")?,
        );
        if t_min > t_max {
            return Err(errors::value(format!(
                "t_min ({t_min}) must not exceed t_max ({t_max})"
            )));
        }
        Ok(Self {
            origins,
            directions,
            t_min,
            t_max,
        })
    }

    /// The rays as plain slices, to be read without the GIL.
    pub fn source(&self) -> RaySource<'_> {
        RaySource {
            origins: self.origins.flat(),
            directions: self.directions.flat(),
            t_min: self.t_min,
            t_max: self.t_max,
        }
    }
}

/// [`RayArrays`] as slices: `Send`, so worker threads make their rays from it.
#[derive(Clone, Copy)]
pub struct RaySource<'a> {
    origins: &'a [f32],
    directions: &'a [f32],
    t_min: f32,
    t_max: f32,
}

impl RaySource<'_> {
    pub fn len(&self) -> usize {
        self.origins.len() / 3
    }

    /// Ray `i`.
    pub fn ray(&self, i: usize) -> Ray {
        let row = |flat: &[f32]| Vec3::from_slice(&flat[3 * i..3 * i + 3]);
        Ray::with_range(
            row(self.origins),
            row(self.directions),
            self.t_min,
            self.t_max,
        )
    }

    /// Every ray, made in parallel chunks on the current pool: for the queries that take a slice.
    pub fn to_rays(self) -> Vec<Ray> {
        use rayon::prelude::*;
        (0..self.len())
            .into_par_iter()
            .map(|i| self.ray(i))
            .collect()
    }
}
