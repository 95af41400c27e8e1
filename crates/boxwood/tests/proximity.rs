//! Overlap, closest-point and nearest-triangle queries against brute force: random soups (proptest and
//! seeded), real meshes (skipped with a message where the shared data is absent), and edge cases.

mod common;

use boxwood::geometry::{closest_point_on_triangle, is_degenerate, Sphere};
use boxwood::wide::SimdPath;
use boxwood::{
    Aabb, BuildConfig, BuilderKind, Bvh, ClosestPoint, Layout, MeshBvh, TriangleMesh, Vec3,
};
use common::{load_shared, sphere, triangle_soup, Rng};
use proptest::prelude::*;

/// The smallest distance to a non-degenerate triangle, by testing them all, in f64 from the
/// per-triangle closest points.
fn brute_distance(mesh: &TriangleMesh, p: Vec3) -> Option<f64> {
    (0..mesh.triangle_count())
        .filter(|&i| !is_degenerate(mesh.triangle(i)))
        .map(|i| {
            let c = closest_point_on_triangle(p, &mesh.triangle(i));
            (p.as_dvec3() - c.point.as_dvec3()).length()
        })
        .min_by(f64::total_cmp)
}

fn brute_distance_of(mesh: &TriangleMesh, p: Vec3, i: usize) -> f64 {
    let c = closest_point_on_triangle(p, &mesh.triangle(i));
    (p.as_dvec3() - c.point.as_dvec3()).length()
}

/// Checks the closest point of `bvh` at `p` against brute force: the same distance (up to rounding),
/// a point on the reported triangle whose barycentrics reproduce it, and a non-degenerate triangle.
fn check_closest(mesh: &TriangleMesh, bvh: &MeshBvh, p: Vec3, what: &str) {
    check_found(mesh, bvh.closest_point(p), p, what);
}

/// [`check_closest`] of a result found by any query.
fn check_found(mesh: &TriangleMesh, got: Option<ClosestPoint>, p: Vec3, what: &str) {
    let expected = brute_distance(mesh, p);
    match (got, expected) {
        (None, None) => {}
        (Some(c), Some(d)) => {
            let tol = 1e-5 * (1.0 + d + p.abs().max_element() as f64);
            assert!(
                (c.distance as f64 - d).abs() <= tol,
                "{what}: distance {} vs brute {d} at {p:?}",
                c.distance
            );
            let tri = mesh.triangle(c.prim as usize);
            assert!(!is_degenerate(tri), "{what}: degenerate triangle reported");
            // Any of several equally near triangles is right: the reported one is at that distance.
            assert!(
                (brute_distance_of(mesh, p, c.prim as usize) - d).abs() <= tol,
                "{what}"
            );
            let q = tri[0] * (1.0 - c.u - c.v) + tri[1] * c.u + tri[2] * c.v;
            assert!(
                (q - c.point).length() as f64 <= tol * 10.0,
                "{what}: barycentrics"
            );
            assert!(
                ((p - c.point).length() - c.distance).abs() as f64 <= tol,
                "{what}"
            );
        }
        (g, e) => panic!("{what}: {g:?} vs brute {e:?} at {p:?}"),
    }
}

fn soup_points(rng: &mut Rng, n: usize, lo: f32, hi: f32) -> Vec<Vec3> {
    (0..n).map(|_| rng.vec3(lo, hi)).collect()
}

#[test]
fn closest_point_matches_brute_force_on_soups_for_every_builder() {
    let mut rng = Rng(1);
    for (n, size) in [(1, 1.0), (2, 1.0), (40, 2.0), (700, 0.8)] {
        let mesh = triangle_soup(&mut rng, n, 10.0, size);
        for builder in BuilderKind::ALL {
            let bvh = MeshBvh::new(&mesh, &BuildConfig::new(builder)).unwrap();
            for p in soup_points(&mut rng, 150, -5.0, 15.0) {
                check_closest(&mesh, &bvh, p, &format!("{builder} n={n}"));
            }
        }
    }
}

