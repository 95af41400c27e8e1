//! `boxwood.BroadPhase`: the dynamic-tree broad phase, driven by batches of ids and boxes.

use std::collections::HashSet;
use std::sync::Mutex;

use boxwood::dynamic::{self, BroadPhaseConfig, Filter, MoveStrategy, ProxyId, TreeConfig};
use boxwood::{Aabb, Vec3};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arrays::{column, rows_of};
use crate::{arrays, errors, threads};

/// A proxy's id in Python: the generation in the high 32 bits, the slot in the low ones. Proxies of a
/// fresh broad phase get 0, 1, 2, ... until a slot is reused after `destroy`.
fn packed(id: ProxyId) -> i64 {
    i64::from(id.generation()) << 32 | i64::from(id.index())
}

/// The broad phase and what `destroy` removed since the last update (the tree keeps those proxies until
/// then, so their ids would still look live).
struct State {
    inner: dynamic::BroadPhase,
    destroyed: HashSet<u32>,
}

impl State {
    /// The live proxy of each Python id; an error naming the first that is not one.
    fn ids(&self, ids: &[i64]) -> PyResult<Vec<ProxyId>> {
        ids.iter()
            .map(|&raw| {
                let slot = (raw & 0xFFFF_FFFF) as u32;
                self.inner
                    .tree()
                    .proxy_at(slot)
                    .filter(|&id| packed(id) == raw && !self.destroyed.contains(&slot))
                    .ok_or_else(|| errors::value(format!("{raw} is not the id of a live proxy")))
            })
            .collect()
    }
}

/// A broad phase: moving boxes (proxies) in a dynamic AABB tree, and after each `update` the exact set
/// of overlapping pairs with the pairs that began and ended (Box2D's design). Every method takes a batch:
/// `(n, 2, 3)` or `(n, 6)` boxes, int64 ids.
///
/// Each proxy's tree box is its box grown by `margin` and by `displacement_multiplier` times the
/// predicted motion (`move`'s `displacement`), so small moves leave the tree alone. Pairs are of ids,
/// smaller slot first, sorted. Touching boxes overlap. Methods lock the broad phase (other Python threads
/// wait, without the GIL).
///
/// >>> import boxwood
/// >>> bp = boxwood.BroadPhase()
/// >>> ids = bp.create([[[0, 0, 0], [1, 1, 1]], [[2, 2, 2], [3, 3, 3]]])
/// >>> ids.tolist(), bp.update().begun.tolist()
/// ([0, 1], [])
/// >>> bp.move([1], [[[1, 1, 1], [2, 2, 2]]]).tolist()  # onto the first one's corner
/// [True]
/// >>> bp.update().begun.tolist(), bp.pairs.tolist()
/// ([[0, 1]], [[0, 1]])
/// >>> bp.destroy([0])
/// >>> bp.update().ended.tolist(), len(bp)
/// ([[0, 1]], 1)
#[pyclass(module = "boxwood", name = "BroadPhase", frozen)]
pub struct PyBroadPhase {
    state: Mutex<State>,
}

/// The pairs that began and ended in one `BroadPhase.update`, int64 `(K, 2)` arrays of ids.
#[pyclass(module = "boxwood", name = "PairEvents", frozen)]
pub struct PairEvents {
    #[pyo3(get)]
    begun: Py<PyArray2<i64>>,
    #[pyo3(get)]
    ended: Py<PyArray2<i64>>,
}

#[pymethods]
impl PairEvents {
    fn __repr__(&self, py: Python<'_>) -> String {
        let rows = |pairs: &Py<PyArray2<i64>>| pairs.bind(py).shape()[0];
        format!(
            "boxwood.PairEvents({} begun, {} ended)",
            rows(&self.begun),
            rows(&self.ended)
        )
    }
}

fn pair_ids(py: Python<'_>, pairs: &[(ProxyId, ProxyId)]) -> PyResult<Py<PyArray2<i64>>> {
    let flat = pairs
        .iter()
        .flat_map(|&(a, b)| [packed(a), packed(b)])
        .collect();
    rows_of(py, flat, 2)
}

