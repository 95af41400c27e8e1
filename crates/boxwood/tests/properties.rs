//! Property tests (proptest, with shrinking): any soup, any ray, any builder agree with brute force.

mod common;

use boxwood::{BuildConfig, BuilderKind, MeshBvh, Ray, TriangleMesh, Vec3};
use common::brute_closest;
use proptest::prelude::*;

fn vec3(range: f32) -> impl Strategy<Value = Vec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn soup() -> impl Strategy<Value = TriangleMesh> {
    prop::collection::vec((vec3(10.0), vec3(1.0), vec3(1.0)), 0..60).prop_map(|tris| {
        let positions = tris
            .iter()
            .flat_map(|&(a, e1, e2)| [a, a + e1, a + e2])
            .collect();
        let indices = (0..tris.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        TriangleMesh::new(positions, indices).expect("finite, in range")
    })
}

fn ray() -> impl Strategy<Value = Ray> {
    (
        vec3(12.0),
        vec3(1.0),
        0.0f32..2.0,
        prop::option::of(1.0f32..30.0),
    )
        .prop_filter_map("zero direction", |(o, d, t_min, t_max)| {
            (d.length_squared() > 1e-6).then(|| {
                Ray::with_range(
                    o,
                    d.normalize(),
                    t_min,
                    t_max.map_or(f32::INFINITY, |t| t_min + t),
                )
            })
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn closest_and_any_hit_match_brute_force(mesh in soup(), rays in prop::collection::vec(ray(), 1..20)) {
        for builder in BuilderKind::ALL {
            let bvh = MeshBvh::new(&mesh, &BuildConfig::new(builder)).unwrap();
            prop_assert!(bvh.bvh().validate_with_boxes(&mesh.triangle_bounds()).is_ok());
            for ray in &rays {
                let expected = brute_closest(&mesh, ray);
                prop_assert_eq!(bvh.intersect(ray).map(|h| h.t), expected.map(|e| e.0));
                prop_assert_eq!(bvh.occluded(ray), expected.is_some());
            }
        }
    }
}