#[test]
fn closest_point_with_a_limit_finds_only_what_is_within_it() {
    let mut rng = Rng(2);
    let mesh = triangle_soup(&mut rng, 300, 10.0, 0.5);
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    for p in soup_points(&mut rng, 300, -2.0, 12.0) {
        let d = brute_distance(&mesh, p).unwrap() as f32;
        for limit in [0.0, d * 0.5, d * 0.999, d * 1.001, d * 2.0] {
            let got = bvh.closest_point_within(p, limit);
            if limit >= d * 1.001 {
                let c = got.expect("a point within the limit");
                assert!((c.distance - d).abs() <= 1e-5 * (1.0 + d));
            } else if limit <= d * 0.999 {
                assert!(got.is_none(), "{got:?} beyond limit {limit} (d = {d})");
            }
        }
        assert!(bvh.closest_point_within(p, -1.0).is_none());
        assert!(bvh.closest_point_within(p, f32::NAN).is_none());
    }
}

#[test]
fn batch_closest_points_equal_single_queries_for_any_thread_count() {
    let mut rng = Rng(3);
    let mesh = triangle_soup(&mut rng, 2000, 10.0, 0.6);
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    let mut points = soup_points(&mut rng, 5000, -1.0, 11.0);
    points.extend([Vec3::NAN, Vec3::INFINITY, Vec3::new(1.0, f32::NAN, 0.0)]);
    let single: Vec<_> = points.iter().map(|&p| bvh.closest_point(p)).collect();
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        assert_eq!(pool.install(|| bvh.closest_points(&points)), single);
        // Within a radius too: some points find nothing, and their neighbours' bounds must not leak.
        let within: Vec<_> = points
            .iter()
            .map(|&p| bvh.closest_point_within(p, 0.3))
            .collect();
        assert!(within.iter().any(Option::is_none) && within.iter().any(Option::is_some));
        assert_eq!(
            pool.install(|| bvh.closest_points_within(&points, 0.3)),
            within
        );
    }
    assert!(single[5000..].iter().all(Option::is_none));
}

#[test]
fn nearest_triangles_match_brute_force() {
    let mut rng = Rng(4);
    let mesh = triangle_soup(&mut rng, 500, 10.0, 0.7);
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    let good = (0..500)
        .filter(|&i| !is_degenerate(mesh.triangle(i)))
        .count();
    for p in soup_points(&mut rng, 100, -2.0, 12.0) {
        let mut all: Vec<f64> = (0..500)
            .filter(|&i| !is_degenerate(mesh.triangle(i)))
            .map(|i| brute_distance_of(&mesh, p, i))
            .collect();
        all.sort_by(f64::total_cmp);
        for k in [0, 1, 5, 37, good, good + 10] {
            let near = bvh.nearest_triangles(p, k);
            assert_eq!(near.len(), k.min(good));
            for (j, &(d, prim)) in near.iter().enumerate() {
                let tol = 1e-5 * (1.0 + all[j]);
                assert!(
                    (d as f64 - all[j]).abs() <= tol,
                    "k={k} rank {j}: {d} vs {}",
                    all[j]
                );
                assert!((brute_distance_of(&mesh, p, prim as usize) - d as f64).abs() <= tol);
            }
            let mut ids: Vec<u32> = near.iter().map(|n| n.1).collect();
            ids.dedup();
            assert_eq!(ids.len(), near.len(), "a triangle twice");
        }
    }
    assert!(bvh.nearest_triangles(Vec3::NAN, 3).is_empty());
}

