//! The dynamic AABB tree against brute force: long random create/move/destroy sequences (validated after
//! every operation), degenerate and huge boxes, rejected input, stale handles, height over a long run,
//! bulk builds, segment casts and tree-against-tree traversal.

mod common;

use boxwood::dynamic::{DynamicTree, ProxyId, TreeConfig};
use boxwood::{Aabb, Error, Vec3};
use common::Rng;

fn random_box(rng: &mut Rng, world: f32, size: f32) -> Aabb {
    let min = rng.vec3(0.0, world);
    Aabb::new(min, min + rng.vec3(0.0, size))
}

fn assert_valid(tree: &DynamicTree, context: &str) {
    let problems = tree.validate();
    assert!(problems.is_empty(), "{context}: {problems:?}");
}

/// Every live proxy, by brute force over the proxy slots.
fn live(tree: &DynamicTree) -> Vec<ProxyId> {
    (0..tree.proxy_capacity() as u32)
        .filter_map(|i| tree.proxy_at(i))
        .collect()
}

fn query_sorted(tree: &DynamicTree, b: &Aabb) -> Vec<ProxyId> {
    let mut found = Vec::new();
    let stats = tree.query(b, |id, _| {
        found.push(id);
        true
    });
    assert_eq!(stats.leaves_visited, found.len());
    assert!(stats.nodes_visited <= tree.node_count());
    found.sort();
    found
}

fn brute_query(tree: &DynamicTree, b: &Aabb) -> Vec<ProxyId> {
    live(tree)
        .into_iter()
        .filter(|&id| tree.fat_aabb(id).unwrap().overlaps(b))
        .collect()
}

