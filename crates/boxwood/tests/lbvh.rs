//! The LBVH builder and refitting: valid trees on awkward input, the same tree for any thread count,
//! exact refitted boxes, and ray queries against brute force.

mod common;

use boxwood::{Aabb, BuildConfig, BuilderKind, Bvh, MeshBvh, Ray, TriangleMesh, Vec3};
use common::{brute_closest, sphere, triangle_soup, Rng};

fn lbvh() -> BuildConfig {
    BuildConfig::new(BuilderKind::Lbvh)
}

fn configs() -> [BuildConfig; 3] {
    [
        lbvh(),
        BuildConfig {
            max_leaf_size: 1,
            ..lbvh()
        },
        BuildConfig {
            max_leaf_size: 255,
            ..lbvh()
        },
    ]
}

fn build_valid(boxes: &[Aabb], config: &BuildConfig) -> Bvh {
    let bvh = Bvh::build(boxes, config).unwrap();
    bvh.validate_with_boxes(boxes)
        .unwrap_or_else(|p| panic!("{config:?}: {p:?}"));
    let stats = bvh.stats();
    assert_eq!(stats.primitives, boxes.len());
    assert!(stats.max_leaf_size <= config.max_leaf_size);
    // The depth the builder records is the real one.
    let measured = Bvh::from_parts(bvh.nodes().to_vec(), bvh.prim_indices().to_vec()).unwrap();
    assert_eq!(bvh.depth(), measured.depth());
    bvh
}

/// Every node's box computed independently: the union of the boxes of the primitives below it.
fn fresh_bounds(bvh: &Bvh, boxes: &[Aabb]) -> Vec<Aabb> {
    fn below(bvh: &Bvh, boxes: &[Aabb], i: usize, out: &mut Vec<Aabb>) -> Aabb {
        let n = bvh.nodes()[i];
        let b = if n.is_leaf() {
            bvh.prim_indices()[n.first as usize..(n.first + n.count) as usize]
                .iter()
                .fold(Aabb::EMPTY, |b, &p| b.union(&boxes[p as usize]))
        } else {
            let l = below(bvh, boxes, n.first as usize, out);
            l.union(&below(bvh, boxes, n.first as usize + 1, out))
        };
        out[i] = b;
        b
    }
    let mut out = vec![Aabb::EMPTY; bvh.nodes().len()];
    if !out.is_empty() {
        below(bvh, boxes, 0, &mut out);
    }
    out
}

fn node_boxes(bvh: &Bvh) -> Vec<Aabb> {
    bvh.nodes().iter().map(|n| n.bounds()).collect()
}

#[test]
fn zero_one_and_two_primitives() {
    for config in configs() {
        assert!(build_valid(&[], &config).is_empty());
        let one = build_valid(&[Aabb::new(Vec3::ZERO, Vec3::ONE)], &config);
        assert_eq!((one.nodes().len(), one.depth()), (1, 0));
        let two = [
            Aabb::new(Vec3::ZERO, Vec3::ONE),
            Aabb::new(Vec3::splat(5.0), Vec3::splat(6.0)),
        ];
        let bvh = build_valid(&two, &config);
        assert_eq!(node_boxes(&bvh), fresh_bounds(&bvh, &two));
    }
}

#[test]
fn degenerate_inputs_give_valid_trees() {
    let mut rng = Rng(21);
    let equal = vec![Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)); 1000];
    let points: Vec<Aabb> = (0..700)
        .map(|_| Aabb::from_point(rng.vec3(0.0, 1.0)))
        .collect();
    let flat: Vec<Aabb> = (0..700)
        .map(|_| Aabb::from_point(rng.vec3(0.0, 1.0).with_y(3.0)))
        .collect();
    let line: Vec<Aabb> = (0..700)
        .map(|i| Aabb::from_point(Vec3::new(i as f32, 0.0, 0.0)))
        .collect();
    let huge: Vec<Aabb> = (0..500)
        .map(|i| {
            let p = rng.vec3(-1.0, 1.0) * f32::MAX;
            match i % 3 {
                0 => Aabb::new(Vec3::splat(-f32::MAX), Vec3::splat(f32::MAX)),
                _ => Aabb::from_point(p),
            }
        })
        .collect();
    let tiny: Vec<Aabb> = (0..500)
        .map(|_| Aabb::from_point(rng.vec3(-1.0, 1.0) * 1e-30))
        .collect();
    // Coordinates spanning many orders of magnitude: most codes collide in the lowest cells.
    let exponential: Vec<Aabb> = (0..120)
        .map(|i| Aabb::from_point(Vec3::new(1.5f32.powi(i), 0.0, 0.0)))
        .collect();
    for boxes in [&equal, &points, &flat, &line, &huge, &tiny, &exponential] {
        for config in configs() {
            let bvh = build_valid(boxes, &config);
            assert_eq!(node_boxes(&bvh), fresh_bounds(&bvh, boxes));
        }
    }
    // Equal codes split by position: balanced, not a chain.
    let bvh = build_valid(
        &equal,
        &BuildConfig {
            max_leaf_size: 1,
            ..lbvh()
        },
    );
    assert_eq!(bvh.depth(), 10);
}

