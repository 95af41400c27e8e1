//! The wide layouts against the scalar reference, the binary layout and brute force: every SIMD path
//! this CPU has must give exactly the scalar path's hits (hit or miss, t, u, v, triangle) on random
//! soups, a closed sphere, real meshes with both SPEC ray sets, and edge cases.

mod common;

use boxwood::wide::{Bvh4, Bvh8, SimdPath};
use boxwood::{BuildConfig, BuilderKind, Bvh, Layout, MeshBvh, Ray, TriangleMesh, Vec3};
use boxwood_spec::RaySet;
use common::{brute_closest, load_shared, sphere, triangle_soup, Rng};

const WIDE: [Layout; 2] = [Layout::Bvh4, Layout::Bvh8];

fn configs() -> Vec<BuildConfig> {
    vec![
        BuildConfig::default(),
        BuildConfig::new(BuilderKind::Median),
        BuildConfig::new(BuilderKind::Lbvh),
        BuildConfig {
            max_leaf_size: 1,
            ..Default::default()
        },
        BuildConfig {
            max_leaf_size: 16,
            ..Default::default()
        },
    ]
}

/// Random rays around `mesh`, with axis-parallel ones, rays aimed at vertices (shared edges), limited
/// `t` ranges and a few invalid rays mixed in.
fn rays_around(mesh: &TriangleMesh, rng: &mut Rng, n: usize) -> Vec<Ray> {
    let b = mesh.bounds();
    let point = |rng: &mut Rng| b.min + (b.max - b.min) * rng.vec3(-0.2, 1.2);
    (0..n)
        .map(|i| {
            let o = point(rng);
            match i % 7 {
                0 => Ray::new(o, [Vec3::X, -Vec3::Y, Vec3::Z][i % 3]),
                1 => {
                    let v = mesh.positions()[rng.next_u64() as usize % mesh.positions().len()];
                    Ray::new(o, v - o)
                }
                2 => Ray::with_range(o, rng.direction(), rng.range(0.0, 1.0), rng.range(1.0, 5.0)),
                3 if i % 5 == 0 => Ray::new(o, Vec3::ZERO),
                _ => Ray::new(o, rng.direction()),
            }
        })
        .collect()
}

/// Every available path of `bvh` against its scalar path, bit for bit.
fn paths_match_scalar(bvh: &mut MeshBvh, rays: &[Ray], context: &str) {
    bvh.set_simd(SimdPath::Scalar).unwrap();
    let closest: Vec<_> = rays.iter().map(|r| bvh.intersect(r)).collect();
    let any: Vec<_> = rays.iter().map(|r| bvh.occluded(r)).collect();
    for path in SimdPath::available() {
        bvh.set_simd(path).unwrap();
        for (i, ray) in rays.iter().enumerate() {
            let got = bvh.intersect(ray);
            // `Hit`'s PartialEq compares floats by value; compare bits so -0.0 and 0.0 differ too.
            let bits = |h: Option<boxwood::Hit>| {
                h.map(|h| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim))
            };
            assert_eq!(
                bits(got),
                bits(closest[i]),
                "{context} {path} ray {i} {ray:?}"
            );
            assert_eq!(
                bvh.occluded(ray),
                any[i],
                "{context} {path} occlusion of ray {i}"
            );
        }
    }
}

/// `intersect_with_normal` is `intersect` with the normal of the mesh's triangle, bit for bit: the
/// corners it reads from the tree's own copy are the mesh's.
fn normals_match_mesh(bvh: &MeshBvh, mesh: &TriangleMesh, rays: &[Ray], context: &str) {
    for (i, ray) in rays.iter().enumerate() {
        let expected = bvh.intersect(ray).map(|h| {
            let [a, b, c] = mesh.triangle(h.prim as usize);
            (h, (b - a).cross(c - a).normalize_or_zero())
        });
        assert_eq!(
            bvh.intersect_with_normal(ray),
            expected,
            "{context} ray {i} {ray:?}"
        );
    }
}

#[test]
fn random_soups_every_path_equals_scalar_and_brute_force() {
    let mut rng = Rng(7);
    for (k, n) in [1usize, 2, 5, 37, 600].into_iter().enumerate() {
        let mesh = triangle_soup(&mut rng, n, 10.0, 1.5);
        let rays = rays_around(&mesh, &mut rng, 700);
        for config in configs() {
            for layout in WIDE {
                let mut bvh = MeshBvh::with_layout(&mesh, &config, layout).unwrap();
                let context = format!("soup {k} ({n} tris) {layout} {:?}", config.builder);
                paths_match_scalar(&mut bvh, &rays, &context);
                normals_match_mesh(&bvh, &mesh, &rays, &context);
                for (i, ray) in rays.iter().enumerate() {
                    let expected = brute_closest(&mesh, ray);
                    let got = bvh.intersect(ray).map(|h| h.t);
                    // The same triangle test, so exactly the same closest distance.
                    assert_eq!(got, expected.map(|e| e.0), "{context} ray {i} {ray:?}");
                    assert_eq!(bvh.occluded(ray), expected.is_some(), "{context} ray {i}");
                }
            }
        }
    }
}