#[test]
fn overlap_queries_match_brute_force_for_boxes_and_spheres() {
    let mut rng = Rng(5);
    let mut boxes: Vec<Aabb> = (0..1500)
        .map(|_| {
            let c = rng.vec3(0.0, 20.0);
            Aabb::new(c, c + rng.vec3(0.0, 1.0))
        })
        .collect();
    // Points and flat boxes.
    boxes.extend((0..100).map(|i| Aabb::from_point(Vec3::splat(i as f32 * 0.2))));
    boxes.extend((0..100).map(|i| {
        Aabb::new(
            Vec3::new(i as f32 * 0.2, 3.0, 0.0),
            Vec3::new(i as f32 * 0.2 + 1.0, 3.0, 2.0),
        )
    }));
    for builder in BuilderKind::ALL {
        let bvh = Bvh::build(&boxes, &BuildConfig::new(builder)).unwrap();
        for _ in 0..200 {
            let c = rng.vec3(-2.0, 22.0);
            let query = Aabb::new(c, c + rng.vec3(0.0, 4.0));
            let expected: Vec<u32> = (0..boxes.len() as u32)
                .filter(|&i| boxes[i as usize].overlaps(&query))
                .collect();
            assert_eq!(bvh.overlapping_boxes(&query, &boxes), expected);
            let ball = Sphere::new(c, rng.range(0.0, 3.0));
            let expected: Vec<u32> = (0..boxes.len() as u32)
                .filter(|&i| ball.overlaps_aabb(&boxes[i as usize]))
                .collect();
            assert_eq!(bvh.overlapping_boxes(&ball, &boxes), expected);
        }
        assert!(bvh.overlapping_boxes(&Aabb::EMPTY, &boxes).is_empty());
        assert!(bvh
            .overlapping_boxes(&Sphere::new(Vec3::NAN, 1.0), &boxes)
            .is_empty());
        assert!(bvh
            .overlapping_boxes(&Sphere::new(Vec3::ONE, -1.0), &boxes)
            .is_empty());
    }
}

#[test]
fn overlap_callback_stops_at_the_first_break() {
    let boxes: Vec<Aabb> = (0..500)
        .map(|i| Aabb::from_point(Vec3::splat(i as f32)))
        .collect();
    let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
    let mut visits = 0;
    let flow = bvh.for_each_overlap(&Aabb::new(Vec3::ZERO, Vec3::splat(500.0)), |_, _| {
        visits += 1;
        std::ops::ControlFlow::Break(())
    });
    assert!(flow.is_break());
    assert_eq!(visits, 1);
}

#[test]
fn triangles_in_sphere_match_brute_force() {
    let mut rng = Rng(6);
    let mesh = triangle_soup(&mut rng, 800, 10.0, 0.7);
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    for p in soup_points(&mut rng, 200, -1.0, 11.0) {
        let ball = Sphere::new(p, rng.range(0.0, 2.0));
        let got = bvh.triangles_in_sphere(&ball);
        // Brute force in f64 with a margin: triangles within rounding of the surface may go either way.
        let margin = 1e-4;
        for i in 0..800u32 {
            let tri = mesh.triangle(i as usize);
            if is_degenerate(tri) {
                assert!(!got.contains(&i));
                continue;
            }
            let d = brute_distance_of(&mesh, p, i as usize);
            if d < ball.radius as f64 - margin {
                assert!(got.contains(&i), "missing {i} at {d} < {}", ball.radius);
            } else if d > ball.radius as f64 + margin {
                assert!(!got.contains(&i), "extra {i} at {d} > {}", ball.radius);
            }
        }
    }
}

#[test]
fn empty_mesh_one_triangle_and_degenerate_only() {
    let empty = MeshBvh::new(
        &TriangleMesh::new(vec![], vec![]).unwrap(),
        &BuildConfig::default(),
    )
    .unwrap();
    assert!(empty.closest_point(Vec3::ZERO).is_none());
    assert!(empty.nearest_triangles(Vec3::ZERO, 4).is_empty());
    assert!(empty
        .triangles_in_sphere(&Sphere::new(Vec3::ZERO, 1e30))
        .is_empty());
    assert_eq!(empty.closest_points(&[Vec3::ZERO]), [None]);

    let one = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    let bvh = MeshBvh::new(&one, &BuildConfig::default()).unwrap();
    let c = bvh.closest_point(Vec3::new(2.0, 2.0, 0.0)).unwrap();
    assert!((c.point - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-6);

    let flat = TriangleMesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0)],
        vec![[0, 1, 2], [0, 0, 1]],
    )
    .unwrap();
    let bvh = MeshBvh::new(&flat, &BuildConfig::default()).unwrap();
    assert!(
        bvh.closest_point(Vec3::ONE).is_none(),
        "degenerate triangles are never returned"
    );
    assert!(bvh.nearest_triangles(Vec3::ONE, 2).is_empty());
}

