//! Two-level scenes against the same geometry flattened into world space, traced by brute force:
//! translations, rotations, non-uniform scales, mirrorings, masks, and the ids every hit reports.

mod common;

use boxwood::glam::{Affine3A, Mat3, Quat};
use boxwood::scene::{Instance, InstanceId, Scene, SceneHit};
use boxwood::{BuildConfig, Ray, TriangleMesh, Vec3};
use common::{brute_closest, sphere, triangle_soup, Rng};

/// A world-space copy of instanced meshes, and for each of its triangles the instance and triangle
/// it came from.
pub struct Flat {
    pub mesh: TriangleMesh,
    pub origin: Vec<(InstanceId, u32)>,
}

pub fn flatten(parts: &[(InstanceId, &TriangleMesh, Affine3A)]) -> Flat {
    let (mut positions, mut indices, mut origin) = (Vec::new(), Vec::new(), Vec::new());
    for (id, mesh, m) in parts {
        let base = positions.len() as u32;
        positions.extend(mesh.positions().iter().map(|&p| m.transform_point3(p)));
        indices.extend(mesh.indices().iter().map(|t| t.map(|k| k + base)));
        origin.extend((0..mesh.triangle_count() as u32).map(|prim| (*id, prim)));
    }
    Flat {
        mesh: TriangleMesh::new(positions, indices).unwrap(),
        origin,
    }
}

/// The transforms every comparison runs under.
pub fn transforms() -> Vec<(&'static str, Affine3A)> {
    let rot = Quat::from_axis_angle(Vec3::new(1.0, 2.0, -0.5).normalize(), 0.9);
    vec![
        ("identity", Affine3A::IDENTITY),
        (
            "translation",
            Affine3A::from_translation(Vec3::new(12.0, -3.0, 5.0)),
        ),
        (
            "rotation",
            Affine3A::from_rotation_translation(rot, Vec3::new(0.0, 11.0, 0.0)),
        ),
        (
            "non-uniform scale",
            Affine3A::from_scale_rotation_translation(
                Vec3::new(2.5, 0.3, 1.2),
                rot,
                Vec3::new(-9.0, 0.0, 4.0),
            ),
        ),
        (
            "mirror",
            Affine3A::from_translation(Vec3::new(0.0, 0.0, -12.0))
                * Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0)),
        ),
        (
            "mirror and scale",
            Affine3A::from_scale_rotation_translation(
                Vec3::new(0.7, -1.8, 0.9),
                rot,
                Vec3::new(6.0, -10.0, -6.0),
            ),
        ),
        (
            "shear",
            Affine3A::from_mat3_translation(
                Mat3::from_cols(
                    Vec3::new(1.0, 0.4, 0.0),
                    Vec3::new(0.0, 1.0, 0.0),
                    Vec3::new(0.5, 0.0, 1.5),
                ),
                Vec3::new(-14.0, 8.0, 9.0),
            ),
        ),
    ]
}

/// Whether barycentrics lie within `eps` of an edge, where the two structures' rounding may disagree.
fn near_edge(u: f32, v: f32) -> bool {
    let eps = 1e-3;
    u < eps || v < eps || 1.0 - u - v < eps
}

/// Compares the scene's hits with brute force on the flattened copy; returns how many rays disagreed
/// at an edge (tolerated: the scene's triangle test runs on object-space coordinates, which round
/// differently). Everything else must match: hit or miss, instance, triangle, `t`, normal.
pub fn compare(scene: &Scene, flat: &Flat, rays: &[Ray], mask: u32) -> usize {
    let mut edge_cases = 0;
    for (i, ray) in rays.iter().enumerate() {
        let got = scene.intersect_masked(ray, mask);
        let expected = brute_closest(&flat.mesh, ray);
        let agrees = match (got, expected) {
            (None, None) => true,
            (Some(h), Some((t, prim))) => {
                let tol = 1e-4 * t.abs().max(1.0);
                let same = (h.instance, h.prim) == flat.origin[prim as usize];
                if same {
                    let tri = flat.mesh.triangle(prim as usize);
                    let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
                    assert!(
                        (h.normal - n).length() < 1e-3,
                        "ray {i}: normal {} vs {n}",
                        h.normal
                    );
                }
                (h.t - t).abs() <= tol && (same || (h.t - t).abs() <= 1e-5 * t.abs().max(1.0))
            }
            _ => false,
        };
        if !agrees {
            let edge = got.is_some_and(|h| near_edge(h.u, h.v))
                || expected.is_some_and(|(t, prim)| {
                    let tri = flat.mesh.triangle(prim as usize);
                    let w = boxwood::WatertightRay::new(ray);
                    boxwood::intersect_triangle(&w, &tri, ray.t_min, t * 1.0001)
                        .is_some_and(|h| near_edge(h.u, h.v))
                });
            assert!(
                edge,
                "ray {i} {ray:?}: scene {got:?}, brute force {expected:?}"
            );
            edge_cases += 1;
        }
        // Same structure, same triangle test: something is hit exactly when the closest hit exists.
        assert_eq!(scene.occluded_masked(ray, mask), got.is_some(), "ray {i}");
    }
    edge_cases
}

