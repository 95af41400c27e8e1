//! Two-level scenes that change: instance motion, removal and reuse of ids, staged commits, BLAS refit
//! and rebuild; and the edges: empty scenes, empty geometries, bad transforms, custom primitives.

mod common;

use boxwood::glam::{Affine3A, Quat};
use boxwood::scene::{CustomHit, GeometryId, Instance, Scene, SceneStats, UpdatePolicy};
use boxwood::{Aabb, BuildConfig, Error, Ray, TriangleMesh, Vec3};
use common::{brute_closest, sphere, triangle_soup, Rng};

fn unit_quad() -> TriangleMesh {
    TriangleMesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
        vec![[0, 1, 2], [1, 3, 2]],
    )
    .unwrap()
}

fn down_z(x: f32, y: f32) -> Ray {
    Ray::new(Vec3::new(x, y, -100.0), Vec3::Z)
}

fn at_z(z: f32) -> Affine3A {
    Affine3A::from_translation(Vec3::new(0.0, 0.0, z))
}

#[test]
fn empty_scenes_and_empty_geometries_miss() {
    let mut scene = Scene::new();
    let ray = down_z(0.5, 0.5);
    assert_eq!(scene.intersect(&ray), None);
    assert!(!scene.commit().unwrap().tlas_rebuilt);
    assert!(!scene.occluded(&ray));
    let stats = scene.stats();
    assert_eq!(
        (
            stats.blas_count,
            stats.instances,
            stats.tlas_nodes,
            stats.tlas_bytes
        ),
        (0, 0, 0, 0)
    );
    assert!(scene.bounds().is_empty());

    let empty = scene
        .add_mesh(&TriangleMesh::default(), &BuildConfig::default())
        .unwrap();
    let quad = scene
        .add_mesh(&unit_quad(), &BuildConfig::default())
        .unwrap();
    scene
        .add_instance(Instance::new(empty, Affine3A::IDENTITY).unwrap())
        .unwrap();
    scene.commit().unwrap();
    assert_eq!(scene.intersect(&ray), None);
    assert_eq!((scene.stats().instances, scene.stats().tlas_leaves), (1, 0));

    // One instance of a real geometry beside the empty one.
    let id = scene
        .add_instance(Instance::new(quad, at_z(2.0)).unwrap())
        .unwrap();
    assert_eq!(scene.intersect(&ray), None, "not visible before the commit");
    scene.commit().unwrap();
    let hit = scene.intersect(&ray).unwrap();
    assert_eq!((hit.instance, hit.geometry, hit.t), (id, quad, 102.0));
    assert_eq!(scene.stats().tlas_leaves, 1);
    let quad_box = Aabb::new(Vec3::new(0.0, 0.0, 2.0), Vec3::new(1.0, 1.0, 2.0));
    assert!(scene.bounds().contains_aabb(&quad_box));
}

#[test]
fn moved_instances_follow_at_commit() {
    let mut scene = Scene::new();
    let quad = scene
        .add_mesh(&unit_quad(), &BuildConfig::default())
        .unwrap();
    let a = scene
        .add_instance(Instance::new(quad, at_z(5.0)).unwrap().with_user_id(1))
        .unwrap();
    let b = scene
        .add_instance(Instance::new(quad, at_z(9.0)).unwrap().with_user_id(2))
        .unwrap();
    scene.commit().unwrap();
    let ray = down_z(0.5, 0.5);
    assert_eq!(scene.intersect(&ray).map(|h| h.user_id), Some(1));

    scene.set_transform(a, at_z(20.0)).unwrap();
    assert!(scene.needs_commit());
    assert_eq!(
        scene.intersect(&ray).map(|h| h.t),
        Some(105.0),
        "the committed state until commit"
    );
    assert!(scene.commit().unwrap().tlas_rebuilt);
    let hit = scene.intersect(&ray).unwrap();
    assert_eq!((hit.user_id, hit.t), (2, 109.0));

    // Many frames of motion: each commit matches brute force on the instances where they are now.
    let mut rng = Rng(4);
    for frame in 0..20 {
        let za = rng.range(-5.0, 30.0);
        let zb = rng.range(-5.0, 30.0);
        scene.set_transform(a, at_z(za)).unwrap();
        scene
            .set_transform(
                b,
                Affine3A::from_rotation_translation(
                    Quat::from_rotation_x(0.3),
                    Vec3::new(0.0, 0.0, zb),
                ),
            )
            .unwrap();
        scene.commit().unwrap();
        let hit = scene.intersect(&ray).unwrap();
        // b is tilted about x: above (0.5, 0.5) its plane is at zb + 0.5 * tan(0.3).
        let zb_hit = zb + 0.5 * 0.3f32.tan();
        let (expected_user, expected_z) = if za < zb_hit { (1, za) } else { (2, zb_hit) };
        assert_eq!(hit.user_id, expected_user, "frame {frame}");
        assert!(
            (hit.t - (100.0 + expected_z)).abs() < 1e-3,
            "frame {frame}: {}",
            hit.t
        );
    }
}

