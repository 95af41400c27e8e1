//! The boxes a commit builds the TLAS over: one per live instance of a non-empty geometry, written
//! straight into the builder's records, with what the traversal needs of each instance.

use super::tlas::TlasEntry;
use super::Instance;
use crate::build::prim_ref::{PrimRef, RunBounds};
use crate::{parallel, Aabb, Error};

/// Instances per task of the parallel pass: a few thousand instances still go to both threads, and
/// 10,000 make ten tasks, which two threads share evenly.
const CHUNK: usize = 1024;

/// Fills `refs` (kept from commit to commit, so no allocation when the count stays the same) with one
/// record per instance that goes into the TLAS, in id order: its world box, the box's centre as the
/// centroid, and its id; and `entries`, by id, with what the traversal needs of each instance (read
/// while the instance is at hand, rather than gathered in tree order later). Returns the records'
/// bounds. The world boxes, their check and their bounds are one pass, on every thread; fails on the
/// first box that overflows `f32`.
pub(crate) fn instance_refs(
    instances: &[Option<Instance>],
    geometry_bounds: &[Aabb],
    refs: &mut Vec<PrimRef>,
    entries: &mut Vec<TlasEntry>,
) -> Result<RunBounds, Error> {
    refs.resize(instances.len(), bytemuck::Zeroable::zeroed());
    entries.resize(instances.len(), TlasEntry::default());
    // Per run: how many instances it keeps, its first overflowing one and the bounds of the kept.
    let runs = parallel::map_chunk_pairs_mut(refs, entries, CHUNK, |k, run, entries| {
        let first = k * CHUNK;
        let mut kept = 0;
        let mut overflow = None;
        let mut bounds = RunBounds::EMPTY;
        for (j, (r, entry)) in run.iter_mut().zip(entries).enumerate() {
            let id = first + j;
            let world = instances[id].as_ref().map_or(Aabb::EMPTY, |instance| {
                *entry = TlasEntry::new(id as u32, instance);
                let object = &geometry_bounds[instance.geometry.0 as usize];
                instance.transform.transform_aabb(object)
            });
            *r = PrimRef {
                min: world.min.into(),
                max: world.max.into(),
                centroid: world.centroid(),
                id: id as u32,
            };
            if world.is_empty() {
                continue;
            }
            if !world.is_finite() {
                overflow = overflow.or(Some(id));
            }
            kept += 1;
            bounds.grow(r);
        }
        (kept, overflow, bounds)
    });
    if let Some(id) = runs.iter().find_map(|&(_, overflow, _)| overflow) {
        let r = &refs[id];
        return Err(Error::InstanceBoxOverflow {
            instance: id as u32,
            min: r.min.to_array(),
            max: r.max.to_array(),
        });
    }
    let kept: usize = runs.iter().map(|&(kept, _, _)| kept).sum();
    if kept < refs.len() {
        // Removed instances and empty geometries leave gaps: close them, in order.
        refs.retain(|r| !Aabb::new(r.min.into(), r.max.into()).is_empty());
    }
    Ok(runs
        .iter()
        .fold(RunBounds::EMPTY, |all, &(_, _, run)| all.union(&run)))
}