/// Boxes a proxy may have: finite, minimum not above maximum.
fn proxy_boxes(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Aabb>> {
    let boxes = arrays::boxes(obj, "boxes")?;
    if let Some(i) = boxes
        .iter()
        .position(|b| !(b.is_finite() && b.min.cmple(b.max).all()))
    {
        return Err(errors::value(format!(
            "boxes row {i} must be finite with its minimum not above its maximum, got {:?}, {:?}",
            boxes[i].min.to_array(),
            boxes[i].max.to_array()
        )));
    }
    Ok(boxes)
}

/// Int64 ids from any integer array-like of shape `(n,)`.
fn id_values(obj: &Bound<'_, PyAny>) -> PyResult<Vec<i64>> {
    let np = numpy::get_array_module(obj.py())?;
    let array = np.getattr("asarray")?.call1((obj,))?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    let shape: Vec<usize> = array.getattr("shape")?.extract()?;
    if !(kind == "i" || kind == "u" || shape == [0]) {
        return Err(errors::value(format!(
            "ids must hold integers, got dtype {}",
            array.getattr("dtype")?
        )));
    }
    if shape.len() != 1 {
        return Err(arrays::shape_error("ids", "(n,)", &shape));
    }
    int_column::<i64>(&array, "int64", "ids")
}

/// A 1-D integer array as a vector of `T` (numpy's cast to `dtype`, then one copy).
fn int_column<T: numpy::Element + Copy>(
    array: &Bound<'_, PyAny>,
    dtype: &str,
    name: &str,
) -> PyResult<Vec<T>> {
    let np = array.py().import("numpy")?;
    np.getattr("ascontiguousarray")?
        .call1((array, dtype))?
        .cast_into::<PyArray1<T>>()
        .map_err(|e| errors::value(format!("{name}: {e}")))?
        .to_vec()
        .map_err(|e| errors::value(format!("{name}: {e}")))
}

/// The `(category, mask)` filter of each new proxy: one number for all or `(n,)`, as uint64 bits.
fn filters(
    category: Option<&Bound<'_, PyAny>>,
    mask: Option<&Bound<'_, PyAny>>,
    n: usize,
) -> PyResult<Vec<Filter>> {
    let bits = |obj: Option<&Bound<'_, PyAny>>, name: &str, default: u64| -> PyResult<Vec<u64>> {
        let Some(obj) = obj.filter(|o| !o.is_none()) else {
            return Ok(vec![default; n]);
        };
        let np = obj.py().import("numpy")?;
        let array = np.getattr("asarray")?.call1((obj,))?;
        let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
        if kind != "i" && kind != "u" {
            return Err(errors::value(format!(
                "{name} must hold integers (bit masks)"
            )));
        }
        let spread = np
            .getattr("broadcast_to")?
            .call1((array.call_method1("astype", ("uint64",))?, (n,)))
            .map_err(|e| errors::value(format!("{name} must be one number or ({n},): {e}")))?;
        int_column::<u64>(&spread, "uint64", name)
    };
    let default = Filter::default();
    let categories = bits(category, "category", default.category)?;
    let masks = bits(mask, "mask", default.mask)?;
    Ok(categories
        .into_iter()
        .zip(masks)
        .map(|(category, mask)| Filter { category, mask })
        .collect())
}

