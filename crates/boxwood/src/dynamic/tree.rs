//! The dynamic AABB tree: a node pool with a free list, proxies with user data, insertion and removal of
//! leaves, fat boxes with a margin and predictive enlargement.

use glam::Vec3;

use super::node::{TreeNode, ENLARGED, FREE, NULL};
use super::proxy::ProxyId;
use crate::{Aabb, Error};

/// How fat boxes are made from tight ones.
///
/// A fat box is the tight box grown by `margin` on every side and, along each axis, by
/// `displacement_multiplier` times that axis's displacement on the side the proxy moves to, so a proxy
/// moving steadily keeps its fat box for several steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TreeConfig {
    pub margin: f32,
    pub displacement_multiplier: f32,
}

impl Default for TreeConfig {
    /// Box2D's defaults: 0.1 length units of margin, four steps of predicted motion.
    fn default() -> Self {
        Self {
            margin: 0.1,
            displacement_multiplier: 4.0,
        }
    }
}

/// A bounding volume hierarchy over moving boxes (the model is Box2D v3's `b2DynamicTree` and Bullet's
/// `btDbvt`). Each proxy holds a tight box (what the caller last gave) and a fat box (what the tree stores),
/// and a `u64` of user data.
///
/// ```
/// use boxwood::dynamic::{DynamicTree, TreeConfig};
/// use boxwood::{Aabb, Vec3};
///
/// let mut tree = DynamicTree::new(TreeConfig::default());
/// let a = tree.create(Aabb::new(Vec3::ZERO, Vec3::ONE), 7)?;
/// let b = tree.create(Aabb::new(Vec3::splat(5.0), Vec3::splat(6.0)), 8)?;
/// // Small moves stay inside the fat box: the tree is not touched.
/// let nudged = Aabb::new(Vec3::splat(0.05), Vec3::splat(1.05));
/// assert!(!tree.move_proxy(a, nudged, Vec3::splat(0.05))?);
/// assert_eq!(tree.tight_aabb(a)?, nudged);
/// let mut found = Vec::new();
/// tree.query(&Aabb::new(Vec3::splat(0.5), Vec3::splat(0.6)), |id, user| {
///     found.push((id, user));
///     true
/// });
/// assert_eq!(found, vec![(a, 7)]);
/// tree.destroy(b)?;
/// assert!(tree.destroy(b).is_err());
/// assert!(tree.validate().is_empty());
/// # Ok::<(), boxwood::Error>(())
/// ```
#[derive(Clone, Debug)]
pub struct DynamicTree {
    pub(crate) config: TreeConfig,
    pub(crate) nodes: Vec<TreeNode>,
    pub(crate) root: u32,
    pub(crate) free_node: u32,
    pub(crate) node_count: u32,
    pub(crate) proxies: ProxyTable,
    /// Slots whose leaves [`DynamicTree::enlarge_proxy`] marked since the last rebuild (a destroyed or
    /// reused slot may linger: the rebuild skips leaves that are not marked).
    pub(crate) enlarged: Vec<u32>,
}

/// The per-proxy columns, indexed by proxy slot.
#[derive(Clone, Debug, Default)]
pub(crate) struct ProxyTable {
    /// The leaf of a live proxy, `NULL` for a free slot.
    pub leaf: Vec<u32>,
    pub generation: Vec<u32>,
    pub user: Vec<u64>,
    pub tight: Vec<Aabb>,
    /// A copy of each leaf's fat box, in slot order: the per-step containment test of every proxy reads
    /// this column in sequence instead of one scattered tree node per proxy.
    pub fat: Vec<Aabb>,
    /// Free slots, reused last-freed first.
    pub free: Vec<u32>,
}

pub(crate) fn check_box(aabb: &Aabb) -> Result<(), Error> {
    if aabb.is_finite() && aabb.min.cmple(aabb.max).all() {
        Ok(())
    } else {
        Err(Error::InvalidProxyBox {
            min: aabb.min.to_array(),
            max: aabb.max.to_array(),
        })
    }
}

impl DynamicTree {
    pub fn new(config: TreeConfig) -> Self {
        Self {
            config,
            nodes: Vec::new(),
            root: NULL,
            free_node: NULL,
            node_count: 0,
            proxies: ProxyTable::default(),
            enlarged: Vec::new(),
        }
    }

