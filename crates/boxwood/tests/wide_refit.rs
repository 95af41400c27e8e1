//! The refit of the wide layouts: straight from the mesh, with the canonical tree refitted only when a
//! query reads it. After any deformation (large ones, triangles that become degenerate or stop being
//! so, huge and tiny coordinates, several refits in a row with no read in between) the canonical tree
//! must be exactly an eager `Bvh::refit` of the same mesh, the wide tree must answer as a fresh collapse
//! of that tree and as brute force, and the degradation must not depend on the thread count.

mod common;

use boxwood::{BuildConfig, BuilderKind, Bvh, DeformingMeshBvh, Layout, MeshBvh, Ray};
use boxwood::{TriangleMesh, UpdatePolicy, Vec3};
use common::{brute_closest, load_shared, triangle_soup, Rng};

/// Poses of `base` (same triangles, moved): a large wave, a scramble (each triangle of a soup moved
/// most of the way onto another's place), some triangles collapsed onto a point or a line (degenerate) and then opened
/// again, everything scaled up by 1e6 and down by 1e-6.
fn poses(base: &TriangleMesh) -> Vec<(&'static str, TriangleMesh)> {
    let remap = |f: &dyn Fn(usize, Vec3) -> Vec3| {
        let positions = base
            .positions()
            .iter()
            .enumerate()
            .map(|(i, &p)| f(i, p))
            .collect();
        TriangleMesh::new(positions, base.indices().to_vec()).unwrap()
    };
    let b = base.bounds();
    let extent = (b.max - b.min).max_element();
    let n = base.positions().len();
    vec![
        (
            "wave",
            remap(&|_, p| p + Vec3::Y * 0.3 * extent * (p.x * 6.0 / extent).sin()),
        ),
        (
            "scrambled",
            // (For a soup each triangle's corners move together, onto another triangle's place.)
            remap(&|i, p| {
                let (own, other) = (i / 3 * 3, ((i / 3) * 7919 + 13) % (n / 3) * 3);
                p + (base.positions()[other] - base.positions()[own]) * 0.9
            }),
        ),
        (
            "collapsed",
            // Some vertices onto their neighbour: triangles through both become lines or points.
            remap(&|i, p| {
                if i % 6 == 1 {
                    base.positions()[i - 1]
                } else {
                    p
                }
            }),
        ),
        ("reopened", remap(&|_, p| p * 1.5 + Vec3::splat(2.0))),
        ("huge", remap(&|_, p| p * 1e6)),
        ("tiny", remap(&|_, p| p * 1e-6 + Vec3::splat(1e-3))),
    ]
}

/// Rays from outside the mesh's box toward random points in it, and axis-parallel ones.
fn rays(mesh: &TriangleMesh, rng: &mut Rng, n: usize) -> Vec<Ray> {
    let b = mesh.bounds();
    let reach = (b.max - b.min).max_element() * 3.0;
    (0..n)
        .map(|i| {
            let target = b.min + (b.max - b.min) * rng.vec3(0.0, 1.0);
            let direction = if i % 5 == 0 {
                [Vec3::X, -Vec3::Y, Vec3::Z][i % 3]
            } else {
                rng.direction()
            };
            Ray::new(target - direction * reach, direction)
        })
        .collect()
}

/// `bvh` (refitted to `mesh`) against `eager` (the canonical tree refitted to `mesh` by `Bvh::refit`):
/// the wide tree first, while the canonical tree may still wait for its refit, then the canonical tree.
fn assert_refitted(
    bvh: &MeshBvh,
    eager: &Bvh,
    mesh: &TriangleMesh,
    rng: &mut Rng,
    ray_count: usize,
    context: &str,
) {
    let fresh = MeshBvh::from_bvh_with_layout(mesh, eager.clone(), bvh.layout()).unwrap();
    for ray in rays(mesh, rng, ray_count) {
        let hit = bvh.intersect(&ray);
        assert_eq!(hit, fresh.intersect(&ray), "{context}: {ray:?}");
        assert_eq!(
            hit.map(|h| h.t),
            brute_closest(mesh, &ray).map(|e| e.0),
            "{context}: {ray:?}"
        );
        assert_eq!(bvh.occluded(&ray), hit.is_some(), "{context}: {ray:?}");
    }
    assert_eq!(bvh.bvh(), eager, "{context}: canonical tree");
    assert_eq!(
        bvh.bvh().validate_with_boxes(&mesh.triangle_bounds()),
        Ok(()),
        "{context}"
    );
}