/// Whether the segment meets the box, in `f64` (an independent slab test).
fn brute_segment(b: &Aabb, o: Vec3, d: Vec3) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for a in 0..3 {
        let (lo, hi, o, d) = (b.min[a] as f64, b.max[a] as f64, o[a] as f64, d[a] as f64);
        if d == 0.0 {
            if o < lo || o > hi {
                return false;
            }
        } else {
            let (ta, tb) = ((lo - o) / d, (hi - o) / d);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    t0 <= t1
}

#[test]
fn random_sequences_match_brute_force_and_validate_after_every_operation() {
    for (seed, use_enlarge) in [(1u64, false), (2, true), (3, false), (4, true)] {
        let mut rng = Rng(seed);
        let mut tree = DynamicTree::new(TreeConfig {
            margin: 0.05,
            displacement_multiplier: 2.0,
        });
        let mut ids: Vec<ProxyId> = Vec::new();
        for step in 0..3000 {
            let r = rng.next_u64() % 10;
            let context = format!("seed {seed} step {step}");
            if r < 4 || ids.is_empty() {
                let id = tree.create(random_box(&mut rng, 10.0, 1.0), step).unwrap();
                assert_eq!(tree.user_data(id).unwrap(), step);
                ids.push(id);
            } else if r < 8 {
                let id = ids[(rng.next_u64() % ids.len() as u64) as usize];
                let old = tree.tight_aabb(id).unwrap();
                let d = rng.vec3(-0.2, 0.2);
                let moved = Aabb::new(old.min + d, old.max + d);
                let changed = if use_enlarge {
                    tree.enlarge_proxy(id, moved, d).unwrap()
                } else {
                    tree.move_proxy(id, moved, d).unwrap()
                };
                let fat = tree.fat_aabb(id).unwrap();
                assert!(fat.contains_aabb(&moved), "{context}");
                if !changed {
                    assert!(fat.contains_aabb(&old), "{context}: unchanged fat box");
                }
            } else {
                let k = (rng.next_u64() % ids.len() as u64) as usize;
                tree.destroy(ids.swap_remove(k)).unwrap();
            }
            if use_enlarge && step % 7 == 0 {
                tree.rebuild(step % 21 == 0);
            }
            assert_valid(&tree, &context);
            assert_eq!(tree.proxy_count(), ids.len());
            if step % 10 == 0 {
                let q = random_box(&mut rng, 10.0, 3.0);
                assert_eq!(query_sorted(&tree, &q), brute_query(&tree, &q), "{context}");
            }
        }
        let mut sorted = ids.clone();
        sorted.sort();
        assert_eq!(live(&tree), sorted);
    }
}

/// A rebuild after few enlargements re-inserts those leaves (it returns their count); after many it
/// rebuilds above them. Both leave a valid tree that answers queries like brute force, also when some
/// enlarged proxies were destroyed, or their slots reused, before the rebuild.
#[test]
fn rebuild_after_few_and_after_many_enlargements_matches_brute_force() {
    let mut rng = Rng(17);
    let mut tree = DynamicTree::new(TreeConfig {
        margin: 0.02,
        displacement_multiplier: 1.0,
    });
    let mut ids: Vec<ProxyId> = (0..800)
        .map(|i| tree.create(random_box(&mut rng, 20.0, 1.0), i).unwrap())
        .collect();
    for round in 0..40 {
        let context = format!("round {round}");
        // Alternate a handful of moves (under one in eight proxies) with most of them moving.
        let moves = if round % 2 == 0 { 1 + round * 2 } else { 600 };
        let mut enlarged = std::collections::BTreeSet::new();
        for _ in 0..moves {
            let k = (rng.next_u64() % ids.len() as u64) as usize;
            let old = tree.tight_aabb(ids[k]).unwrap();
            let d = rng.vec3(-0.5, 0.5);
            if tree
                .enlarge_proxy(ids[k], Aabb::new(old.min + d, old.max + d), d)
                .unwrap()
            {
                enlarged.insert(ids[k]);
            }
        }
        if round % 4 == 0 {
            // Destroy one enlarged proxy and fill its slot again before the rebuild.
            if let Some(&gone) = enlarged.iter().next() {
                enlarged.remove(&gone);
                let k = ids.iter().position(|&id| id == gone).unwrap();
                tree.destroy(gone).unwrap();
                ids[k] = tree.create(random_box(&mut rng, 20.0, 1.0), 1000).unwrap();
            }
        }
        assert_valid(&tree, &context);
        let joined = tree.rebuild(false);
        if round % 2 == 0 {
            assert_eq!(joined, enlarged.len(), "{context}: leaves re-inserted");
        }
        assert_valid(&tree, &context);
        // Nothing is marked any more: a second rebuild has nothing to re-insert.
        assert_eq!(tree.rebuild(false), 0, "{context}");
        assert!(f64::from(tree.height()) <= 2.0 * 800f64.log2(), "{context}");
        for _ in 0..5 {
            let q = random_box(&mut rng, 20.0, 3.0);
            assert_eq!(query_sorted(&tree, &q), brute_query(&tree, &q), "{context}");
        }
    }
}

#[test]
fn degenerate_boxes_points_and_flat_boxes_are_found() {
    let mut tree = DynamicTree::new(TreeConfig {
        margin: 0.0,
        displacement_multiplier: 0.0,
    });
    let point = tree.create(Aabb::from_point(Vec3::splat(1.0)), 0).unwrap();
    let flat = tree
        .create(
            Aabb::new(Vec3::new(0.0, 0.0, 2.0), Vec3::new(3.0, 3.0, 2.0)),
            1,
        )
        .unwrap();
    // Many copies of the same point: every split of equal centres must still terminate.
    let same: Vec<_> = (0..100)
        .map(|i| {
            tree.create(Aabb::from_point(Vec3::splat(5.0)), 10 + i)
                .unwrap()
        })
        .collect();
    assert_valid(&tree, "degenerate");
    assert_eq!(
        query_sorted(&tree, &Aabb::from_point(Vec3::splat(1.0))),
        vec![point]
    );
    assert_eq!(
        query_sorted(&tree, &Aabb::from_point(Vec3::new(1.5, 2.5, 2.0))),
        vec![flat]
    );
    assert_eq!(
        query_sorted(&tree, &Aabb::from_point(Vec3::splat(5.0))),
        same
    );
    tree.rebuild(true);
    assert_valid(&tree, "rebuilt");
    assert_eq!(
        query_sorted(&tree, &Aabb::from_point(Vec3::splat(5.0))).len(),
        100
    );
}

#[test]
fn huge_coordinates_keep_the_tree_valid() {
    let mut rng = Rng(9);
    let mut tree = DynamicTree::new(TreeConfig::default());
    for i in 0..500 {
        let c = rng.vec3(-1e30, 1e30);
        let b = if i % 2 == 0 {
            Aabb::new(c, c + Vec3::splat(1e29))
        } else {
            Aabb::new(Vec3::splat(-3e38), Vec3::splat(3e38))
        };
        tree.create(b, i).unwrap();
    }
    assert_valid(&tree, "huge");
    tree.rebuild(true);
    assert_valid(&tree, "huge rebuilt");
    let q = Aabb::from_point(Vec3::ZERO);
    assert_eq!(query_sorted(&tree, &q), brute_query(&tree, &q));
    assert!(tree.sah_cost().is_finite());
}

#[test]
fn nan_infinite_and_inverted_boxes_are_rejected() {
    let mut tree = DynamicTree::new(TreeConfig::default());
    let good = Aabb::new(Vec3::ZERO, Vec3::ONE);
    let id = tree.create(good, 0).unwrap();
    let bad = [
        Aabb::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE),
        Aabb::new(Vec3::ZERO, Vec3::new(1.0, f32::INFINITY, 1.0)),
        Aabb::new(Vec3::ONE, Vec3::ZERO),
        Aabb::EMPTY,
    ];
    for b in bad {
        assert!(
            matches!(tree.create(b, 1), Err(Error::InvalidProxyBox { .. })),
            "{b:?}"
        );
        assert!(matches!(
            tree.move_proxy(id, b, Vec3::ZERO),
            Err(Error::InvalidProxyBox { .. })
        ));
        assert!(matches!(
            tree.enlarge_proxy(id, b, Vec3::ZERO),
            Err(Error::InvalidProxyBox { .. })
        ));
    }
    assert!(matches!(
        tree.move_proxy(id, good, Vec3::new(0.0, f32::NAN, 0.0)),
        Err(Error::InvalidDisplacement(_))
    ));
    assert!(DynamicTree::build(TreeConfig::default(), [(good, 0), (bad[0], 1)]).is_err());
    assert_eq!(tree.proxy_count(), 1);
    assert_eq!(tree.tight_aabb(id).unwrap(), good);
    assert_valid(&tree, "after rejected input");
}