#[test]
fn closed_sphere_from_inside_never_leaks() {
    let mesh = sphere(4);
    let mut rng = Rng(3);
    for layout in WIDE {
        let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
        for path in SimdPath::available() {
            bvh.set_simd(path).unwrap();
            for v in mesh.positions() {
                let o = rng.vec3(-0.3, 0.3);
                let ray = Ray::new(o, *v - o);
                assert!(
                    bvh.intersect(&ray).is_some(),
                    "{layout} {path}: leak towards {v}"
                );
                assert!(bvh.occluded(&ray));
            }
        }
    }
}

#[test]
fn wide_trees_hold_every_triangle_once_inside_their_boxes() {
    let mut rng = Rng(11);
    let mesh = triangle_soup(&mut rng, 3000, 20.0, 1.0);
    for config in configs() {
        let bvh = Bvh::build(&mesh.triangle_bounds(), &config).unwrap();
        let bvh4 = Bvh4::from_bvh(&bvh, &mesh).unwrap();
        let bvh8 = Bvh8::from_bvh(&bvh, &mesh).unwrap();
        check_structure(bvh4.nodes(), bvh4.packets(), &mesh);
        check_structure(bvh8.nodes(), bvh8.packets(), &mesh);
        assert!(bvh8.nodes().len() < bvh4.nodes().len());
    }
}

fn check_structure<const W: usize>(
    nodes: &[boxwood::wide::WideNode<W>],
    packets: &[boxwood::wide::TriPacket<4>],
    mesh: &TriangleMesh,
) {
    let mut seen = vec![0u32; mesh.triangle_count()];
    let mut stack = vec![0usize];
    let mut visited = 0;
    while let Some(i) = stack.pop() {
        visited += 1;
        let node = &nodes[i];
        for lane in 0..W {
            if node.is_empty_lane(lane) {
                continue;
            }
            let b = node.lane_bounds(lane);
            let (child, count) = (node.child[lane] as usize, node.count[lane] as usize);
            if count == 0 {
                assert!(child > i, "children after parents");
                for l in 0..W {
                    if !nodes[child].is_empty_lane(l) {
                        assert!(b.contains_aabb(&nodes[child].lane_bounds(l)));
                    }
                }
                stack.push(child);
            } else {
                for p in &packets[child..child + count] {
                    assert!(!p.is_empty());
                    for &id in &p.prims[..p.len()] {
                        seen[id as usize] += 1;
                        let tri = boxwood::Aabb::from_points(mesh.triangle(id as usize));
                        assert!(b.contains_aabb(&tri));
                    }
                }
            }
        }
    }
    assert_eq!(visited, nodes.len(), "every node reachable once");
    assert!(seen.iter().all(|&c| c == 1), "every triangle exactly once");
}

#[test]
fn empty_and_single_triangle_meshes() {
    let empty = TriangleMesh::new(vec![], vec![]).unwrap();
    let one = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    for layout in WIDE {
        let mut e = MeshBvh::with_layout(&empty, &BuildConfig::default(), layout).unwrap();
        let mut o = MeshBvh::with_layout(&one, &BuildConfig::default(), layout).unwrap();
        for path in SimdPath::available() {
            e.set_simd(path).unwrap();
            o.set_simd(path).unwrap();
            let ray = Ray::new(Vec3::new(0.2, 0.2, -1.0), Vec3::Z);
            assert_eq!(e.intersect(&ray), None);
            assert!(!e.occluded(&ray));
            let h = o.intersect(&ray).unwrap();
            assert_eq!((h.t, h.prim), (1.0, 0));
            // The t range is open at both ends.
            assert!(!o.occluded(&Ray::with_range(ray.origin, ray.direction, 0.0, 1.0)));
            assert!(!o.occluded(&Ray::with_range(ray.origin, ray.direction, 1.0, 9.0)));
            assert!(o
                .intersect(&Ray::new(ray.origin, Vec3::new(f32::NAN, 0.0, 1.0)))
                .is_none());
        }
    }
}

