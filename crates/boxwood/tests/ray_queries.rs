//! Ray queries against a brute-force oracle: random soups, closed meshes, edge rays, limits.

mod common;

use boxwood::{BuildConfig, BuilderKind, MeshBvh, Ray, TriangleMesh, Vec3};
use common::{brute_closest, sphere, triangle_soup, Rng};

fn configs() -> Vec<BuildConfig> {
    vec![
        BuildConfig::new(BuilderKind::Median),
        BuildConfig::default(),
        BuildConfig {
            max_leaf_size: 1,
            ..Default::default()
        },
        BuildConfig {
            bins: 2,
            ..Default::default()
        },
        BuildConfig::new(BuilderKind::Lbvh),
        BuildConfig {
            max_leaf_size: 1,
            ..BuildConfig::new(BuilderKind::Lbvh)
        },
    ]
}

/// Checks closest hit and occlusion of every ray against brute force.
fn check_against_brute_force(mesh: &TriangleMesh, rays: &[Ray]) {
    for config in configs() {
        let bvh = MeshBvh::new(mesh, &config).unwrap();
        bvh.bvh()
            .validate_with_boxes(&mesh.triangle_bounds())
            .unwrap_or_else(|p| panic!("{config:?}: {p:?}"));
        for (i, ray) in rays.iter().enumerate() {
            let expected = brute_closest(mesh, ray);
            let got = bvh.intersect(ray);
            match (expected, got) {
                (None, None) => {}
                (Some((t, _)), Some(h)) => {
                    // Same triangle test, so the same closest distance exactly; ties may pick either.
                    assert_eq!(h.t, t, "ray {i} {ray:?} with {config:?}");
                    let tri = mesh.triangle(h.prim as usize);
                    let p = ray.at(h.t);
                    let q = tri[0] * (1.0 - h.u - h.v) + tri[1] * h.u + tri[2] * h.v;
                    assert!(
                        (p - q).length() <= 1e-3 * (1.0 + p.length()),
                        "ray {i}: {p} vs {q}"
                    );
                }
                (e, g) => panic!("ray {i} {ray:?} with {config:?}: expected {e:?}, got {g:?}"),
            }
            assert_eq!(
                bvh.occluded(ray),
                expected.is_some(),
                "occlusion of ray {i}"
            );
        }
    }
}

#[test]
fn random_soups_match_brute_force() {
    let mut rng = Rng(1);
    for &(n, size) in &[
        (1usize, 0.5f32),
        (2, 0.5),
        (10, 0.3),
        (100, 0.1),
        (1000, 0.05),
        (3000, 0.2),
    ] {
        let mesh = triangle_soup(&mut rng, n, 1.0, size);
        let rays: Vec<Ray> = (0..300)
            .map(|_| Ray::new(rng.vec3(-0.5, 1.5), rng.direction()))
            .collect();
        check_against_brute_force(&mesh, &rays);
    }
}

#[test]
fn t_limits_match_brute_force() {
    let mut rng = Rng(2);
    let mesh = triangle_soup(&mut rng, 500, 1.0, 0.1);
    let rays: Vec<Ray> = (0..500)
        .map(|_| {
            let a = rng.range(0.0, 1.0);
            let b = a + rng.range(0.0, 1.0);
            Ray::with_range(rng.vec3(0.0, 1.0), rng.direction(), a, b)
        })
        .collect();
    check_against_brute_force(&mesh, &rays);
}

#[test]
fn axis_parallel_rays_and_rays_from_inside_boxes() {
    let mut rng = Rng(3);
    let mesh = triangle_soup(&mut rng, 800, 1.0, 0.1);
    let mut rays = Vec::new();
    for _ in 0..100 {
        let o = rng.vec3(0.0, 1.0);
        for axis in 0..3 {
            for sign in [1.0f32, -1.0] {
                let mut d = Vec3::ZERO;
                d[axis] = sign;
                rays.push(Ray::new(o, d));
                // The same with negative zeros in the other components.
                let mut dn = Vec3::splat(-0.0);
                dn[axis] = sign;
                rays.push(Ray::new(o, dn));
            }
        }
    }
    check_against_brute_force(&mesh, &rays);
}

#[test]
fn huge_and_tiny_coordinates() {
    for scale in [1e-18f32, 1e-6, 1e6, 1e18] {
        let mut rng = Rng(4);
        let unit = triangle_soup(&mut rng, 400, 1.0, 0.1);
        let (positions, indices) = unit.into_parts();
        let mesh =
            TriangleMesh::new(positions.iter().map(|p| *p * scale).collect(), indices).unwrap();
        let rays: Vec<Ray> = (0..300)
            .map(|_| Ray::new(rng.vec3(-0.5, 1.5) * scale, rng.direction()))
            .collect();
        check_against_brute_force(&mesh, &rays);
    }
}