#[test]
fn stale_and_foreign_handles_are_rejected() {
    let mut tree = DynamicTree::new(TreeConfig::default());
    let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
    let a = tree.create(b, 0).unwrap();
    tree.destroy(a).unwrap();
    let reused = tree.create(b, 1).unwrap();
    assert_eq!(reused.index(), a.index());
    assert_ne!(reused, a);
    let stale = Err(Error::StaleProxy {
        index: a.index(),
        generation: a.generation(),
    });
    assert_eq!(tree.destroy(a), stale);
    assert_eq!(tree.move_proxy(a, b, Vec3::ZERO).map(|_| ()), stale);
    assert_eq!(tree.user_data(a).map(|_| ()), stale);
    let mut other = DynamicTree::new(TreeConfig::default());
    for i in 0..5 {
        other.create(b, i).unwrap();
    }
    let foreign = other.proxy_at(4).unwrap();
    assert!(tree.fat_aabb(foreign).is_err());
    assert_eq!(tree.user_data(reused).unwrap(), 1);
    assert_valid(&tree, "stale");
}

/// Boxes bouncing in a cube for many steps, as in the benchmark; the height must stay near log2 N.
fn height_over_a_long_run(use_enlarge: bool) {
    let n = 4000usize;
    let mut rng = Rng(11);
    let world = 40.0;
    let mut tree = DynamicTree::new(TreeConfig::default());
    let mut bodies: Vec<(Aabb, Vec3, ProxyId)> = (0..n)
        .map(|i| {
            let b = random_box(&mut rng, world, 1.5);
            let v = rng.vec3(-0.06, 0.06);
            (b, v, tree.create(b, i as u64).unwrap())
        })
        .collect();
    let bound = 2.0 * (n as f64).log2();
    for step in 0..300 {
        for (b, v, id) in &mut bodies {
            for a in 0..3 {
                if b.min[a] + v[a] < 0.0 || b.max[a] + v[a] > world {
                    v[a] = -v[a];
                }
            }
            *b = Aabb::new(b.min + *v, b.max + *v);
            if use_enlarge {
                tree.enlarge_proxy(*id, *b, *v).unwrap();
            } else {
                tree.move_proxy(*id, *b, *v).unwrap();
            }
        }
        if use_enlarge {
            tree.rebuild(false);
        }
        assert!(
            f64::from(tree.height()) <= bound,
            "step {step}: height {} > {bound}",
            tree.height()
        );
    }
    assert_valid(&tree, "long run");
}

