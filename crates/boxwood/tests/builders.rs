//! Builders: valid trees on every kind of input, identical trees for any thread count, depth guard.

mod common;

use boxwood::{Aabb, BuildConfig, BuilderKind, Bvh, Error, Ray, Vec3};
use common::{triangle_soup, Rng};

/// Every builder, and the binned SAH with one primitive per leaf (the TLAS's), which has a builder of
/// its own.
fn kinds() -> impl Iterator<Item = BuildConfig> {
    BuilderKind::ALL
        .into_iter()
        .map(BuildConfig::new)
        .chain([one_per_leaf()])
}

fn one_per_leaf() -> BuildConfig {
    BuildConfig {
        max_leaf_size: 1,
        ..BuildConfig::new(BuilderKind::BinnedSah)
    }
}

fn build_valid(boxes: &[Aabb], config: &BuildConfig) -> Bvh {
    let bvh = Bvh::build(boxes, config).unwrap();
    bvh.validate_with_boxes(boxes).unwrap_or_else(|p| {
        panic!(
            "{config:?}: {}",
            p.iter().map(|p| p.to_string() + "; ").collect::<String>()
        )
    });
    let stats = bvh.stats();
    assert!(stats.max_leaf_size <= config.max_leaf_size, "{stats:?}");
    assert_eq!(stats.primitives, boxes.len());
    bvh
}

#[test]
fn zero_and_one_primitive() {
    for config in kinds() {
        let empty = build_valid(&[], &config);
        assert!(empty.is_empty());
        assert_eq!(empty.stats().sah_cost, 0.0);
        let one = build_valid(&[Aabb::new(Vec3::ZERO, Vec3::ONE)], &config);
        assert_eq!(one.nodes().len(), 1);
        assert_eq!(one.depth(), 0);
    }
}

#[test]
fn all_centroids_equal() {
    let boxes = vec![Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)); 1000];
    for config in kinds() {
        let bvh = build_valid(&boxes, &config);
        // PLOC's stall guard halves tied clusters only while 32 or more are left (see ploc.rs).
        let limit = if config.builder == BuilderKind::Ploc {
            10 + 32
        } else {
            10
        };
        assert!(
            bvh.depth() <= limit,
            "count-median splits keep it balanced: {}",
            bvh.depth()
        );
    }
}

#[test]
fn points_flat_boxes_and_lines() {
    let mut rng = Rng(11);
    let points: Vec<Aabb> = (0..500)
        .map(|_| Aabb::from_point(rng.vec3(0.0, 1.0)))
        .collect();
    let flat: Vec<Aabb> = (0..500)
        .map(|_| {
            let p = rng.vec3(0.0, 1.0).with_y(0.0);
            Aabb::new(p, p + Vec3::new(0.01, 0.0, 0.01))
        })
        .collect();
    let line: Vec<Aabb> = (0..500)
        .map(|i| Aabb::from_point(Vec3::X * i as f32))
        .collect();
    for boxes in [points, flat, line] {
        for config in kinds() {
            build_valid(&boxes, &config);
        }
    }
}

#[test]
fn huge_and_tiny_coordinates() {
    let mut rng = Rng(12);
    for scale in [1e-30f32, 1e-10, 1e10, 1e30, 1e37] {
        let boxes: Vec<Aabb> = (0..2000)
            .map(|_| {
                let p = rng.vec3(-1.0, 1.0) * scale;
                Aabb::new(p, p + Vec3::splat(0.01 * scale))
            })
            .collect();
        for config in kinds() {
            build_valid(&boxes, &config);
        }
    }
    // Mixed: most near the origin, some very far away.
    let mixed: Vec<Aabb> = (0..1000)
        .map(|i| {
            Aabb::from_point(Vec3::splat(if i % 100 == 0 {
                3e38
            } else {
                i as f32 * 1e-20
            }))
        })
        .collect();
    for config in kinds() {
        build_valid(&mixed, &config);
    }
}

#[test]
fn invalid_boxes_and_settings_are_errors() {
    let good = Aabb::new(Vec3::ZERO, Vec3::ONE);
    let nan = Aabb::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE);
    let inf = Aabb::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 1.0, 1.0));
    let inverted = Aabb::new(Vec3::ONE, Vec3::ZERO);
    for bad in [nan, inf, inverted, Aabb::EMPTY] {
        let e = Bvh::build(&[good, bad], &BuildConfig::default()).unwrap_err();
        assert!(
            matches!(e, Error::InvalidPrimitiveBox { primitive: 1, .. }),
            "{e}"
        );
    }
    for config in [
        BuildConfig {
            bins: 1,
            ..Default::default()
        },
        BuildConfig {
            bins: 33,
            ..Default::default()
        },
        BuildConfig {
            max_leaf_size: 0,
            ..Default::default()
        },
        BuildConfig {
            max_leaf_size: 256,
            ..Default::default()
        },
    ] {
        let e = Bvh::build(&[good], &config).unwrap_err();
        assert!(e.to_string().starts_with("invalid build setting"), "{e}");
    }
    let e = Bvh::build_with_centroids(&[good], &[], &BuildConfig::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid build setting: 1 boxes but 0 centroids"
    );
    assert_eq!(
        "sah".parse::<BuilderKind>().unwrap(),
        BuilderKind::BinnedSah
    );
    assert!("nope".parse::<BuilderKind>().is_err());
}