#[test]
fn closed_sphere_never_leaks_through_edges_or_vertices() {
    let mesh = sphere(4);
    for config in configs() {
        let bvh = MeshBvh::new(&mesh, &config).unwrap();
        // From the centre towards every vertex and every edge midpoint: exactly through shared features.
        let mut targets: Vec<Vec3> = mesh.positions().to_vec();
        for tri in mesh.indices() {
            for k in 0..3 {
                let (a, b) = (tri[k] as usize, tri[(k + 1) % 3] as usize);
                targets.push((mesh.positions()[a] + mesh.positions()[b]) * 0.5);
            }
        }
        for origin in [Vec3::ZERO, Vec3::new(0.1, -0.2, 0.05)] {
            for &t in &targets {
                let ray = Ray::new(origin, (t - origin).normalize());
                assert!(
                    bvh.intersect(&ray).is_some(),
                    "leak towards {t} from {origin}"
                );
                assert!(bvh.occluded(&ray));
            }
        }
        // From outside through vertices and edge midpoints: the hit is the near side.
        for &t in &targets {
            let origin = t * 3.0;
            let ray = Ray::new(origin, (t - origin).normalize());
            let hit = bvh.intersect(&ray).unwrap_or_else(|| panic!("leak at {t}"));
            assert!(
                (hit.t - 2.0 * t.length()).abs() < 1e-4,
                "hit the far side at {t}: {}",
                hit.t
            );
        }
    }
}

#[test]
fn rays_starting_on_a_triangle_skip_it_at_t_min_zero() {
    let mesh = TriangleMesh::new(
        vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        ],
        vec![[0, 1, 2], [3, 4, 5]],
    )
    .unwrap();
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    let hit = bvh
        .intersect(&Ray::new(Vec3::new(0.2, 0.2, 0.0), Vec3::Z))
        .unwrap();
    assert_eq!((hit.prim, hit.t), (1, 1.0));
}

#[test]
fn invalid_rays_miss_without_panicking() {
    let mesh = sphere(1);
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    let bad = [
        Ray::new(Vec3::ZERO, Vec3::ZERO),
        Ray::new(Vec3::ZERO, Vec3::new(f32::NAN, 1.0, 0.0)),
        Ray::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::X),
        Ray::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 0.0, 0.0)),
        Ray::with_range(Vec3::ZERO, Vec3::X, f32::NAN, 1.0),
    ];
    for r in &bad {
        assert_eq!(bvh.intersect(r), None);
        assert!(!bvh.occluded(r));
    }
    // An unnormalised direction is fine: t is then in units of its length.
    let hit = bvh.intersect(&Ray::new(Vec3::ZERO, Vec3::X * 4.0)).unwrap();
    assert!((hit.t - 0.25).abs() < 1e-6);
}

#[test]
fn empty_mesh_and_single_triangle() {
    let empty = TriangleMesh::new(vec![], vec![]).unwrap();
    let bvh = MeshBvh::new(&empty, &BuildConfig::default()).unwrap();
    assert!(bvh.bvh().is_empty());
    assert_eq!(bvh.intersect(&Ray::new(Vec3::ZERO, Vec3::X)), None);
    assert!(!bvh.occluded(&Ray::new(Vec3::ZERO, Vec3::X)));

    let one = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    let bvh = MeshBvh::new(&one, &BuildConfig::default()).unwrap();
    assert_eq!(bvh.bvh().nodes().len(), 1);
    let hit = bvh
        .intersect(&Ray::new(Vec3::new(0.25, 0.5, 2.0), -Vec3::Z))
        .unwrap();
    assert_eq!((hit.t, hit.u, hit.v, hit.prim), (2.0, 0.25, 0.5, 0));
}

#[test]
fn degenerate_triangles_are_kept_but_never_hit() {
    // A flat quad made of two real triangles and degenerate ones lying exactly on its diagonal.
    let p = vec![
        Vec3::ZERO,
        Vec3::X,
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::Y,
        Vec3::splat(0.5).with_z(0.0),
    ];
    let mesh = TriangleMesh::new(p, vec![[0, 2, 4], [0, 1, 2], [0, 2, 3], [1, 1, 1]]).unwrap();
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    assert_eq!(bvh.triangle_count(), 4);
    for i in 0..=20 {
        let s = i as f32 / 20.0;
        let ray = Ray::new(Vec3::new(s, s, -1.0), Vec3::Z);
        if let Some(h) = bvh.intersect(&ray) {
            assert!(
                h.prim == 1 || h.prim == 2,
                "hit degenerate triangle {}",
                h.prim
            );
        }
    }
}

#[test]
fn batch_queries_equal_single_queries() {
    let mut rng = Rng(5);
    let mesh = triangle_soup(&mut rng, 5000, 1.0, 0.05);
    let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    let rays: Vec<Ray> = (0..10_000)
        .map(|_| Ray::new(rng.vec3(0.0, 1.0), rng.direction()))
        .collect();
    let mut hits = vec![None; rays.len()];
    let mut occluded = vec![false; rays.len()];
    bvh.intersect_batch(&rays, &mut hits);
    bvh.occluded_batch(&rays, &mut occluded);
    for (i, r) in rays.iter().enumerate() {
        assert_eq!(hits[i], bvh.intersect(r));
        assert_eq!(occluded[i], hits[i].is_some());
    }
}

#[test]
fn a_tree_over_another_mesh_is_an_error() {
    let mut rng = Rng(6);
    let small = triangle_soup(&mut rng, 10, 1.0, 0.1);
    let large = triangle_soup(&mut rng, 20, 1.0, 0.1);
    let bvh = boxwood::Bvh::build(&small.triangle_bounds(), &BuildConfig::default()).unwrap();
    let e = MeshBvh::from_bvh(&large, bvh).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the BVH covers 10 primitives but the mesh has 20 triangles"
    );
}
