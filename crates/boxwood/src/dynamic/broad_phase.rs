//! The broad phase: a dynamic tree, a move buffer, and per step the exact set of overlapping pairs with
//! the pairs that began and ended.

use glam::Vec3;

use super::pair_set::{difference, merge_kept_into, overlapping_into, pair_key, pair_slots};
use super::proxy::ProxyId;
use super::tree::{DynamicTree, TreeConfig};
use crate::{Aabb, Error};

/// How a moved proxy's new fat box gets into the tree.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MoveStrategy {
    /// Remove and re-insert the leaf at once (Box2D 2.4, Bullet): [`DynamicTree::move_proxy`].
    Reinsert,
    /// Grow the leaf and its ancestors in place, then rebuild the enlarged part of the tree once per
    /// step (Box2D v3), or re-insert the enlarged leaves when they are few: [`DynamicTree::enlarge_proxy`]
    /// and [`DynamicTree::rebuild`]. The default: faster on every size of the benchmark
    /// (docs/BENCHMARKS.md).
    #[default]
    EnlargeAndRebuild,
}

/// Settings of a [`BroadPhase`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BroadPhaseConfig {
    pub tree: TreeConfig,
    pub strategy: MoveStrategy,
    /// Find the pairs of moved proxies on rayon's threads (only with the `parallel` feature; ignored
    /// otherwise). The results are identical either way.
    pub parallel: bool,
}

/// Collision filter of a proxy: two proxies pair only when each one's category is in the other's mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Filter {
    pub category: u64,
    pub mask: u64,
}

impl Default for Filter {
    /// Category 1, pairs with everything.
    fn default() -> Self {
        Self {
            category: 1,
            mask: u64::MAX,
        }
    }
}

impl Filter {
    #[inline]
    fn accepts(&self, other: &Filter) -> bool {
        self.category & other.mask != 0 && other.category & self.mask != 0
    }
}

/// The pairs that changed in one [`BroadPhase::update`], each ordered by proxy index, in pair order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PairEvents {
    /// Pairs whose tight boxes overlap now and did not before.
    pub begun: Vec<(ProxyId, ProxyId)>,
    /// Pairs whose tight boxes overlapped before and do not now (or one proxy was destroyed).
    pub ended: Vec<(ProxyId, ProxyId)>,
}

/// A broad phase over a [`DynamicTree`].
///
/// Moves go into a move buffer; [`BroadPhase::update`] queries the tree with each moved fat box, keeps a
/// persistent set of candidate pairs (fat boxes overlap, filters agree), tests each candidate's tight
/// boxes, and reports the exact pair set and its change. Pairs are sorted by proxy index, whatever the
/// thread count.
///
/// ```
/// use boxwood::dynamic::{BroadPhase, BroadPhaseConfig};
/// use boxwood::{Aabb, Vec3};
///
/// let mut bp = BroadPhase::new(BroadPhaseConfig::default());
/// let a = bp.create(Aabb::new(Vec3::ZERO, Vec3::ONE), 0)?;
/// let b = bp.create(Aabb::new(Vec3::splat(2.0), Vec3::splat(3.0)), 1)?;
/// assert!(bp.update().begun.is_empty());
/// // b moves onto a's corner: touching counts.
/// bp.move_proxy(b, Aabb::new(Vec3::ONE, Vec3::splat(2.0)), Vec3::splat(-1.0))?;
/// assert_eq!(bp.update().begun, vec![(a, b)]);
/// assert_eq!(bp.pairs().collect::<Vec<_>>(), vec![(a, b)]);
/// bp.destroy(a)?;
/// assert_eq!(bp.update().ended, vec![(a, b)]);
/// assert_eq!(bp.pair_count(), 0);
/// # Ok::<(), boxwood::Error>(())
/// ```
#[derive(Clone, Debug)]
pub struct BroadPhase {
    config: BroadPhaseConfig,
    tree: DynamicTree,
    /// Per proxy slot: the filter, whether the slot is in the move buffer, whether it is live (false from
    /// `destroy` on; the tree keeps the proxy until the end of the next update, so its slot is not reused
    /// within the step).
    filter: Vec<Filter>,
    moved: Vec<bool>,
    alive: Vec<bool>,
    move_buffer: Vec<u32>,
    pending_destroy: Vec<ProxyId>,
    /// Candidate pairs (fat boxes overlap) and exact pairs (tight boxes overlap), sorted keys.
    candidates: Vec<u64>,
    pairs: Vec<u64>,
    scratch: Vec<u64>,
    events: PairEvents,
}