#[test]
fn deferred_canonical_refit_equals_an_eager_one() {
    let mut rng = Rng(21);
    let base = triangle_soup(&mut rng, 2500, 10.0, 0.4);
    let configs = [
        BuildConfig::new(BuilderKind::Lbvh),
        BuildConfig::default(),
        BuildConfig {
            max_leaf_size: 1,
            ..Default::default()
        },
    ];
    for layout in Layout::ALL {
        for config in &configs {
            let mut bvh = MeshBvh::with_layout(&base, config, layout).unwrap();
            let mut eager = bvh.bvh().clone();
            for (frame, (name, mesh)) in poses(&base).iter().enumerate() {
                bvh.refit(mesh).unwrap();
                eager.refit(&mesh.triangle_bounds()).unwrap();
                // Every other frame is not read at all: two refits in a row, the canonical tree never
                // refitted in between, must still end as the eager one.
                if frame % 2 == 1 {
                    let context = format!("{layout:?} {config:?} {name}");
                    assert_refitted(&bvh, &eager, mesh, &mut rng, 150, &context);
                }
            }
        }
    }
}

#[test]
fn large_trees_refit_their_subtrees_in_parallel_exactly() {
    // Thousands of wide nodes: the node pass splits into a task per subtree, several levels deep.
    let mut rng = Rng(30);
    let base = triangle_soup(&mut rng, 40_000, 100.0, 0.8);
    for layout in [Layout::Bvh4, Layout::Bvh8] {
        let config = BuildConfig::new(BuilderKind::Lbvh);
        let mut bvh = MeshBvh::with_layout(&base, &config, layout).unwrap();
        let mut eager = bvh.bvh().clone();
        for (name, mesh) in poses(&base).into_iter().take(2) {
            bvh.refit(&mesh).unwrap();
            eager.refit(&mesh.triangle_bounds()).unwrap();
            assert_refitted(&bvh, &eager, &mesh, &mut rng, 40, name);
        }
    }
}

#[test]
fn canonical_queries_and_clones_see_the_refitted_mesh() {
    let mut rng = Rng(4);
    let base = triangle_soup(&mut rng, 800, 10.0, 0.5);
    for layout in [Layout::Bvh4, Layout::Bvh8] {
        for (name, mesh) in poses(&base) {
            let mut bvh = MeshBvh::with_layout(&base, &BuildConfig::default(), layout).unwrap();
            bvh.refit(&mesh).unwrap();
            // A clone taken while the canonical tree waits refits on its own, to the same tree.
            let copy = bvh.clone();
            let p = mesh.triangle(3)[1];
            assert_eq!(
                bvh.closest_point(p).map(|c| c.distance),
                Some(0.0),
                "{name}"
            );
            assert_eq!(copy.bvh(), bvh.bvh(), "{name}");
            let mut eager = Bvh::build(&base.triangle_bounds(), &BuildConfig::default()).unwrap();
            eager.refit(&mesh.triangle_bounds()).unwrap();
            assert_eq!(copy.bvh(), &eager, "{name}");
            // Every hit along a ray reads the canonical tree and the blocks.
            let ray = Ray::new(p - Vec3::Z * 1e4, Vec3::Z);
            let mut all = Vec::new();
            copy.intersect_all(&ray, &mut all);
            assert!(all.iter().any(|h| h.prim == 3), "{name}");
        }
    }
}