/// Rays from a box around `mesh` towards it: half towards random triangles' centres (so that many
/// hit), half towards random points of its box; some have a finite range.
pub fn rays(rng: &mut Rng, n: usize, mesh: &TriangleMesh) -> Vec<Ray> {
    let b = mesh.bounds();
    let (c, e) = (b.centroid(), b.extent());
    (0..n)
        .map(|i| {
            let origin = c + (rng.vec3(-0.8, 0.8) * e);
            let target = if i % 2 == 0 {
                let tri = mesh.triangle(rng.next_u64() as usize % mesh.triangle_count());
                (tri[0] + tri[1] + tri[2]) / 3.0
            } else {
                c + rng.vec3(-0.5, 0.5) * e
            };
            let t_max = if i % 5 == 0 {
                rng.range(0.3, 1.0)
            } else {
                f32::INFINITY
            };
            Ray::with_range(origin, target - origin, 0.0, t_max)
        })
        .collect()
}

/// A soup and a sphere, each under every transform.
fn two_geometries(rng: &mut Rng) -> (Scene, Flat) {
    let soup = triangle_soup(rng, 300, 6.0, 1.0);
    let ball = {
        let s = sphere(2);
        let (p, i) = s.into_parts();
        TriangleMesh::new(p.iter().map(|&p| p * 3.0 + Vec3::splat(2.0)).collect(), i).unwrap()
    };
    let mut scene = Scene::new();
    let g_soup = scene.add_mesh(&soup, &BuildConfig::default()).unwrap();
    let g_ball = scene.add_mesh(&ball, &BuildConfig::default()).unwrap();
    let mut parts = Vec::new();
    for (k, (_, m)) in transforms().into_iter().enumerate() {
        for (g, mesh, shift) in [
            (g_soup, &soup, Vec3::ZERO),
            (g_ball, &ball, Vec3::new(0.0, 0.0, 25.0)),
        ] {
            let m = Affine3A::from_translation(shift) * m;
            let id = scene
                .add_instance(Instance::new(g, m).unwrap().with_user_id(100 + k as u32))
                .unwrap();
            parts.push((id, mesh, m));
        }
    }
    scene.commit().unwrap();
    (scene, flatten(&parts))
}

#[test]
fn instanced_scene_matches_flattened_geometry() {
    let mut rng = Rng(17);
    let (scene, flat) = two_geometries(&mut rng);
    let rays = rays(&mut rng, 3000, &flat.mesh);
    let edge_cases = compare(&scene, &flat, &rays, u32::MAX);
    assert!(edge_cases <= rays.len() / 200, "{edge_cases} edge cases");
    // Enough rays hit for the comparison to mean something.
    let hits = rays.iter().filter(|r| scene.intersect(r).is_some()).count();
    assert!(hits > rays.len() / 4, "{hits} hits");
}

#[test]
fn each_transform_alone_matches_its_flattened_copy() {
    let mut rng = Rng(3);
    let mesh = triangle_soup(&mut rng, 200, 4.0, 1.5);
    for (name, m) in transforms() {
        let mut scene = Scene::new();
        let g = scene.add_mesh(&mesh, &BuildConfig::default()).unwrap();
        let id = scene
            .add_instance(Instance::new(g, m).unwrap().with_user_id(9))
            .unwrap();
        scene.commit().unwrap();
        let flat = flatten(&[(id, &mesh, m)]);
        let rays = rays(&mut rng, 1500, &flat.mesh);
        let edge_cases = compare(&scene, &flat, &rays, u32::MAX);
        assert!(edge_cases <= 8, "{name}: {edge_cases} edge cases");
        let hit: Option<SceneHit> = rays.iter().find_map(|r| scene.intersect(r));
        let hit = hit.unwrap_or_else(|| panic!("{name}: no ray hits"));
        assert_eq!(
            (hit.user_id, hit.instance, hit.geometry),
            (9, id, g),
            "{name}"
        );
    }
}