impl BroadPhase {
    pub fn new(config: BroadPhaseConfig) -> Self {
        Self {
            config,
            tree: DynamicTree::new(config.tree),
            filter: Vec::new(),
            moved: Vec::new(),
            alive: Vec::new(),
            move_buffer: Vec::new(),
            pending_destroy: Vec::new(),
            candidates: Vec::new(),
            pairs: Vec::new(),
            scratch: Vec::new(),
            events: PairEvents::default(),
        }
    }

    /// The tree, for queries, statistics and validation.
    pub fn tree(&self) -> &DynamicTree {
        &self.tree
    }

    pub fn config(&self) -> BroadPhaseConfig {
        self.config
    }

    /// Adds a proxy with the default filter; its pairs appear at the next update.
    pub fn create(&mut self, aabb: Aabb, user: u64) -> Result<ProxyId, Error> {
        self.create_filtered(aabb, user, Filter::default())
    }

    pub fn create_filtered(
        &mut self,
        aabb: Aabb,
        user: u64,
        filter: Filter,
    ) -> Result<ProxyId, Error> {
        let id = self.tree.create(aabb, user)?;
        let i = id.index as usize;
        if i == self.filter.len() {
            self.filter.push(filter);
            self.moved.push(false);
            self.alive.push(true);
        } else {
            self.filter[i] = filter;
            self.alive[i] = true;
        }
        self.buffer_move(id.index);
        Ok(id)
    }

    fn live_slot(&self, id: ProxyId) -> Result<usize, Error> {
        let i = self.tree.slot(id)?;
        if self.alive[i] {
            Ok(i)
        } else {
            Err(Error::StaleProxy {
                index: id.index,
                generation: id.generation,
            })
        }
    }

    fn buffer_move(&mut self, slot: u32) {
        if !self.moved[slot as usize] {
            self.moved[slot as usize] = true;
            self.move_buffer.push(slot);
        }
    }

    /// Removes a proxy: its pairs end at the next update, and its handle is stale from now on. The tree
    /// ([`BroadPhase::tree`]) keeps the leaf until that update, so its slot is not reused within the step
    /// and the ended events can name it.
    pub fn destroy(&mut self, id: ProxyId) -> Result<(), Error> {
        let i = self.live_slot(id)?;
        self.alive[i] = false;
        self.pending_destroy.push(id);
        self.buffer_move(id.index);
        Ok(())
    }

    /// Gives the proxy a new tight box (`displacement` predicts the next move, for the fat box). Returns
    /// whether the fat box changed.
    pub fn move_proxy(
        &mut self,
        id: ProxyId,
        aabb: Aabb,
        displacement: Vec3,
    ) -> Result<bool, Error> {
        self.live_slot(id)?;
        let changed = match self.config.strategy {
            MoveStrategy::Reinsert => self.tree.move_proxy(id, aabb, displacement)?,
            MoveStrategy::EnlargeAndRebuild => self.tree.enlarge_proxy(id, aabb, displacement)?,
        };
        if changed {
            self.buffer_move(id.index);
        }
        Ok(changed)
    }