#[test]
fn height_stays_within_twice_log2_n_with_reinsertion() {
    height_over_a_long_run(false);
}

#[test]
fn height_stays_within_twice_log2_n_with_partial_rebuilds() {
    height_over_a_long_run(true);
}

#[test]
fn bulk_build_and_insertion_answer_queries_alike() {
    let mut rng = Rng(5);
    let boxes: Vec<Aabb> = (0..2000).map(|_| random_box(&mut rng, 20.0, 1.0)).collect();
    let built = DynamicTree::build(
        TreeConfig::default(),
        boxes.iter().enumerate().map(|(i, b)| (*b, i as u64)),
    )
    .unwrap();
    let mut inserted = DynamicTree::new(TreeConfig::default());
    for (i, b) in boxes.iter().enumerate() {
        inserted.create(*b, i as u64).unwrap();
    }
    assert_valid(&built, "built");
    assert!(built.sah_cost() > 0.0 && inserted.sah_cost() > 0.0);
    for _ in 0..200 {
        let q = random_box(&mut rng, 20.0, 2.0);
        assert_eq!(query_sorted(&built, &q), query_sorted(&inserted, &q));
        assert_eq!(query_sorted(&built, &q), brute_query(&built, &q));
    }
    assert!(DynamicTree::build(TreeConfig::default(), [])
        .unwrap()
        .validate()
        .is_empty());
}

#[test]
fn segment_casts_find_every_touched_fat_box() {
    let mut rng = Rng(6);
    let mut tree = DynamicTree::new(TreeConfig::default());
    for i in 0..1500 {
        tree.create(random_box(&mut rng, 20.0, 1.0), i).unwrap();
    }
    let axis_parallel = [Vec3::X * 15.0, Vec3::NEG_Y * 15.0, Vec3::Z * 15.0];
    for k in 0..300 {
        let o = rng.vec3(0.0, 20.0);
        let d = axis_parallel
            .get(k)
            .copied()
            .unwrap_or_else(|| rng.vec3(-10.0, 10.0));
        let mut found = Vec::new();
        tree.ray_cast(o, d, 1.0, |id, _, t_max| {
            found.push(id);
            t_max
        });
        found.sort();
        let expected: Vec<_> = live(&tree)
            .into_iter()
            .filter(|&id| brute_segment(&tree.fat_aabb(id).unwrap(), o, d))
            .collect();
        assert_eq!(found, expected, "segment {k}");
    }
    // A negative return stops the cast; an invalid segment visits nothing.
    let mut calls = 0;
    tree.ray_cast(Vec3::ZERO, Vec3::splat(20.0), 1.0, |_, _, _| {
        calls += 1;
        -1.0
    });
    assert_eq!(calls, 1);
    let stats = tree.ray_cast(Vec3::ZERO, Vec3::splat(f32::NAN), 1.0, |_, _, t| t);
    assert_eq!(stats.nodes_visited, 0);
}

#[test]
fn tree_against_tree_pairs_match_brute_force() {
    let mut rng = Rng(7);
    let mut a = DynamicTree::new(TreeConfig::default());
    let mut b = DynamicTree::new(TreeConfig::default());
    for i in 0..600 {
        a.create(random_box(&mut rng, 15.0, 1.0), i).unwrap();
        b.create(random_box(&mut rng, 15.0, 1.5), i).unwrap();
    }
    let mut found = Vec::new();
    a.query_tree(&b, |x, y| found.push((x, y)));
    found.sort();
    let mut expected = Vec::new();
    for x in live(&a) {
        for y in live(&b) {
            if a.fat_aabb(x).unwrap().overlaps(&b.fat_aabb(y).unwrap()) {
                expected.push((x, y));
            }
        }
    }
    assert!(!expected.is_empty());
    assert_eq!(found, expected);
}