#[test]
fn huge_and_tiny_coordinates() {
    for scale in [1e-20f32, 1e20] {
        let mut rng = Rng(5);
        let soup = triangle_soup(&mut rng, 200, 10.0, 1.0);
        let mesh = TriangleMesh::new(
            soup.positions().iter().map(|p| *p * scale).collect(),
            soup.indices().to_vec(),
        )
        .unwrap();
        let rays = rays_around(&mesh, &mut rng, 300);
        for layout in WIDE {
            let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
            paths_match_scalar(&mut bvh, &rays, &format!("scale {scale} {layout}"));
            for ray in &rays {
                assert_eq!(
                    bvh.intersect(ray).map(|h| h.t),
                    brute_closest(&mesh, ray).map(|e| e.0)
                );
            }
        }
    }
}

#[test]
fn refit_of_a_wide_layout_follows_the_mesh() {
    let mut rng = Rng(9);
    let mesh = triangle_soup(&mut rng, 500, 10.0, 1.0);
    let shifted = TriangleMesh::new(
        mesh.positions()
            .iter()
            .map(|p| *p + Vec3::new(3.0, -1.0, 0.5))
            .collect(),
        mesh.indices().to_vec(),
    )
    .unwrap();
    // Every vertex on its own: boxes grow and shrink, the wide boxes must follow each triangle.
    let jittered = TriangleMesh::new(
        shifted
            .positions()
            .iter()
            .map(|p| *p + rng.vec3(-0.7, 0.7))
            .collect(),
        mesh.indices().to_vec(),
    )
    .unwrap();
    for layout in WIDE {
        let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
        bvh.set_simd(SimdPath::Scalar).unwrap();
        for moved in [&shifted, &jittered] {
            bvh.refit(moved).unwrap();
            assert_eq!((bvh.layout(), bvh.simd()), (layout, Some(SimdPath::Scalar)));
            // The same as collapsing the refitted binary tree afresh, hit for hit.
            let fresh = MeshBvh::from_bvh_with_layout(moved, bvh.bvh().clone(), layout).unwrap();
            let rays = rays_around(moved, &mut rng, 400);
            for ray in &rays {
                let hit = bvh.intersect(ray);
                assert_eq!(hit.map(|h| h.t), brute_closest(moved, ray).map(|e| e.0));
                assert_eq!(hit, fresh.intersect(ray));
                assert_eq!(bvh.occluded(ray), fresh.occluded(ray));
            }
            // The canonical-tree queries read the refitted blocks too.
            let p = moved.triangle(7)[0];
            assert_eq!(bvh.closest_point(p).map(|c| c.distance), Some(0.0));
        }
    }
}

#[test]
fn unknown_or_unavailable_paths_are_errors() {
    assert!("avx1024".parse::<SimdPath>().is_err());
    assert!("bvh16".parse::<Layout>().is_err());
    let mut bvh = MeshBvh::new(&sphere(1), &BuildConfig::default()).unwrap();
    assert_eq!(bvh.layout(), Layout::Auto.resolve());
    for path in SimdPath::ALL {
        assert_eq!(bvh.set_simd(path).is_ok(), path.is_available());
    }
}

/// Real meshes with the SPEC ray sets: every path equals scalar on a sample of each set, and the wide
/// layouts agree with the binary one (up to the triangle test's distance precision, see real_meshes.rs).
#[test]
fn real_meshes_spec_rays_every_path() {
    for name in ["bunny", "crytek_sponza"] {
        let Some(mesh) = load_shared(name) else {
            continue;
        };
        let bvh = Bvh::build(&mesh.triangle_bounds(), &BuildConfig::default()).unwrap();
        let binary = MeshBvh::from_bvh_with_layout(&mesh, bvh.clone(), Layout::Bvh2).unwrap();
        for set in [RaySet::Primary, RaySet::Incoherent] {
            let rays: Vec<Ray> = boxwood_spec::generate(set, &mesh)
                .unwrap()
                .iter()
                .step_by(97)
                .map(|r| r.to_ray())
                .collect();
            normals_match_mesh(&binary, &mesh, &rays, &format!("{name} {set} bvh2"));
            for layout in WIDE {
                let mut wide = MeshBvh::from_bvh_with_layout(&mesh, bvh.clone(), layout).unwrap();
                paths_match_scalar(&mut wide, &rays, &format!("{name} {set} {layout}"));
                normals_match_mesh(&wide, &mesh, &rays, &format!("{name} {set} {layout}"));
                for (i, ray) in rays.iter().enumerate() {
                    let (a, b) = (wide.intersect(ray), binary.intersect(ray));
                    assert_eq!(a.is_some(), b.is_some(), "{name} {set} {layout} ray {i}");
                    if let (Some(a), Some(b)) = (a, b) {
                        assert!(
                            (a.t - b.t).abs() <= 2e-4 * b.t.max(1e-3),
                            "{name} {set} {layout} ray {i}: {a:?} vs {b:?}"
                        );
                    }
                    assert_eq!(
                        wide.occluded(ray),
                        b.is_some(),
                        "{name} {set} {layout} ray {i}"
                    );
                }
            }
        }
    }
}