#[test]
fn random_soups_give_valid_trees() {
    let mut rng = Rng(22);
    for n in [3usize, 10, 100, 1000, 20_000] {
        let boxes = triangle_soup(&mut rng, n, 10.0, 0.5).triangle_bounds();
        for config in configs() {
            let bvh = build_valid(&boxes, &config);
            assert_eq!(node_boxes(&bvh), fresh_bounds(&bvh, &boxes));
        }
    }
}

#[test]
fn sah_collapse_lowers_the_cost() {
    let mut rng = Rng(24);
    let boxes = triangle_soup(&mut rng, 20_000, 100.0, 0.5).triangle_bounds();
    let singles = build_valid(
        &boxes,
        &BuildConfig {
            max_leaf_size: 1,
            ..lbvh()
        },
    )
    .stats();
    let collapsed = build_valid(&boxes, &lbvh()).stats();
    assert!(
        collapsed.sah_cost < singles.sah_cost,
        "{collapsed:?} vs {singles:?}"
    );
    assert!(collapsed.leaves < singles.leaves);
}

fn rays(rng: &mut Rng, n: usize, lo: f32, hi: f32) -> Vec<Ray> {
    (0..n)
        .map(|_| Ray::new(rng.vec3(lo, hi), rng.direction()))
        .collect()
}

fn check_rays(bvh: &MeshBvh, mesh: &TriangleMesh, rays: &[Ray]) {
    for (i, ray) in rays.iter().enumerate() {
        let expected = brute_closest(mesh, ray).map(|h| h.0);
        assert_eq!(bvh.intersect(ray).map(|h| h.t), expected, "ray {i} {ray:?}");
        assert_eq!(bvh.occluded(ray), expected.is_some(), "ray {i}");
    }
}

/// Moves every vertex along a smooth wave, keeping the topology.
fn wave(mesh: &TriangleMesh, time: f32) -> TriangleMesh {
    let positions = mesh
        .positions()
        .iter()
        .map(|p| *p + Vec3::new((p.y * 3.0 + time).sin(), (p.z * 2.0 + time).cos(), p.x) * 0.3)
        .collect();
    TriangleMesh::new(positions, mesh.indices().to_vec()).unwrap()
}

#[test]
fn refit_gives_fresh_bounds_and_exact_queries() {
    let mut rng = Rng(25);
    let meshes = [sphere(3), triangle_soup(&mut rng, 3000, 2.0, 0.1)];
    for mesh in &meshes {
        for config in [
            lbvh(),
            BuildConfig::default(),
            BuildConfig::new(BuilderKind::Median),
        ] {
            let mut bvh = MeshBvh::new(mesh, &config).unwrap();
            let topology = (bvh.bvh().nodes().len(), bvh.bvh().prim_indices().to_vec());
            for frame in 1..4 {
                let moved = wave(mesh, frame as f32);
                let boxes = moved.triangle_bounds();
                bvh.refit(&moved).unwrap();
                let tree = bvh.bvh();
                assert_eq!(tree.nodes().len(), topology.0);
                assert_eq!(tree.prim_indices(), topology.1.as_slice());
                assert_eq!(node_boxes(tree), fresh_bounds(tree, &boxes));
                tree.validate_with_boxes(&boxes).unwrap();
                check_rays(&bvh, &moved, &rays(&mut rng, 300, -2.0, 3.0));
            }
        }
    }
}

#[test]
fn refit_follows_any_layout() {
    // Children stored before their parent: the refit must not rely on the builders' order.
    let boxes = [
        Aabb::new(Vec3::ZERO, Vec3::ONE),
        Aabb::new(Vec3::splat(2.0), Vec3::splat(3.0)),
        Aabb::new(Vec3::splat(4.0), Vec3::splat(5.0)),
    ];
    let all = Aabb::new(Vec3::ZERO, Vec3::splat(5.0));
    let nodes = vec![
        boxwood::Node::interior(&all, 3),
        boxwood::Node::leaf(&boxes[1], 1, 1),
        boxwood::Node::leaf(&boxes[2], 2, 1),
        boxwood::Node::leaf(&boxes[0], 0, 1),
        boxwood::Node::interior(&boxes[1].union(&boxes[2]), 1),
    ];
    let mut bvh = Bvh::from_parts(nodes, vec![0, 1, 2]).unwrap();
    let moved: Vec<Aabb> = boxes
        .iter()
        .map(|b| Aabb::new(b.min * -2.0 - Vec3::ONE, b.max * -2.0))
        .map(|b| Aabb::new(b.min.min(b.max), b.min.max(b.max)))
        .collect();
    bvh.refit(&moved).unwrap();
    assert_eq!(node_boxes(&bvh), fresh_bounds(&bvh, &moved));
    bvh.validate_with_boxes(&moved).unwrap();
}

