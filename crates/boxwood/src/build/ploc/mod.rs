//! PLOC after Meister & Bittner 2018, "Parallel Locally-Ordered Clustering for Bounding Volume
//! Hierarchy Construction".
//!
//! 1. The primitives are sorted along a Morton curve (the LBVH's codes and radix sort,
//!    [`super::lbvh::morton_order_within`], over a cube rather than the centroid bounds: see
//!    [`morton_cube`]); each starts as a cluster ([`clusters`]).
//! 2. Every iteration, each cluster finds its nearest neighbour among the `ploc_radius` clusters on
//!    either side in that order, the distance being the surface area of the two boxes' union
//!    ([`search`]); mutual nearest neighbours merge into a new node, which takes the place of the left
//!    one, and the rest keep their order ([`merge`]). This repeats until one cluster, the root, remains.
//! 3. Each iteration's new nodes are summarised (box, count, SAH cost) as the LBVH summarises its
//!    nodes, which makes the subtrees the SAH prefers into leaves of up to `max_leaf_size`
//!    primitives; one top-down pass lays the tree out ([`layout`]).
//!
//! Every step of an iteration runs in parallel over the same fixed chunks of positions, and nothing
//! depends on how they are spread over threads: ties in the search go to the lower position, so the
//! smallest pair of all is always mutual and every iteration merges; new nodes are numbered in
//! position order. The tree is the same for any thread count.
//!
//! The tree's depth is at most the number of iterations, which the stall guard ([`merge`]) bounds by
//! about `32 ln(n) + 32`. On bunny it never fired at radius 16 (and once at radius 64, measured with
//! the threshold at 1/16). While fewer than 32 clusters are left it does not fire on a single merge,
//! so inputs where every pair ties (all boxes equal) end in a chain of up to 31 clusters at the top.

mod clusters;
mod layout;
mod merge;
mod search;

use glam::Vec3;

use super::lbvh;
use super::BuildConfig;
use crate::{Aabb, Bvh};
use clusters::Clusters;
use layout::{Made, Tree};

/// Every pass of an iteration works on chunks of this many positions (a unit of parallel work).
const CHUNK: usize = 1024;

pub(crate) fn build(boxes: &[Aabb], centroids: &[Vec3], config: &BuildConfig) -> Bvh {
    if boxes.is_empty() {
        return Bvh::default();
    }
    let (_, order) = lbvh::morton_order_within(centroids, &morton_cube(centroids));
    let sorted_boxes = lbvh::gather_by(&order, |i| boxes[i as usize]);
    let tree = Tree {
        sorted_boxes: &sorted_boxes,
        config,
    };
    let (made, root) = cluster(&tree, config.ploc_radius as usize);
    tree.finish(&made, root, &order)
}

/// The cube over the centroid bounds, its side their longest extent, so that the Morton cells are
/// cubes whatever the scene's proportions, as the union areas the clustering compares weigh every axis
/// alike (measured: SAH cost 0.1 to 1 % lower on bunny, dragon and crytek_sponza than with the
/// centroid bounds, which stretch each axis to the same number of cells); the centroid bounds
/// themselves where the cube's far corner would overflow.
fn morton_cube(centroids: &[Vec3]) -> Aabb {
    let bounds = super::morton::centroid_bounds(centroids);
    let side = (bounds.max - bounds.min).max_element();
    let cube = Aabb::new(bounds.min, (bounds.min + Vec3::splat(side)).max(bounds.max));
    if cube.max.is_finite() {
        cube
    } else {
        bounds
    }
}