#[test]
fn removal_masks_and_id_reuse() {
    let mut scene = Scene::new();
    let quad = scene
        .add_mesh(&unit_quad(), &BuildConfig::default())
        .unwrap();
    let near = scene
        .add_instance(Instance::new(quad, at_z(1.0)).unwrap())
        .unwrap();
    let far = scene
        .add_instance(Instance::new(quad, at_z(3.0)).unwrap())
        .unwrap();
    scene.commit().unwrap();
    let ray = down_z(0.5, 0.5);

    scene.set_mask(near, 0b10).unwrap();
    scene.commit().unwrap();
    assert_eq!(
        scene.intersect_masked(&ray, 0b01).map(|h| h.instance),
        Some(far)
    );
    assert_eq!(
        scene.intersect_masked(&ray, 0b10).map(|h| h.instance),
        Some(near)
    );
    assert_eq!(scene.intersect(&ray).map(|h| h.instance), Some(near));

    let removed = scene.remove_instance(near).unwrap();
    assert_eq!(removed.mask, 0b10);
    assert_eq!(
        scene.remove_instance(near),
        Err(Error::UnknownInstance {
            instance: near.index()
        })
    );
    assert!(scene.instance(near).is_none());
    // Until the commit, the removed id stays taken: the committed TLAS still reports it.
    let added = scene
        .add_instance(Instance::new(quad, at_z(7.0)).unwrap())
        .unwrap();
    assert_ne!(added, near);
    assert_eq!(scene.intersect(&ray).map(|h| h.instance), Some(near));
    scene.commit().unwrap();
    assert_eq!(scene.intersect(&ray).map(|h| h.instance), Some(far));
    assert_eq!(scene.stats().instances, 2);
    let reused = scene
        .add_instance(Instance::new(quad, at_z(0.0)).unwrap())
        .unwrap();
    assert_eq!(reused, near, "freed ids are reused after the commit");
    scene.commit().unwrap();
    assert_eq!(scene.intersect(&ray).map(|h| h.instance), Some(reused));
}

#[test]
fn bad_input_is_a_clear_error() {
    let mut scene = Scene::new();
    let quad = scene
        .add_mesh(&unit_quad(), &BuildConfig::default())
        .unwrap();
    let singular = Affine3A::from_scale(Vec3::new(1.0, 1.0, 0.0));
    assert!(matches!(
        Instance::new(quad, singular),
        Err(Error::SingularTransform { .. })
    ));
    let mut nan = Affine3A::IDENTITY;
    nan.matrix3.y_axis.x = f32::NAN;
    assert!(matches!(
        Instance::new(quad, nan),
        Err(Error::NonFiniteTransform { .. })
    ));
    let id = scene
        .add_instance(Instance::new(quad, Affine3A::IDENTITY).unwrap())
        .unwrap();
    assert!(matches!(
        scene.set_transform(id, singular),
        Err(Error::SingularTransform { .. })
    ));
    assert_eq!(
        scene.instance(id).unwrap().transform.world_from_object(),
        &Affine3A::IDENTITY
    );
    // A handle of another scene.
    assert_eq!(
        Scene::new().add_instance(Instance::new(quad, Affine3A::IDENTITY).unwrap()),
        Err(Error::UnknownGeometry {
            geometry: quad.index()
        })
    );
    let gone = scene
        .add_instance(Instance::new(quad, Affine3A::IDENTITY).unwrap())
        .unwrap();
    scene.remove_instance(gone).unwrap();
    for result in [
        scene.set_mask(gone, 1),
        scene.set_transform(gone, Affine3A::IDENTITY),
    ] {
        assert_eq!(
            result,
            Err(Error::UnknownInstance {
                instance: gone.index()
            })
        );
    }
    // A transform that overflows f32 on the geometry's box fails the commit and changes nothing:
    // the instance moved in the same commit is still hit where it was committed.
    scene.commit().unwrap();
    let before = scene.stats();
    let hit_before = scene.intersect(&down_z(0.5, 0.5));
    assert_eq!(hit_before.map(|h| h.instance), Some(id));
    scene.set_transform(id, at_z(-5.0)).unwrap();
    let huge = Affine3A::from_translation(Vec3::splat(f32::MAX));
    scene
        .add_instance(Instance::new(quad, huge * Affine3A::from_scale(Vec3::splat(1e38))).unwrap())
        .unwrap();
    assert!(matches!(
        scene.commit(),
        Err(Error::InstanceBoxOverflow { .. })
    ));
    // Only the builder's scratch may have grown.
    let after = scene.stats();
    assert_eq!(
        SceneStats {
            tlas_build_bytes: before.tlas_build_bytes,
            ..after
        },
        before
    );
    assert_eq!(scene.intersect(&down_z(0.5, 0.5)), hit_before);
}