/// Squared distances must stay representable: scales from about 1e-18 to 1e18 work (see
/// `MeshBvh::closest_point`); far-away meshes lose only what their coordinates' precision loses.
#[test]
fn huge_and_tiny_coordinates() {
    for scale in [1e-15f32, 1e15] {
        let mut rng = Rng(7);
        let soup = triangle_soup(&mut rng, 200, 10.0, 1.0);
        let (positions, indices) = soup.into_parts();
        let mesh =
            TriangleMesh::new(positions.iter().map(|&p| p * scale).collect(), indices).unwrap();
        let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
        let points: Vec<Vec3> = soup_points(&mut rng, 50, -2.0, 12.0)
            .into_iter()
            .map(|p| p * scale)
            .collect();
        for (&p, batch) in points.iter().zip(bvh.closest_points(&points)) {
            let expected = brute_distance(&mesh, p).unwrap();
            for got in [bvh.closest_point(p), batch] {
                let got = got.unwrap().distance as f64;
                assert!(
                    (got - expected).abs() <= 1e-5 * expected.max(scale as f64 * 1e-3),
                    "scale {scale}: {got} vs {expected} at {p:?}"
                );
            }
        }
    }
    let mut rng = Rng(17);
    let soup = triangle_soup(&mut rng, 200, 10.0, 1.0);
    let (positions, indices) = soup.into_parts();
    let far = Vec3::new(1e6, -3e6, 2e6);
    let mesh = TriangleMesh::new(positions.iter().map(|&p| p + far).collect(), indices).unwrap();
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    let points: Vec<Vec3> = soup_points(&mut rng, 50, -2.0, 12.0)
        .into_iter()
        .map(|p| p + far)
        .collect();
    for (&p, batch) in points.iter().zip(bvh.closest_points(&points)) {
        let expected = brute_distance(&mesh, p).unwrap();
        for got in [bvh.closest_point(p), batch] {
            let got = got.unwrap().distance as f64;
            // Coordinates near 3e6 are exact to 0.25; the distance can be no better.
            assert!((got - expected).abs() <= 1.0, "{got} vs {expected}");
        }
    }
}

#[test]
fn real_meshes_match_brute_force() {
    for name in ["spot", "bunny", "dragon_res4"] {
        let Some(mesh) = load_shared(name) else {
            continue;
        };
        let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
        let b = mesh.bounds();
        let diagonal = (b.max - b.min).length();
        let mut rng = Rng(8);
        // Points near vertices (on the surface, and off it) and anywhere around the mesh.
        let points: Vec<Vec3> = (0..120)
            .map(|i| {
                if i % 2 == 0 {
                    mesh.positions()[rng.next_u64() as usize % mesh.vertex_count()]
                        + rng.vec3(-0.02, 0.02) * diagonal
                } else {
                    b.min + (b.max - b.min) * rng.vec3(-0.2, 1.2)
                }
            })
            .collect();
        // The batch bounds each search by its Morton neighbour's answer: the same answers.
        for (&p, batch) in points.iter().zip(bvh.closest_points(&points)) {
            check_closest(&mesh, &bvh, p, name);
            check_found(&mesh, batch, p, name);
        }
    }
}