    pub fn config(&self) -> TreeConfig {
        self.config
    }

    /// Live proxies.
    pub fn proxy_count(&self) -> usize {
        self.proxies.leaf.len() - self.proxies.free.len()
    }

    /// Size of the proxy table (live and free slots): every proxy index is below it.
    pub fn proxy_capacity(&self) -> usize {
        self.proxies.leaf.len()
    }

    /// Allocated nodes (leaves and interior).
    pub fn node_count(&self) -> usize {
        self.node_count as usize
    }

    /// Height of the root (0 for a single leaf, 0 for the empty tree).
    pub fn height(&self) -> u32 {
        if self.root == NULL {
            0
        } else {
            u32::from(self.nodes[self.root as usize].height)
        }
    }

    /// The SAH cost of the tree: the summed surface areas of interior nodes over the root's (0 for fewer
    /// than two leaves). Lower means fewer node visits per query.
    pub fn sah_cost(&self) -> f64 {
        if self.root == NULL || self.nodes[self.root as usize].is_leaf() {
            return 0.0;
        }
        // In f64: the areas of boxes near f32::MAX overflow f32.
        let area = |b: &Aabb| {
            let e = b.max.as_dvec3() - b.min.as_dvec3();
            e.x * e.y + e.y * e.z + e.z * e.x
        };
        let root_area = area(&self.nodes[self.root as usize].aabb);
        let inner: f64 = self
            .nodes
            .iter()
            .filter(|n| n.flags & FREE == 0 && !n.is_leaf())
            .map(|n| area(&n.aabb))
            .sum();
        if root_area > 0.0 {
            inner / root_area
        } else {
            0.0
        }
    }

    /// The box of the root: every fat box lies inside it.
    pub fn root_aabb(&self) -> Option<Aabb> {
        (self.root != NULL).then(|| self.nodes[self.root as usize].aabb)
    }

    /// Checks that `id` names a live proxy and returns its slot.
    pub(crate) fn slot(&self, id: ProxyId) -> Result<usize, Error> {
        let i = id.index as usize;
        match (self.proxies.leaf.get(i), self.proxies.generation.get(i)) {
            (Some(&leaf), Some(&g)) if leaf != NULL && g == id.generation => Ok(i),
            _ => Err(Error::StaleProxy {
                index: id.index,
                generation: id.generation,
            }),
        }
    }

    /// The live proxy in slot `index`, if any.
    pub fn proxy_at(&self, index: u32) -> Option<ProxyId> {
        let i = index as usize;
        (self.proxies.leaf.get(i).is_some_and(|&l| l != NULL)).then(|| ProxyId {
            index,
            generation: self.proxies.generation[i],
        })
    }

    pub fn user_data(&self, id: ProxyId) -> Result<u64, Error> {
        Ok(self.proxies.user[self.slot(id)?])
    }

    /// The box last given to `create` or `move_proxy`.
    pub fn tight_aabb(&self, id: ProxyId) -> Result<Aabb, Error> {
        Ok(self.proxies.tight[self.slot(id)?])
    }

    /// The box the tree stores for the proxy; it contains the tight box.
    pub fn fat_aabb(&self, id: ProxyId) -> Result<Aabb, Error> {
        Ok(self.proxies.fat[self.slot(id)?])
    }

    /// Adds a proxy with a fat box of `aabb` plus the margin. Rejects NaN, infinite and inverted boxes.
    pub fn create(&mut self, aabb: Aabb, user: u64) -> Result<ProxyId, Error> {
        check_box(&aabb)?;
        let fat = self.fatten(&aabb, Vec3::ZERO);
        if self.proxies.leaf.len() >= NULL as usize && self.proxies.free.is_empty() {
            return Err(Error::TooLarge {
                count: self.proxies.leaf.len() + 1,
            });
        }
        let index = match self.proxies.free.pop() {
            Some(i) => i,
            None => {
                let p = &mut self.proxies;
                p.leaf.push(NULL);
                p.generation.push(0);
                p.user.push(0);
                p.tight.push(aabb);
                p.fat.push(fat);
                (p.leaf.len() - 1) as u32
            }
        };
        let leaf = self.allocate_node();
        let node = &mut self.nodes[leaf as usize];
        node.aabb = fat;
        node.child1 = index;
        let i = index as usize;
        self.proxies.leaf[i] = leaf;
        self.proxies.user[i] = user;
        self.proxies.tight[i] = aabb;
        self.proxies.fat[i] = fat;
        self.insert_leaf(leaf, true);
        Ok(ProxyId {
            index,
            generation: self.proxies.generation[i],
        })
    }