/// Unit spheres around `centres`, as custom primitives: the analytic test, normals outward.
fn spheres(centres: Vec<Vec3>) -> impl Fn(u32, &Ray, f32) -> Option<CustomHit> + Send + Sync {
    move |prim, ray, t_max| {
        let (o, d) = (ray.origin - centres[prim as usize], ray.direction);
        let (a, b, c) = (d.dot(d), o.dot(d), o.dot(o) - 1.0);
        let disc = b * b - a * c;
        if disc < 0.0 {
            return None;
        }
        let root = disc.sqrt();
        [(-b - root) / a, (-b + root) / a]
            .into_iter()
            .find(|&t| t > ray.t_min && t < t_max)
            .map(|t| CustomHit {
                t,
                u: 0.0,
                v: 0.0,
                normal: o + d * t,
            })
    }
}

#[test]
fn custom_spheres_match_brute_force() {
    let mut rng = Rng(12);
    let centres: Vec<Vec3> = (0..60).map(|_| rng.vec3(-10.0, 10.0)).collect();
    let boxes: Vec<Aabb> = centres
        .iter()
        .map(|&c| Aabb::new(c - 1.0, c + 1.0))
        .collect();
    let mut scene = Scene::new();
    let g = scene
        .add_custom(&boxes, spheres(centres.clone()), &BuildConfig::default())
        .unwrap();
    let placements = [
        Affine3A::IDENTITY,
        Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 0.5, 1.0),
            Quat::from_rotation_z(0.7),
            Vec3::new(30.0, 0.0, 0.0),
        ),
        Affine3A::from_translation(Vec3::new(0.0, 30.0, 0.0))
            * Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0)),
    ];
    for m in placements {
        scene.add_instance(Instance::new(g, m).unwrap()).unwrap();
    }
    scene.commit().unwrap();
    let test = spheres(centres.clone());
    let mut hits = 0;
    for i in 0..3000 {
        let origin = rng.vec3(-20.0, 50.0);
        let ray = Ray::with_range(
            origin,
            rng.vec3(-5.0, 35.0) - origin,
            0.0,
            if i % 4 == 0 { 0.7 } else { f32::INFINITY },
        );
        // Brute force: every sphere of every instance, the ray moved into its space by the inverse.
        let mut best: Option<(f32, usize, u32, Vec3)> = None;
        for (k, m) in placements.iter().enumerate() {
            let inv = m.inverse();
            let local = Ray::with_range(
                inv.transform_point3(ray.origin),
                inv.transform_vector3(ray.direction),
                ray.t_min,
                ray.t_max,
            );
            for prim in 0..centres.len() as u32 {
                let t_max = best.map_or(ray.t_max, |b| b.0);
                if let Some(h) = test(prim, &local, t_max) {
                    let n = (inv.matrix3.transpose() * boxwood::glam::Vec3A::from(h.normal))
                        .normalize();
                    best = Some((h.t, k, prim, n.into()));
                }
            }
        }
        let got = scene.intersect(&ray);
        assert_eq!(scene.occluded(&ray), got.is_some(), "ray {i}");
        match (got, best) {
            (None, None) => {}
            (Some(h), Some((t, k, prim, n))) => {
                hits += 1;
                assert!(
                    (h.t - t).abs() < 1e-4 * t.max(1.0),
                    "ray {i}: {} vs {t}",
                    h.t
                );
                assert_eq!((h.instance.index() as usize, h.prim), (k, prim), "ray {i}");
                assert!(
                    (h.normal - n).length() < 1e-3,
                    "ray {i}: {} vs {n}",
                    h.normal
                );
            }
            (got, best) => panic!("ray {i}: scene {got:?}, brute force {best:?}"),
        }
    }
    assert!(hits > 300, "{hits} hits");
    assert_eq!(
        scene.update_geometry(g, &unit_quad(), UpdatePolicy::Refit),
        Err(Error::NotATriangleMesh {
            geometry: g.index()
        })
    );
}