#[test]
fn one_triangle_and_empty_meshes_refit() {
    let one = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    let moved = TriangleMesh::new(vec![Vec3::Z, Vec3::Z, Vec3::Z], vec![[0, 1, 2]]).unwrap();
    let empty = TriangleMesh::new(vec![], vec![]).unwrap();
    for layout in Layout::ALL {
        let mut bvh = MeshBvh::with_layout(&one, &BuildConfig::default(), layout).unwrap();
        // Degenerate after the move: a point, never hit, still boxed in the canonical tree.
        bvh.refit(&moved).unwrap();
        assert!(bvh
            .intersect(&Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z))
            .is_none());
        assert_eq!(bvh.bvh().nodes()[0].bounds().min, Vec3::Z);
        bvh.refit(&one).unwrap();
        let hit = bvh.intersect(&Ray::new(Vec3::new(0.2, 0.2, -1.0), Vec3::Z));
        assert_eq!(hit.map(|h| (h.t, h.prim)), Some((1.0, 0)));
        let mut bvh = MeshBvh::with_layout(&empty, &BuildConfig::default(), layout).unwrap();
        bvh.refit(&empty).unwrap();
        assert!(bvh.bvh().is_empty());
        assert!(bvh.refit(&one).is_err());
    }
}

/// The degradation of every frame of a deforming mesh on `threads` threads.
fn degradations(threads: usize, base: &TriangleMesh, frames: &[TriangleMesh]) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let config = BuildConfig::new(BuilderKind::Lbvh);
        let mut bvh = DeformingMeshBvh::new(base, &config).unwrap();
        frames
            .iter()
            .map(|m| {
                bvh.update(m, UpdatePolicy::Refit)
                    .unwrap()
                    .degradation
                    .to_bits()
            })
            .collect()
    })
}

#[test]
fn degradation_is_the_same_on_any_thread_count() {
    // Large enough that both the block pass and the node pass split into parallel tasks.
    let base = triangle_soup(&mut Rng(8), 60_000, 100.0, 0.8);
    let frames: Vec<_> = poses(&base).into_iter().map(|(_, m)| m).collect();
    let one = degradations(1, &base, &frames);
    assert_eq!(one, degradations(2, &base, &frames));
    assert_eq!(one, degradations(3, &base, &frames));
    // The scramble degrades the tree a lot; rescaling the whole mesh changes nothing.
    let [wave, scrambled, ..] = one[..] else {
        unreachable!()
    };
    let (wave, scrambled) = (f64::from_bits(wave), f64::from_bits(scrambled));
    assert!(scrambled > 2.0 * wave, "{wave} {scrambled}");
}

#[test]
fn refitting_to_the_pose_built_over_measures_no_degradation() {
    let base = triangle_soup(&mut Rng(2), 5000, 10.0, 0.3);
    for builder in BuilderKind::ALL {
        let mut bvh = DeformingMeshBvh::new(&base, &BuildConfig::new(builder)).unwrap();
        // The built cost and the refit's sum the triangles' areas in different orders.
        let update = bvh.update(&base, UpdatePolicy::Refit).unwrap();
        assert!((update.degradation - 1.0).abs() < 1e-9, "{update:?}");
    }
}

#[test]
fn real_mesh_refit_against_brute_force() {
    let Some(base) = load_shared("bunny") else {
        return;
    };
    let mut rng = Rng(17);
    let mut bvh =
        MeshBvh::with_layout(&base, &BuildConfig::new(BuilderKind::Lbvh), Layout::Bvh8).unwrap();
    let mut eager = bvh.bvh().clone();
    for (name, mesh) in poses(&base).into_iter().take(3) {
        bvh.refit(&mesh).unwrap();
        eager.refit(&mesh.triangle_bounds()).unwrap();
        assert_refitted(&bvh, &eager, &mesh, &mut rng, 150, name);
    }
}