    /// Removes a proxy; its handle (and every copy) becomes stale.
    pub fn destroy(&mut self, id: ProxyId) -> Result<(), Error> {
        let i = self.slot(id)?;
        let leaf = self.proxies.leaf[i];
        self.remove_leaf(leaf);
        self.free_node(leaf);
        self.proxies.leaf[i] = NULL;
        self.proxies.generation[i] = self.proxies.generation[i].wrapping_add(1);
        self.proxies.free.push(id.index);
        Ok(())
    }

    /// Checks a move and records the proxy's new tight box; returns its slot.
    fn set_tight(&mut self, id: ProxyId, aabb: Aabb, displacement: Vec3) -> Result<usize, Error> {
        let i = self.slot(id)?;
        check_box(&aabb)?;
        if !displacement.is_finite() {
            return Err(Error::InvalidDisplacement(displacement.to_array()));
        }
        self.proxies.tight[i] = aabb;
        Ok(i)
    }

    /// Gives the leaf of slot `i` a new fat box (the node and the slot's copy); returns the leaf.
    fn set_fat(&mut self, i: usize, fat: Aabb) -> u32 {
        self.proxies.fat[i] = fat;
        let leaf = self.proxies.leaf[i];
        self.nodes[leaf as usize].aabb = fat;
        leaf
    }

    /// Gives the proxy a new tight box. When the box leaves the fat box (or the fat box has become much
    /// larger than needed), the leaf is re-inserted with a new fat box grown by the margin and by the
    /// displacement; returns whether that happened.
    pub fn move_proxy(
        &mut self,
        id: ProxyId,
        aabb: Aabb,
        displacement: Vec3,
    ) -> Result<bool, Error> {
        let i = self.set_tight(id, aabb, displacement)?;
        let fat = self.proxies.fat[i];
        if fat.contains_aabb(&aabb) {
            // Re-insert a box grown far beyond its proxy (after a fast move ended), else keep it.
            let huge = self.fatten(&aabb, displacement * 4.0);
            let margin4 = Aabb::new(
                huge.min - 3.0 * self.config.margin,
                huge.max + 3.0 * self.config.margin,
            );
            if margin4.contains_aabb(&fat) {
                return Ok(false);
            }
        }
        let leaf = self.proxies.leaf[i];
        self.remove_leaf(leaf);
        self.set_fat(i, self.fatten(&aabb, displacement));
        self.insert_leaf(leaf, true);
        Ok(true)
    }

    /// Gives the proxy a new tight box; when it leaves the fat box, the fat box and its ancestors grow
    /// in place (no restructuring) and are marked for the next [`DynamicTree::rebuild`]. Returns whether
    /// the fat box changed. Cheaper than [`DynamicTree::move_proxy`] when many proxies move per step.
    pub fn enlarge_proxy(
        &mut self,
        id: ProxyId,
        aabb: Aabb,
        displacement: Vec3,
    ) -> Result<bool, Error> {
        let i = self.set_tight(id, aabb, displacement)?;
        if self.proxies.fat[i].contains_aabb(&aabb) {
            return Ok(false);
        }
        let fat = self.fatten(&aabb, displacement);
        let leaf = self.set_fat(i, fat);
        let node = &mut self.nodes[leaf as usize];
        if node.flags & ENLARGED == 0 {
            self.enlarged.push(id.index);
        }
        node.flags |= ENLARGED;
        let mut index = node.parent;
        while index != NULL {
            let n = &mut self.nodes[index as usize];
            if n.flags & ENLARGED != 0 && n.aabb.contains_aabb(&fat) {
                // Everything above was marked and grown by an earlier enlargement.
                break;
            }
            n.aabb.grow_aabb(&fat);
            n.flags |= ENLARGED;
            index = n.parent;
        }
        Ok(true)
    }