/// The soup with every corner moved by up to `amount`.
fn jitter(mesh: &TriangleMesh, rng: &mut Rng, amount: f32) -> TriangleMesh {
    let positions = mesh
        .positions()
        .iter()
        .map(|&p| p + rng.vec3(-amount, amount))
        .collect();
    TriangleMesh::new(positions, mesh.indices().to_vec()).unwrap()
}

#[test]
fn deforming_geometry_refits_or_rebuilds_by_policy() {
    let mut rng = Rng(21);
    let mesh = triangle_soup(&mut rng, 2000, 20.0, 0.5);
    let mut scene = Scene::new();
    let g = scene.add_mesh(&mesh, &BuildConfig::default()).unwrap();
    let m = Affine3A::from_scale_rotation_translation(
        Vec3::new(1.0, 2.0, -1.0),
        Quat::from_rotation_y(0.4),
        Vec3::X,
    );
    scene.add_instance(Instance::new(g, m).unwrap()).unwrap();
    scene.commit().unwrap();

    let check = |scene: &Scene, mesh: &TriangleMesh, rng: &mut Rng| {
        let inv = m.inverse();
        for _ in 0..300 {
            let origin = m.transform_point3(rng.vec3(-5.0, 25.0));
            let ray = Ray::new(origin, m.transform_point3(rng.vec3(0.0, 20.0)) - origin);
            let local = Ray::new(
                inv.transform_point3(ray.origin),
                inv.transform_vector3(ray.direction),
            );
            let expected = brute_closest(mesh, &local).map(|(_, prim)| prim);
            let got = scene.intersect(&ray).map(|h| h.prim);
            assert_eq!(got, expected, "{ray:?}");
        }
    };
    // A small motion: the refitted tree stays close to the built one, and auto keeps it.
    let small = jitter(&mesh, &mut rng, 0.05);
    scene
        .update_geometry(g, &small, UpdatePolicy::AUTO)
        .unwrap();
    assert_eq!(rebuilds(&mut scene), vec![(g, false)]);
    check(&scene, &small, &mut rng);
    assert_eq!(scene.mesh(g), Some(&small));

    // Every triangle thrown somewhere else, whole (the soup's triangles own their three corners):
    // the refitted tree's boxes span the scene, auto rebuilds.
    let (p, i) = small.clone().into_parts();
    let mut shuffled = p.clone();
    let triangles = shuffled.len() / 3;
    for k in 0..triangles {
        let other = rng.next_u64() as usize % triangles;
        for corner in 0..3 {
            shuffled.swap(3 * k + corner, 3 * other + corner);
        }
    }
    let scrambled = TriangleMesh::new(shuffled, i).unwrap();
    scene
        .update_geometry(g, &scrambled, UpdatePolicy::AUTO)
        .unwrap();
    assert_eq!(rebuilds(&mut scene), vec![(g, true)]);
    check(&scene, &scrambled, &mut rng);

    // The same motion under an explicit refit is kept, however bad, and still exact.
    scene
        .update_geometry(g, &small, UpdatePolicy::Rebuild)
        .unwrap();
    scene
        .update_geometry(g, &scrambled, UpdatePolicy::Refit)
        .unwrap();
    assert_eq!(
        rebuilds(&mut scene),
        vec![(g, false)],
        "the later update replaces the earlier"
    );
    check(&scene, &scrambled, &mut rng);

    // Another triangle count: a refit is refused at once, auto and rebuild build anew.
    let fewer = sphere(2);
    assert!(matches!(
        scene.update_geometry(g, &fewer, UpdatePolicy::Refit),
        Err(Error::PrimitiveCountMismatch { .. })
    ));
    assert!(matches!(
        scene.update_geometry(
            g,
            &fewer,
            UpdatePolicy::Auto {
                max_degradation: 0.5
            }
        ),
        Err(Error::InvalidConfig(_))
    ));
    scene
        .update_geometry(g, &fewer, UpdatePolicy::AUTO)
        .unwrap();
    assert_eq!(rebuilds(&mut scene), vec![(g, true)]);
    check(&scene, &fewer, &mut rng);
}

/// Commits, and says which staged geometries were rebuilt (rather than refitted).
fn rebuilds(scene: &mut Scene) -> Vec<(GeometryId, bool)> {
    let report = scene.commit().unwrap();
    report
        .geometry_updates
        .iter()
        .map(|(g, update)| (*g, update.rebuilt))
        .collect()
}