#[test]
fn closest_points_on_a_sphere_lie_on_it() {
    let mesh = sphere(4);
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    let mut rng = Rng(9);
    for _ in 0..500 {
        let dir = rng.direction();
        let c = bvh.closest_point(dir * rng.range(0.0, 3.0)).unwrap();
        assert!((c.point.length() - 1.0).abs() < 0.01);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn closest_point_on_random_soups(seed in any::<u64>(), n in 1usize..200, px in -3.0f32..13.0, py in -3.0f32..13.0, pz in -3.0f32..13.0) {
        let mut rng = Rng(seed);
        let mesh = triangle_soup(&mut rng, n, 10.0, 1.5);
        let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
        check_closest(&mesh, &bvh, Vec3::new(px, py, pz), "proptest");
    }
}

/// The closest-point search runs on its own tree with SIMD distances: every SIMD path gives the same
/// results bit for bit, and every layout (the `Bvh2` one on the detected path) the brute-force answer.
#[test]
fn closest_point_is_the_same_on_every_simd_path_and_layout() {
    let mut rng = Rng(21);
    let mut meshes = vec![
        ("soup", triangle_soup(&mut rng, 600, 10.0, 1.2)),
        ("sphere", sphere(3)),
    ];
    if let Some(bunny) = load_shared("bunny") {
        meshes.push(("bunny", bunny));
    }
    for (name, mesh) in &meshes {
        let b = mesh.bounds();
        let points: Vec<Vec3> = (0..300)
            .map(|_| b.min + (b.max - b.min) * rng.vec3(-0.3, 1.3))
            .collect();
        for layout in Layout::ALL {
            let mut bvh = MeshBvh::with_layout(mesh, &BuildConfig::default(), layout).unwrap();
            let reference = bvh.closest_points(&points);
            for (&p, &got) in points.iter().zip(&reference) {
                check_found(mesh, got, p, &format!("{name} {layout:?}"));
            }
            if bvh.simd().is_some() {
                for path in SimdPath::available() {
                    bvh.set_simd(path).unwrap();
                    assert_eq!(bvh.closest_points(&points), reference, "{name} {path}");
                    let within: Vec<_> = points
                        .iter()
                        .map(|&p| bvh.closest_point_within(p, 0.05))
                        .collect();
                    for ((&p, w), r) in points.iter().zip(within).zip(&reference) {
                        let expected = r.filter(|r| r.distance <= 0.05);
                        assert_eq!(w, expected, "{name} {path} within 0.05 at {p:?}");
                    }
                }
            }
        }
    }
}

/// Thin triangles (aspect ratios up to 1e5), and points on faces, edges and corners.
#[test]
fn closest_point_on_thin_triangles_and_on_the_surface() {
    let mut rng = Rng(22);
    let mut positions = Vec::new();
    for i in 0..300 {
        let a = rng.vec3(0.0, 10.0);
        let long = rng.direction() * rng.range(0.5, 2.0);
        let thin = long.any_orthonormal_vector() * long.length() * 10f32.powi(-(i % 6));
        positions.extend([a, a + long, a + long * rng.range(0.2, 0.8) + thin]);
    }
    let indices = (0..300).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = TriangleMesh::new(positions, indices).unwrap();
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    for i in 0..mesh.triangle_count() {
        let [a, b, c] = mesh.triangle(i);
        let (u, v) = (rng.f32() * 0.5, rng.f32() * 0.5);
        let on_face = a + (b - a) * u + (c - a) * v;
        for p in [on_face, (a + b) * 0.5, c, on_face + rng.vec3(-0.01, 0.01)] {
            check_closest(&mesh, &bvh, p, &format!("thin triangle {i}"));
        }
    }
    for p in soup_points(&mut rng, 300, -1.0, 11.0) {
        check_closest(&mesh, &bvh, p, "thin triangles");
    }
}

/// The search tree is built on first use; a refit drops it, and the next query sees the new shape.
#[test]
fn closest_point_follows_a_refit() {
    let mut rng = Rng(23);
    let mesh = triangle_soup(&mut rng, 400, 10.0, 1.0);
    let mut bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    assert_eq!(bvh.closest_point_tree_bytes(), 0);
    let points = soup_points(&mut rng, 100, -1.0, 11.0);
    for &p in &points {
        check_closest(&mesh, &bvh, p, "before the refit");
    }
    assert!(bvh.closest_point_tree_bytes() > 0);
    let (positions, indices) = mesh.into_parts();
    let moved: Vec<Vec3> = positions
        .iter()
        .map(|&p| p * 0.8 + Vec3::new(1.0, -2.0, 0.5) + rng.vec3(-0.3, 0.3))
        .collect();
    let moved = TriangleMesh::new(moved, indices).unwrap();
    bvh.refit(&moved).unwrap();
    assert_eq!(
        bvh.closest_point_tree_bytes(),
        0,
        "the refit drops the tree"
    );
    for &p in &points {
        check_closest(&moved, &bvh, p, "after the refit");
    }
    assert!(bvh.closest_point_tree_bytes() > 0);
}