#[pymethods]
impl PyBroadPhase {
    /// `margin`: how far each tree box reaches beyond its proxy's box; `displacement_multiplier`: how many
    /// steps of predicted motion it covers; `strategy`: `"enlarge_and_rebuild"` (the default, faster on
    /// every measured size) or `"reinsert"` (each moved proxy re-inserted at once).
    #[new]
    #[pyo3(signature = (*, margin = 0.1, displacement_multiplier = 4.0, strategy = "enlarge_and_rebuild"))]
    fn py_new(margin: f64, displacement_multiplier: f64, strategy: &str) -> PyResult<Self> {
        let strategy = match strategy {
            "enlarge_and_rebuild" => MoveStrategy::EnlargeAndRebuild,
            "reinsert" => MoveStrategy::Reinsert,
            other => {
                return Err(errors::value(format!(
                    "unknown strategy {other:?} (known: enlarge_and_rebuild, reinsert)"
                )))
            }
        };
        for (value, name) in [
            (margin, "margin"),
            (displacement_multiplier, "displacement_multiplier"),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(errors::value(format!(
                    "{name} must be a finite number >= 0, got {value}"
                )));
            }
        }
        let config = BroadPhaseConfig {
            tree: TreeConfig {
                margin: margin as f32,
                displacement_multiplier: displacement_multiplier as f32,
            },
            strategy,
            parallel: true,
        };
        Ok(Self {
            state: Mutex::new(State {
                inner: dynamic::BroadPhase::new(config),
                destroyed: HashSet::new(),
            }),
        })
    }

    /// Adds a proxy per box; returns their ids, int64 `(n,)`. `category` and `mask` (one number for all
    /// or one per box; default: category 1, mask all bits) filter pairs: two proxies pair only when each
    /// one's category shares a bit with the other's mask. The pairs appear at the next `update`.
    #[pyo3(signature = (boxes, *, category = None, mask = None))]
    fn create<'py>(
        &self,
        py: Python<'py>,
        boxes: &Bound<'py, PyAny>,
        category: Option<&Bound<'py, PyAny>>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let boxes = proxy_boxes(boxes)?;
        let filters = filters(category, mask, boxes.len())?;
        let ids = self.locked(py, |s| {
            boxes
                .iter()
                .zip(filters)
                .map(|(b, f)| s.inner.create_filtered(*b, 0, f).map(packed))
                .collect::<Result<Vec<i64>, _>>()
                .map_err(errors::core)
        })??;
        Ok(PyArray1::from_vec(py, ids))
    }

    /// Gives proxies new boxes. `displacement` (`(n, 3)`, default none) predicts each one's next move, so
    /// its tree box reaches ahead. Returns bool `(n,)`: whether each tree box changed. Every id is checked
    /// first: on an error nothing moves.
    #[pyo3(signature = (ids, boxes, displacement = None))]
    fn r#move<'py>(
        &self,
        py: Python<'py>,
        ids: &Bound<'py, PyAny>,
        boxes: &Bound<'py, PyAny>,
        displacement: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let raw = id_values(ids)?;
        let boxes = proxy_boxes(boxes)?;
        arrays::same_length(("ids", raw.len()), ("boxes", boxes.len()))?;
        let displacement = match displacement.filter(|d| !d.is_none()) {
            Some(d) => {
                let d = arrays::vec3s(d, "displacement")?;
                arrays::same_length(("ids", raw.len()), ("displacement", d.len()))?;
                if d.iter().any(|v| !v.is_finite()) {
                    return Err(errors::value("displacement must be finite"));
                }
                d
            }
            None => vec![Vec3::ZERO; raw.len()],
        };
        let changed = self.locked(py, |s| {
            let ids = s.ids(&raw)?;
            ids.iter()
                .zip(&boxes)
                .zip(&displacement)
                .map(|((&id, b), &d)| s.inner.move_proxy(id, *b, d))
                .collect::<Result<Vec<bool>, _>>()
                .map_err(errors::core)
        })??;
        Ok(PyArray1::from_vec(py, changed))
    }

    /// Removes proxies: their pairs end at the next `update`, and their ids are stale from now on. Every
    /// id is checked first (live, none twice): on an error nothing is removed.
    fn destroy(&self, py: Python<'_>, ids: &Bound<'_, PyAny>) -> PyResult<()> {
        let raw = id_values(ids)?;
        self.locked(py, |s| {
            let ids = s.ids(&raw)?;
            let mut seen = HashSet::with_capacity(ids.len());
            if let Some(twice) = raw.iter().find(|&&r| !seen.insert(r)) {
                return Err(errors::value(format!("id {twice} is given twice")));
            }
            for id in ids {
                s.inner.destroy(id).map_err(errors::core)?;
                s.destroyed.insert(id.index());
            }
            Ok(())
        })?
    }

    /// Finds the pairs of the moved, created and destroyed proxies and returns `PairEvents`: the pairs
    /// whose boxes overlap now and did not at the previous update (`begun`), and those that did and do
    /// not (`ended`, also every pair of a destroyed proxy). Runs on `num_threads` threads.
    #[pyo3(signature = (*, num_threads = None))]
    fn update(&self, py: Python<'_>, num_threads: Option<i64>) -> PyResult<PairEvents> {
        let state = &self.state;
        let (begun, ended) = threads::detached(py, num_threads, || {
            let mut s = lock(state);
            s.destroyed.clear();
            let events = s.inner.update();
            (events.begun.clone(), events.ended.clone())
        })?;
        Ok(PairEvents {
            begun: pair_ids(py, &begun)?,
            ended: pair_ids(py, &ended)?,
        })
    }

    /// The pairs of proxies whose boxes overlap (as of the last `update`), int64 `(K, 2)` of ids,
    /// sorted by slot.
    #[getter]
    fn pairs<'py>(&self, py: Python<'py>) -> PyResult<Py<PyArray2<i64>>> {
        let pairs = self.locked(py, |s| s.inner.pairs().collect::<Vec<_>>())?;
        pair_ids(py, &pairs)
    }

    /// The ids of the live proxies, int64 `(n,)`, by slot.
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> PyResult<Py<PyArray1<i64>>> {
        let ids = self.locked(py, |s| {
            let tree = s.inner.tree();
            (0..tree.proxy_capacity() as u32)
                .filter(|i| !s.destroyed.contains(i))
                .filter_map(|i| tree.proxy_at(i).map(packed))
                .collect::<Vec<i64>>()
        })?;
        Ok(column(py, ids))
    }

    /// The `(n, 2, 3)` boxes of proxies, as last given to `create` or `move` (float32).
    fn boxes<'py>(
        &self,
        py: Python<'py>,
        ids: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let raw = id_values(ids)?;
        let flat = self.locked(py, |s| {
            let ids = s.ids(&raw)?;
            let tree = s.inner.tree();
            ids.iter()
                .map(|&id| tree.tight_aabb(id).map_err(errors::core))
                .map(|b| b.map(|b| [b.min.to_array(), b.max.to_array()]))
                .collect::<PyResult<Vec<[[f32; 3]; 2]>>>()
        })??;
        let n = flat.len();
        let flat: Vec<f32> = flat.into_iter().flatten().flatten().collect();
        PyArray1::from_vec(py, flat).reshape([n, 2, 3])
    }

    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.locked(py, |s| s.inner.tree().proxy_count() - s.destroyed.len())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let (proxies, pairs) = self.locked(py, |s| {
            (
                s.inner.tree().proxy_count() - s.destroyed.len(),
                s.inner.pair_count(),
            )
        })?;
        Ok(format!(
            "boxwood.BroadPhase({proxies} proxies, {pairs} pairs)"
        ))
    }
}

fn lock(state: &Mutex<State>) -> std::sync::MutexGuard<'_, State> {
    // Nothing panics while the lock is held; were something to, later calls go on rather than all
    // failing on a poisoned lock.
    state.lock().unwrap_or_else(|e| e.into_inner())
}

impl PyBroadPhase {
    /// `work` on the locked state, waiting for the lock without the GIL (another Python thread may hold
    /// it while it runs without the GIL itself).
    fn locked<T: Send>(
        &self,
        py: Python<'_>,
        work: impl FnOnce(&mut State) -> T + Send,
    ) -> PyResult<T> {
        let state = &self.state;
        Ok(py.detach(|| work(&mut lock(state))))
    }
}