#[test]
fn ray_masks_and_instance_masks_share_a_bit() {
    let mut rng = Rng(5);
    let mesh = triangle_soup(&mut rng, 150, 5.0, 1.0);
    let mut scene = Scene::new();
    let g = scene.add_mesh(&mesh, &BuildConfig::default()).unwrap();
    let masks = [0b001, 0b010, 0b100, 0b110, 0];
    let mut placed = Vec::new();
    for (k, &mask) in masks.iter().enumerate() {
        let m = Affine3A::from_rotation_translation(
            Quat::from_rotation_y(k as f32),
            Vec3::new(k as f32 * 2.0, 0.0, 0.0),
        );
        let id = scene
            .add_instance(Instance::new(g, m).unwrap().with_mask(mask))
            .unwrap();
        placed.push((id, mask, m));
    }
    scene.commit().unwrap();
    let rays = rays(
        &mut rng,
        1000,
        &flatten(
            &placed
                .iter()
                .map(|&(id, _, m)| (id, &mesh, m))
                .collect::<Vec<_>>(),
        )
        .mesh,
    );
    for ray_mask in [0b001, 0b010, 0b100, 0b011, u32::MAX, 0] {
        let visible: Vec<_> = placed
            .iter()
            .filter(|(_, mask, _)| mask & ray_mask != 0)
            .map(|&(id, _, m)| (id, &mesh, m))
            .collect();
        if visible.is_empty() {
            assert!(rays
                .iter()
                .all(|r| scene.intersect_masked(r, ray_mask).is_none()
                    && !scene.occluded_masked(r, ray_mask)));
            continue;
        }
        let edge_cases = compare(&scene, &flatten(&visible), &rays, ray_mask);
        assert!(edge_cases <= 5, "mask {ray_mask:b}: {edge_cases}");
    }
}

#[test]
fn batches_match_single_rays() {
    let mut rng = Rng(8);
    let (scene, flat) = two_geometries(&mut rng);
    let rays = rays(&mut rng, 5000, &flat.mesh);
    let mut closest = vec![None; rays.len()];
    let mut occluded = vec![false; rays.len()];
    scene.intersect_batch(&rays, u32::MAX, &mut closest);
    scene.occluded_batch(&rays, 0b1, &mut occluded);
    for (i, r) in rays.iter().enumerate() {
        assert_eq!(closest[i], scene.intersect(r), "ray {i}");
        assert_eq!(occluded[i], scene.occluded_masked(r, 0b1), "ray {i}");
    }
}

#[test]
fn one_thousand_instances_cost_one_blas_and_a_leaf_each() {
    let mesh = sphere(3);
    let mut one = Scene::new();
    let g = one.add_mesh(&mesh, &BuildConfig::default()).unwrap();
    one.add_instance(Instance::new(g, Affine3A::IDENTITY).unwrap())
        .unwrap();
    one.commit().unwrap();
    let mut many = Scene::new();
    let g = many.add_mesh(&mesh, &BuildConfig::default()).unwrap();
    let ids: Vec<InstanceId> = (0..1000)
        .map(|i| {
            let at = Vec3::new((i % 10) as f32, (i / 10 % 10) as f32, (i / 100) as f32) * 3.0;
            many.add_instance(Instance::new(g, Affine3A::from_translation(at)).unwrap())
                .unwrap()
        })
        .collect();
    many.commit().unwrap();
    let (a, b) = (one.stats(), many.stats());
    assert_eq!(
        (b.blas_count, b.instances, b.tlas_leaves, b.tlas_nodes),
        (1, 1000, 1000, 1999)
    );
    assert_eq!(a.blas_bytes, b.blas_bytes, "the BLAS is shared, not copied");
    // The TLAS grows by a node pair and one instance record per instance, nothing per triangle.
    let per_instance = (b.tlas_bytes - a.tlas_bytes) as f64 / 999.0;
    assert!(per_instance < 200.0, "{per_instance} bytes per instance");
    // The builder keeps two 48-byte records and a 64-byte staged entry per instance from the first
    // commit on, so that the next allocates nothing.
    assert!(b.tlas_build_bytes >= (2 * 48 + 64) * 1000);
    let room = b.tlas_build_bytes;
    many.set_transform(ids[0], Affine3A::from_translation(-Vec3::ONE))
        .unwrap();
    many.commit().unwrap();
    assert_eq!(many.stats().tlas_build_bytes, room);
    assert!(
        b.bytes() * 100 < a.blas_bytes * 1000,
        "far below 1000 copies"
    );
}
