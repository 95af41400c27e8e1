//! The canonical tree of a [`super::MeshBvh`] with a wide layout, whose refit waits for a query that
//! needs it.
//!
//! Ray queries on the wide layouts never read the canonical tree, and a deforming mesh refits every
//! frame, so refitting it (a million nodes for dragon) each time would cost more than the wide refit
//! itself. What the wide refit leaves behind (its blocks, and the boxes of the degenerate triangles,
//! which the blocks store as NaN) gives every triangle's box; the first query that reads the canonical
//! tree (closest point, every hit, mesh against mesh, `MeshBvh::bvh`) refits it from those, once, to
//! exactly the boxes an eager refit would have given.

use std::sync::{Mutex, OnceLock, PoisonError};

use crate::wide::RefitBoxes;
use crate::{Aabb, Bvh};

/// The tree is in exactly one of two places: `fresh` once its boxes are up to date, `stale` while it
/// waits for a refit from `boxes`.
#[derive(Debug, Default)]
pub(super) struct CanonicalTree {
    fresh: OnceLock<Bvh>,
    stale: Mutex<Option<Bvh>>,
    /// What the last wide refit wrote besides the wide tree.
    boxes: RefitBoxes,
    /// The tree's, known without refitting it.
    primitive_count: usize,
}

impl Clone for CanonicalTree {
    fn clone(&self) -> Self {
        Self {
            fresh: self.fresh.clone(),
            stale: Mutex::new(self.lock_stale().clone()),
            boxes: self.boxes.clone(),
            primitive_count: self.primitive_count,
        }
    }
}

impl CanonicalTree {
    pub fn new(tree: Bvh) -> Self {
        Self {
            primitive_count: tree.primitive_count(),
            fresh: OnceLock::from(tree),
            ..Self::default()
        }
    }

    pub fn primitive_count(&self) -> usize {
        self.primitive_count
    }

    /// The tree with its boxes up to date, refitted first if a wide refit left it stale:
    /// `slot_box(boxes, slot)` is then the box of the triangle at each slot of the tree, from what that
    /// refit wrote.
    pub fn get(&self, slot_box: impl Fn(&RefitBoxes, usize) -> Aabb + Sync) -> &Bvh {
        self.fresh.get_or_init(|| {
            let mut tree = self
                .lock_stale()
                .take()
                .expect("a canonical tree that is not fresh is stale");
            tree.refit_leaves_with(|slot, _| slot_box(&self.boxes, slot));
            tree
        })
    }

    /// The tree to change in place; only for a tree that no wide refit leaves stale (`Bvh2`).
    pub fn fresh_mut(&mut self) -> &mut Bvh {
        self.fresh
            .get_mut()
            .expect("only the wide layouts defer the refit")
    }

    /// Marks the tree stale, and returns the boxes to write for its refit.
    pub fn defer_refit(&mut self) -> &mut RefitBoxes {
        if let Some(tree) = self.fresh.take() {
            *self.stale.get_mut().unwrap_or_else(PoisonError::into_inner) = Some(tree);
        }
        &mut self.boxes
    }

    fn lock_stale(&self) -> std::sync::MutexGuard<'_, Option<Bvh>> {
        // A panic in another thread's refit leaves nothing half-written that matters here: the tree is
        // taken out before the refit starts, so a poisoned lock holds `None` or an untouched tree.
        self.stale.lock().unwrap_or_else(PoisonError::into_inner)
    }
}