    /// Changes the proxy's filter; its pairs are re-evaluated at the next update.
    pub fn set_filter(&mut self, id: ProxyId, filter: Filter) -> Result<(), Error> {
        let i = self.live_slot(id)?;
        self.filter[i] = filter;
        self.buffer_move(id.index);
        Ok(())
    }

    /// Finds the pairs of the moved proxies, tests every candidate's tight boxes, and returns the pairs
    /// that began and ended since the previous update.
    pub fn update(&mut self) -> &PairEvents {
        if self.config.strategy == MoveStrategy::EnlargeAndRebuild {
            self.tree.rebuild(false);
        }
        let mut found = self.moved_pairs();
        found.sort_unstable();
        // Candidates of unmoved proxies keep their fat boxes; every pair of a moved one was just found.
        let moved = &self.moved;
        let unmoved = |k: u64| {
            let (a, b) = pair_slots(k);
            !moved[a as usize] && !moved[b as usize]
        };
        merge_kept_into(&self.candidates, unmoved, &found, &mut self.scratch);
        std::mem::swap(&mut self.candidates, &mut self.scratch);
        let exact = &mut self.scratch;
        overlapping_into(&self.candidates, &self.tree.proxies.tight, exact);
        let tree = &self.tree;
        let events = &mut self.events;
        events.begun.clear();
        events.ended.clear();
        let ids = |k: u64| {
            let (a, b) = pair_slots(k);
            (tree.id_of(a), tree.id_of(b))
        };
        difference(
            &self.pairs,
            exact,
            |k| events.begun.push(ids(k)),
            |k| events.ended.push(ids(k)),
        );
        std::mem::swap(&mut self.pairs, &mut self.scratch);

        for &slot in &self.move_buffer {
            self.moved[slot as usize] = false;
        }
        self.move_buffer.clear();
        for id in self.pending_destroy.drain(..) {
            // The id was checked live when it was queued, and nothing destroys tree proxies in between.
            let destroyed = self.tree.destroy(id);
            debug_assert!(destroyed.is_ok());
        }
        &self.events
    }

    /// New candidate keys: for each live moved proxy, the proxies whose fat boxes overlap its own. A pair
    /// of two moved proxies is found from the larger slot only, so no key appears twice.
    fn moved_pairs(&self) -> Vec<u64> {
        let find = |slots: &[u32]| {
            let mut keys = Vec::new();
            let mut stack = Vec::with_capacity(64);
            let tree = &self.tree;
            for &s in slots {
                let si = s as usize;
                if !self.alive[si] {
                    continue;
                }
                let fat = tree.proxies.fat[si];
                let filter = self.filter[si];
                tree.query_slots(&fat, &mut stack, |t| {
                    let ti = t as usize;
                    if t != s
                        && self.alive[ti]
                        && !(self.moved[ti] && t > s)
                        && filter.accepts(&self.filter[ti])
                    {
                        keys.push(pair_key(s, t));
                    }
                    true
                });
            }
            keys
        };
        if cfg!(feature = "parallel") && self.config.parallel && self.move_buffer.len() > 256 {
            crate::parallel::map_chunks(&self.move_buffer, 128, find).concat()
        } else {
            find(&self.move_buffer)
        }
    }

    /// The current exact pairs (tight boxes overlap, filters agree), smaller index first, sorted.
    pub fn pairs(&self) -> impl ExactSizeIterator<Item = (ProxyId, ProxyId)> + '_ {
        self.pairs.iter().map(|&k| {
            let (a, b) = pair_slots(k);
            (self.tree.id_of(a), self.tree.id_of(b))
        })
    }

    /// The current exact pairs as proxy indices, smaller first, sorted: the cheapest form to scan.
    pub fn pair_indices(&self) -> impl ExactSizeIterator<Item = (u32, u32)> + '_ {
        self.pairs.iter().map(|&k| pair_slots(k))
    }

    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Pairs whose fat boxes overlap (what the tight test runs on each update).
    pub fn candidate_count(&self) -> usize {
        self.candidates.len()
    }
}
