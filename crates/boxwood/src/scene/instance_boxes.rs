//! The boxes a commit builds the TLAS over: one per live instance of a non-empty geometry.

use glam::Vec3;

use crate::{parallel, Aabb, Error};

/// Instances per task of the parallel passes: a few thousand instances still go to both threads.
const CHUNK: usize = 2048;

/// The world boxes of the instances that go into the TLAS, in id order, with their centroids and ids.
pub(crate) struct InstanceBoxes {
    pub ids: Vec<u32>,
    pub boxes: Vec<Aabb>,
    pub centroids: Vec<Vec3>,
}

impl InstanceBoxes {
    /// From the world box of every instance slot (empty for a removed instance or an empty
    /// geometry). Fails on the first box that overflows `f32`.
    pub fn gather(world: Vec<Aabb>) -> Result<Self, Error> {
        // Per run: how many boxes it keeps and its first overflowing one.
        let runs = parallel::map_chunks(&world, CHUNK, |run| {
            let kept = run.iter().filter(|b| !b.is_empty()).count();
            let overflow = run.iter().position(|b| !b.is_empty() && !b.is_finite());
            (kept, overflow)
        });
        let overflow = runs
            .iter()
            .enumerate()
            .find_map(|(r, &(_, at))| Some(r * CHUNK + at?));
        if let Some(id) = overflow {
            let b = world[id];
            return Err(Error::InstanceBoxOverflow {
                instance: id as u32,
                min: b.min.to_array(),
                max: b.max.to_array(),
            });
        }
        let kept: usize = runs.iter().map(|&(kept, _)| kept).sum();
        let (ids, boxes): (Vec<u32>, Vec<Aabb>) = if kept == world.len() {
            // Every slot is live, the common case of a moving scene: the boxes stay where they are.
            ((0..kept as u32).collect(), world)
        } else {
            world
                .into_iter()
                .enumerate()
                .filter(|(_, b)| !b.is_empty())
                .map(|(id, b)| (id as u32, b))
                .unzip()
        };
        let centroids = parallel::map_indices(boxes.len(), CHUNK, |i| boxes[i].centroid());
        Ok(Self {
            ids,
            boxes,
            centroids,
        })
    }
}