    pub(crate) fn fatten(&self, aabb: &Aabb, displacement: Vec3) -> Aabb {
        let m = Vec3::splat(self.config.margin);
        let d = displacement * self.config.displacement_multiplier;
        Aabb::new(
            aabb.min - m + d.min(Vec3::ZERO),
            aabb.max + m + d.max(Vec3::ZERO),
        )
    }

    pub(crate) fn allocate_node(&mut self) -> u32 {
        self.node_count += 1;
        if self.free_node == NULL {
            self.nodes.push(TreeNode::EMPTY);
            return (self.nodes.len() - 1) as u32;
        }
        let index = self.free_node;
        self.free_node = self.nodes[index as usize].parent;
        self.nodes[index as usize] = TreeNode::EMPTY;
        index
    }

    pub(crate) fn free_node(&mut self, index: u32) {
        self.node_count -= 1;
        let node = &mut self.nodes[index as usize];
        *node = TreeNode::EMPTY;
        node.parent = self.free_node;
        node.flags = FREE;
        self.free_node = index;
    }

    /// Links a detached leaf into the tree next to the cheapest sibling, refitting and (when `rotate`)
    /// rotating on the way up.
    pub(crate) fn insert_leaf(&mut self, leaf: u32, rotate: bool) {
        if self.root == NULL {
            self.root = leaf;
            self.nodes[leaf as usize].parent = NULL;
            return;
        }
        let leaf_box = self.nodes[leaf as usize].aabb;
        let sibling = self.find_best_sibling(&leaf_box);
        let old_parent = self.nodes[sibling as usize].parent;
        let new_parent = self.allocate_node();
        {
            let sib = self.nodes[sibling as usize];
            let p = &mut self.nodes[new_parent as usize];
            p.parent = old_parent;
            p.aabb = leaf_box.union(&sib.aabb);
            p.height = sib.height + 1;
            // Ancestors of enlarged nodes stay enlarged, so the next rebuild reaches them.
            p.flags = sib.flags & ENLARGED;
            p.child1 = sibling;
            p.child2 = leaf;
        }
        if old_parent == NULL {
            self.root = new_parent;
        } else {
            let op = &mut self.nodes[old_parent as usize];
            if op.child1 == sibling {
                op.child1 = new_parent;
            } else {
                op.child2 = new_parent;
            }
        }
        self.nodes[sibling as usize].parent = new_parent;
        self.nodes[leaf as usize].parent = new_parent;
        self.refit_upwards(old_parent, rotate);
    }

    /// Recomputes boxes and heights from `index` to the root, rotating each node when asked.
    pub(crate) fn refit_upwards(&mut self, mut index: u32, rotate: bool) {
        while index != NULL {
            let n = self.nodes[index as usize];
            // The walk is a chain of dependent loads: start the next one early.
            crate::prefetch::prefetch(&self.nodes, n.parent as usize);
            let (c1, c2) = (
                &self.nodes[n.child1 as usize],
                &self.nodes[n.child2 as usize],
            );
            let aabb = c1.aabb.union(&c2.aabb);
            let height = 1 + c1.height.max(c2.height);
            let enlarged = (c1.flags | c2.flags) & ENLARGED;
            let node = &mut self.nodes[index as usize];
            node.aabb = aabb;
            node.height = height;
            node.flags |= enlarged;
            if rotate {
                self.rotate(index);
            }
            index = n.parent;
        }
    }

    /// Unlinks a leaf (kept allocated) and frees its parent, the sibling taking the parent's place.
    pub(crate) fn remove_leaf(&mut self, leaf: u32) {
        if leaf == self.root {
            self.root = NULL;
            return;
        }
        let parent = self.nodes[leaf as usize].parent;
        let p = self.nodes[parent as usize];
        let sibling = if p.child1 == leaf { p.child2 } else { p.child1 };
        if p.parent == NULL {
            self.root = sibling;
            self.nodes[sibling as usize].parent = NULL;
        } else {
            let gp = &mut self.nodes[p.parent as usize];
            if gp.child1 == parent {
                gp.child1 = sibling;
            } else {
                gp.child2 = sibling;
            }
            self.nodes[sibling as usize].parent = p.parent;
        }
        self.free_node(parent);
        self.refit_upwards(p.parent, false);
        self.nodes[leaf as usize].parent = NULL;
    }
}