/// Clusters the Morton-sorted boxes bottom-up: the internal nodes, summarised, and the root (an
/// internal node, or `LEAF | 0` for one primitive).
fn cluster(tree: &Tree<'_>, radius: usize) -> (Vec<Made>, u32) {
    let n = tree.sorted_boxes.len();
    let mut clusters = Clusters::from_boxes(tree.sorted_boxes);
    let mut next = Clusters::with_capacity(n);
    let mut made = bytemuck::zeroed_vec::<Made>(n - 1);
    let mut nearest = vec![0u32; n];
    let mut starts = Vec::new();
    let mut merged = 0;
    while clusters.len > 1 {
        let nearest = &mut nearest[..clusters.len];
        search::nearest_neighbours(&clusters, radius, nearest);
        merge::pair_up(nearest, &mut starts);
        let merges = starts[starts.len() - 1].merges as usize;
        let made = &mut made[..merged + merges];
        merge::merge(
            &clusters,
            nearest,
            &starts,
            merged as u32,
            &mut made[merged..],
            &mut next,
        );
        tree.summarize(made, merged);
        merged += merges;
        std::mem::swap(&mut clusters, &mut next);
    }
    (made, clusters.node[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::lbvh::LEAF;

    /// PLOC the obvious way, one cluster at a time: the children of each internal node in the order
    /// they are made, and the root.
    fn cluster_slow(sorted_boxes: &[Aabb], radius: usize) -> (Vec<[u32; 2]>, u32) {
        let mut c = Clusters::from_boxes(sorted_boxes);
        let mut children = Vec::new();
        while c.len > 1 {
            let mut nearest = search::tests::nearest_slow(&c, radius);
            merge::pair_up(&mut nearest, &mut Vec::new());
            let mut next = Vec::new();
            for (p, &j) in nearest.iter().enumerate() {
                let j = j as usize;
                if nearest[j] as usize != p {
                    next.push((c.lo(p), c.hi(p), c.node[p]));
                } else if p < j {
                    next.push((
                        c.lo(p).min(c.lo(j)),
                        c.hi(p).max(c.hi(j)),
                        children.len() as u32,
                    ));
                    children.push([c.node[p], c.node[j]]);
                }
            }
            let mut out = c.parts();
            for (t, &(lo, hi, node)) in next.iter().enumerate() {
                out.set(t, lo, hi, node);
            }
            c.set_len(next.len());
        }
        (children, c.node[0])
    }

    #[test]
    fn parallel_clustering_equals_the_obvious_one() {
        let mut rng = crate::test_rng::TestRng(21);
        for n in [1usize, 2, 3, 50, 3 * CHUNK + 11] {
            // Lattice points, so that ties are common, and boxes of random sizes around them.
            let boxes: Vec<Aabb> = (0..n)
                .map(|_| {
                    let c = (rng.vec3() * 8.0).floor();
                    Aabb::new(c, c + (rng.vec3().abs() * 2.0).floor())
                })
                .collect();
            for radius in [1, 4, 16] {
                let config = BuildConfig::new(crate::BuilderKind::Ploc);
                let tree = Tree {
                    sorted_boxes: &boxes,
                    config: &config,
                };
                let (made, root) = cluster(&tree, radius);
                let children: Vec<[u32; 2]> = made.iter().map(|m| m.children).collect();
                assert_eq!(
                    (children, root),
                    cluster_slow(&boxes, radius),
                    "n {n} radius {radius}"
                );
                if n == 1 {
                    assert_eq!(root, LEAF);
                }
            }
        }
    }

    #[test]
    fn layout_equals_the_generic_relabelling() {
        let mut rng = crate::test_rng::TestRng(8);
        for n in [1usize, 2, 9, 5000, 20_000] {
            let boxes = rng.varied_boxes(n);
            let order: Vec<u32> = (0..n as u32).rev().collect();
            for (max_leaf_size, traversal) in [(1, 1.0), (8, 1.0), (8, 0.3), (255, 3.0)] {
                let config = BuildConfig {
                    max_leaf_size,
                    sah: crate::bvh::SahCost {
                        traversal,
                        intersection: 1.0,
                    },
                    ..BuildConfig::new(crate::BuilderKind::Ploc)
                };
                let tree = Tree {
                    sorted_boxes: &boxes,
                    config: &config,
                };
                let (made, root) = cluster(&tree, 8);
                let bvh = tree.finish(&made, root, &order);
                let generic = crate::build::relabel::Tree {
                    children: made.iter().map(|m| m.children).collect(),
                    root,
                };
                let expected = generic.into_bvh(&order, &boxes, &config);
                assert!(bvh == expected, "n {n} {config:?}");
                assert_eq!(bvh.depth(), expected.depth());
            }
        }
    }

    #[test]
    fn morton_cells_are_cubes_unless_that_overflows() {
        let long = [Vec3::new(-1.0, 2.0, 0.0), Vec3::new(7.0, 3.0, 0.5)];
        let cube = morton_cube(&long);
        assert_eq!((cube.min, cube.max), (long[0], Vec3::new(7.0, 10.0, 8.0)));
        let huge = [Vec3::splat(-3e38), Vec3::new(3e38, 0.0, 0.0)];
        let bounds = morton_cube(&huge);
        assert_eq!((bounds.min, bounds.max), (huge[0], huge[1]));
        let one = [Vec3::ONE];
        assert_eq!(morton_cube(&one).max, Vec3::ONE);
    }

    #[test]
    fn growing_gaps_stay_shallow() {
        // x = i^2: each point's nearest is its left neighbour, so without the guard one pair merges
        // per iteration and the tree is a chain.
        let xs: Vec<f32> = (0..20_000).map(|i| (i * i) as f32).collect();
        let boxes: Vec<Aabb> = xs
            .iter()
            .map(|&x| Aabb::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x, 1.0, 1.0)))
            .collect();
        let config = BuildConfig {
            max_leaf_size: 1,
            ..BuildConfig::new(crate::BuilderKind::Ploc)
        };
        let tree = Tree {
            sorted_boxes: &boxes,
            config: &config,
        };
        let (made, root) = cluster(&tree, 16);
        assert_eq!(made.len(), xs.len() - 1);
        let order: Vec<u32> = (0..xs.len() as u32).collect();
        let bvh = tree.finish(&made, root, &order);
        assert!(bvh.depth() < 400, "depth {}", bvh.depth());
        bvh.validate_with_boxes(&boxes).unwrap();
    }
}