#[test]
fn refit_rejects_bad_input() {
    let mesh = sphere(1);
    let boxes = mesh.triangle_bounds();
    let mut bvh = Bvh::build(&boxes, &lbvh()).unwrap();
    let before = bvh.clone();
    assert!(bvh.refit(&boxes[1..]).is_err());
    let mut bad = boxes.clone();
    bad[3] = Aabb::new(Vec3::ZERO, Vec3::new(f32::NAN, 1.0, 1.0));
    assert!(matches!(
        bvh.refit(&bad),
        Err(boxwood::Error::InvalidPrimitiveBox { primitive: 3, .. })
    ));
    bad[3] = Aabb::EMPTY;
    assert!(bvh.refit(&bad).is_err());
    assert!(bvh == before, "a failed refit changes nothing");
    let mut mesh_bvh = MeshBvh::new(&mesh, &lbvh()).unwrap();
    assert!(mesh_bvh.refit(&sphere(2)).is_err());
    assert!(MeshBvh::new(&mesh, &lbvh()).unwrap().bvh() == mesh_bvh.bvh());
}

#[test]
fn lbvh_rays_match_brute_force() {
    let mut rng = Rng(26);
    for mesh in [sphere(4), triangle_soup(&mut rng, 5000, 1.0, 0.05)] {
        for config in configs() {
            let bvh = MeshBvh::new(&mesh, &config).unwrap();
            check_rays(&bvh, &mesh, &rays(&mut rng, 500, -1.5, 1.5));
        }
    }
}

#[test]
fn name_parses() {
    assert_eq!("lbvh".parse::<BuilderKind>().unwrap(), BuilderKind::Lbvh);
    assert_eq!(BuilderKind::Lbvh.to_string(), "lbvh");
    assert!(BuilderKind::ALL.contains(&BuilderKind::Lbvh));
}

/// A tree rebuilt again and again in its own storage, over inputs that grow, shrink, vanish and
/// change shape, is each time the tree a fresh build gives, and stays valid.
#[test]
fn rebuilds_equal_fresh_builds() {
    let mut rng = Rng(31);
    let sizes = [1000usize, 1000, 70_000, 3, 0, 1, 70_000, 40_000, 2, 5000];
    for config in configs() {
        let mut bvh = Bvh::default();
        for &n in &sizes {
            let boxes = triangle_soup(&mut rng, n, 10.0, 0.5).triangle_bounds();
            bvh.rebuild(&boxes, &config).unwrap();
            assert_eq!(bvh, build_valid(&boxes, &config), "{n} boxes, {config:?}");
            bvh.validate_with_boxes(&boxes).unwrap();
            // A clone holds the nodes alone, and is the same tree.
            assert_eq!(bvh.clone(), bvh);
        }
    }
    // Other builders replace the tree with a fresh build.
    let boxes = triangle_soup(&mut rng, 2000, 10.0, 0.5).triangle_bounds();
    let sah = BuildConfig::default();
    let mut bvh = Bvh::build(&boxes, &lbvh()).unwrap();
    bvh.rebuild(&boxes, &sah).unwrap();
    assert_eq!(bvh, Bvh::build(&boxes, &sah).unwrap());
}

#[test]
fn a_failed_rebuild_leaves_the_tree_as_it_was() {
    let mut rng = Rng(32);
    let mut boxes = triangle_soup(&mut rng, 5000, 10.0, 0.5).triangle_bounds();
    let mut bvh = Bvh::build(&boxes, &lbvh()).unwrap();
    let before = bvh.clone();
    for bad in [
        Aabb::EMPTY,
        Aabb::new(Vec3::ZERO, Vec3::new(1.0, f32::NAN, 1.0)),
        Aabb::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 1.0, 1.0)),
        Aabb::new(Vec3::splat(f32::NEG_INFINITY), Vec3::ZERO),
    ] {
        boxes[4321] = bad;
        let err = bvh.rebuild(&boxes, &lbvh()).unwrap_err();
        assert!(
            matches!(
                err,
                boxwood::Error::InvalidPrimitiveBox {
                    primitive: 4321,
                    ..
                }
            ),
            "{err:?}"
        );
        // The same error as a fresh build's (compared as text: NaN is not equal to itself).
        let fresh = Bvh::build(&boxes, &lbvh()).unwrap_err();
        assert_eq!(format!("{err:?}"), format!("{fresh:?}"));
        assert_eq!(bvh, before);
    }
    let bad_config = BuildConfig {
        max_leaf_size: 0,
        ..lbvh()
    };
    assert!(bvh.rebuild(&boxes, &bad_config).is_err());
    assert_eq!(bvh, before);
}

/// The LBVH's tree in its own storage is the same on one, two and three threads.
#[test]
fn rebuilds_do_not_depend_on_the_thread_count() {
    let mut rng = Rng(33);
    let boxes = triangle_soup(&mut rng, 150_000, 10.0, 0.5).triangle_bounds();
    let trees: Vec<Bvh> = [1, 2, 3]
        .iter()
        .map(|&threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut bvh = Bvh::build(&boxes[..1000], &lbvh()).unwrap();
                bvh.rebuild(&boxes, &lbvh()).unwrap();
                bvh
            })
        })
        .collect();
    assert_eq!(trees[0], trees[1]);
    assert_eq!(trees[0], trees[2]);
}