#[test]
fn identical_trees_for_any_thread_count() {
    let mut rng = Rng(13);
    let mesh = triangle_soup(&mut rng, 60_000, 100.0, 1.0);
    let boxes = mesh.triangle_bounds();
    for config in kinds() {
        let build_on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| Bvh::build(&boxes, &config).unwrap())
        };
        let reference = build_on(1);
        reference.validate_with_boxes(&boxes).unwrap();
        for threads in [2, 3, 8] {
            assert!(
                build_on(threads) == reference,
                "{config:?} differs with {threads} threads"
            );
        }
    }
}

/// Boxes at exponentially growing distances, which make the SAH peel off a few per level.
fn exponential_boxes() -> Vec<Aabb> {
    (0..120)
        .map(|i| {
            let x = 1.5f32.powi(i);
            Aabb::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x * 1.01, 1.0, 1.0))
        })
        .collect()
}

/// Rays aimed at the first 500 boxes, which may overlap (a ray may meet another box first), hit what
/// brute force over all boxes hits first.
fn closest_boxes_match_brute_force(bvh: &Bvh, boxes: &[Aabb]) {
    for b in &boxes[..500] {
        let ray = Ray::new(b.centroid() - Vec3::Z * 5.0, Vec3::Z);
        let entry = |id: u32| ray.intersect_aabb(&boxes[id as usize]).map(|(t, _)| t);
        let brute = (0..boxes.len() as u32)
            .filter_map(entry)
            .min_by(f32::total_cmp);
        let hit = bvh.closest_hit(&ray, |_, id, t_max| {
            entry(id).filter(|&t| t < t_max).map(|t| (t, id))
        });
        assert_eq!(hit.map(|h| h.0), brute);
    }
}

/// Finds every box with a ray aimed at it, the boxes being custom primitives of the tree.
fn find_every_box(bvh: &Bvh, boxes: &[Aabb]) {
    for (i, b) in boxes.iter().enumerate() {
        let ray = Ray::new(b.centroid() - Vec3::Z * 5.0, Vec3::Z);
        let hit = bvh.closest_hit(&ray, |_, id, t_max| {
            let (t, _) = ray.intersect_aabb(&boxes[id as usize])?;
            (t < t_max).then_some((t, id))
        });
        assert_eq!(hit.map(|h| h.1), Some(i as u32));
        assert!(bvh.any_hit(&ray, |_, id| ray
            .intersect_aabb(&boxes[id as usize])
            .is_some()));
    }
}

#[test]
fn depth_guard_bounds_the_depth() {
    let boxes = exponential_boxes();
    let free = build_valid(
        &boxes,
        &BuildConfig {
            max_leaf_size: 1,
            ..Default::default()
        },
    );
    for max_depth in [2, 8] {
        let config = BuildConfig {
            max_leaf_size: 1,
            max_depth,
            ..Default::default()
        };
        let bvh = build_valid(&boxes, &config);
        // Below the guard, count-median splits: at most log2(120) < 7 more levels.
        assert!(
            bvh.depth() <= max_depth + 7,
            "depth {} over guard {max_depth}",
            bvh.depth()
        );
        assert!(bvh.depth() < free.depth());
        find_every_box(&bvh, &boxes);
    }
}

#[test]
fn trees_deeper_than_the_inline_stack_traverse() {
    // A caterpillar: node k has a leaf (box k) and the rest of the tree as children, 150 levels deep.
    let n = 151u32;
    let boxes: Vec<Aabb> = (0..n)
        .map(|i| {
            Aabb::new(
                Vec3::new(i as f32, 0.0, 0.0),
                Vec3::new(i as f32 + 0.5, 1.0, 1.0),
            )
        })
        .collect();
    let span = |from: u32| Aabb::new(boxes[from as usize].min, boxes[n as usize - 1].max);
    let mut nodes = vec![boxwood::Node::interior(&span(0), 1)];
    for k in 0..n - 1 {
        nodes.push(boxwood::Node::leaf(&boxes[k as usize], k, 1));
        if k + 1 == n - 1 {
            nodes.push(boxwood::Node::leaf(&boxes[k as usize + 1], k + 1, 1));
        } else {
            nodes.push(boxwood::Node::interior(
                &span(k + 1),
                nodes.len() as u32 + 1,
            ));
        }
    }
    let bvh = Bvh::from_parts(nodes, (0..n).collect()).unwrap();
    assert_eq!(bvh.depth(), n - 1);
    find_every_box(&bvh, &boxes);
}

#[test]
fn sah_beats_median_on_clustered_input() {
    let mut rng = Rng(14);
    let mesh = triangle_soup(&mut rng, 20_000, 100.0, 0.5);
    let boxes = mesh.triangle_bounds();
    for leaf in [8, 1] {
        let config = |builder| BuildConfig {
            max_leaf_size: leaf,
            ..BuildConfig::new(builder)
        };
        let median = build_valid(&boxes, &config(BuilderKind::Median)).stats();
        let sah = build_valid(&boxes, &config(BuilderKind::BinnedSah)).stats();
        assert!(
            sah.sah_cost < median.sah_cost,
            "leaves of {leaf}: sah {} median {}",
            sah.sah_cost,
            median.sah_cost
        );
    }
}

#[test]
fn one_per_leaf_finds_every_box_and_stays_near_the_exact_sweep() {
    let mut rng = Rng(15);
    // Overlapping boxes of mixed sizes, like instances scattered over a scene.
    let boxes: Vec<Aabb> = (0..5000)
        .map(|_| {
            let c = rng.vec3(0.0, 100.0);
            let e = Vec3::splat(rng.range(0.5, 4.0));
            Aabb::new(c - e, c + e)
        })
        .collect();
    let bvh = one_per_leaf_near_the_exact_sweep(&boxes);
    assert_eq!(bvh.stats().leaves, boxes.len());
}

/// Builds one per leaf over `boxes`, checks its closest hits against brute force, and its SAH cost
/// against leaves of two, which go through the general driver, whose small nodes take the exact
/// sweep: the binned small nodes of one primitive per leaf cost little quality.
fn one_per_leaf_near_the_exact_sweep(boxes: &[Aabb]) -> Bvh {
    let bvh = build_valid(boxes, &one_per_leaf());
    closest_boxes_match_brute_force(&bvh, boxes);
    let pairs = build_valid(
        boxes,
        &BuildConfig {
            max_leaf_size: 2,
            ..one_per_leaf()
        },
    );
    let (one, two) = (bvh.stats().sah_cost, pairs.stats().sah_cost);
    assert!(one < two * 1.1, "one per leaf {one}, up to two {two}");
    bvh
}

#[test]
fn one_per_leaf_over_flat_layouts_stays_near_the_exact_sweep() {
    // One per leaf leaves out an axis along which the centroids spread less than an eighth as far as
    // along the widest: instances on a ground plane, and (where that axis does separate them) two
    // floors of instances, 10 apart over a 100 x 100 square.
    let mut rng = Rng(16);
    let instance = |rng: &mut Rng, floor: f32| {
        let c = Vec3::new(
            rng.range(0.0, 100.0),
            floor + rng.range(0.0, 1.0),
            rng.range(0.0, 100.0),
        );
        let e = Vec3::splat(rng.range(0.3, 1.0));
        Aabb::new(c - e, c + e)
    };
    let ground: Vec<Aabb> = (0..4000).map(|_| instance(&mut rng, 0.0)).collect();
    let floors: Vec<Aabb> = (0..4000)
        .map(|i| instance(&mut rng, 10.0 * (i % 2) as f32))
        .collect();
    for boxes in [ground, floors] {
        one_per_leaf_near_the_exact_sweep(&boxes);
    }
}

#[test]
fn validate_reports_what_is_wrong() {
    let mut rng = Rng(15);
    let boxes: Vec<Aabb> = (0..50)
        .map(|_| Aabb::from_point(rng.vec3(0.0, 1.0)))
        .collect();
    let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
    let (nodes, prims) = (bvh.nodes().to_vec(), bvh.prim_indices().to_vec());

    let mut dup = prims.clone();
    dup[1] = dup[0];
    let problems = Bvh::from_parts(nodes.clone(), dup).unwrap_err();
    let text: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
    assert!(
        text.iter()
            .any(|t| t.contains("in more than one leaf slot")),
        "{text:?}"
    );
    assert!(text.iter().any(|t| t.contains("is in no leaf")), "{text:?}");

    let mut cycle = nodes.clone();
    let interior = cycle
        .iter()
        .position(|n| n.count == 0 && n.first > 1)
        .unwrap();
    cycle[interior].first = 1;
    assert!(Bvh::from_parts(cycle, prims.clone()).is_err());

    let mut shrunk = nodes.clone();
    shrunk[0].max = shrunk[0].min;
    let problems = Bvh::from_parts(shrunk, prims.clone()).unwrap_err();
    assert!(problems
        .iter()
        .any(|p| p.to_string().contains("is not inside its parent 0")));

    let mut out_of_range = nodes.clone();
    out_of_range[0].first = 10_000;
    assert!(Bvh::from_parts(out_of_range, prims.clone()).is_err());

    let rebuilt = Bvh::from_parts(nodes, prims).unwrap();
    assert_eq!(rebuilt.depth(), bvh.depth());
    let mut moved = boxes.clone();
    moved[3] = Aabb::from_point(Vec3::splat(7.0));
    assert!(bvh.validate_with_boxes(&moved).is_err());
}
