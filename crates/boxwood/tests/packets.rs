//! Ray packets against single rays and brute force: on every SIMD path this CPU has, the packet
//! queries (`intersect_coherent`, `occluded_coherent`) must give each ray the single-ray answer (and so
//! the batch API's): `t` bit for bit, and the same triangle, `u` and `v` unless two triangles
//! are hit at exactly that `t` (checked against brute force). Every coherent ray set also checks that
//! packets really ran, and every incoherent one that it fell back to single rays.

mod common;

use boxwood::geometry::{intersect_triangle, WatertightRay};
use boxwood::wide::{SimdPath, PACKET_SIZE};
use boxwood::{BuildConfig, Hit, Layout, MeshBvh, Ray, TriangleMesh, Vec3};
use boxwood_spec::RaySet;
use common::{brute_closest, load_shared, triangle_soup, Rng};

const WIDE: [Layout; 2] = [Layout::Bvh4, Layout::Bvh8];

/// A pinhole camera at `eye` looking at `target`, `size` x `size` pixels in 8 x 8 tiles (64
/// consecutive rays per tile) when `tiled`, else `8 * size` x `size / 8` in scanline order (as
/// wide as the SPEC's rows are for 64 rays).
fn camera(eye: Vec3, target: Vec3, size: usize, fov: f32, tiled: bool) -> Vec<Ray> {
    let w = (target - eye).normalize();
    let u = w.cross(Vec3::Y).normalize();
    let v = u.cross(w);
    let (width, height) = if tiled {
        (size, size)
    } else {
        (size * 8, size / 8)
    };
    let pixel = |px: usize, py: usize| {
        let sx = ((px as f32 + 0.5) / width as f32 * 2.0 - 1.0) * fov;
        let sy =
            (1.0 - (py as f32 + 0.5) / height as f32 * 2.0) * fov * height as f32 / width as f32;
        Ray::new(eye, w + u * sx + v * sy)
    };
    if tiled {
        let tiles = size / 8;
        (0..tiles * tiles)
            .flat_map(|t| (0..64).map(move |i| ((t % tiles) * 8 + i % 8, (t / tiles) * 8 + i / 8)))
            .map(|(px, py)| pixel(px, py))
            .collect()
    } else {
        (0..width * height)
            .map(|i| pixel(i % width, i / width))
            .collect()
    }
}

/// A camera from outside `mesh`'s box, looking at its centre.
fn camera_at(mesh: &TriangleMesh, size: usize, tiled: bool) -> Vec<Ray> {
    let b = mesh.bounds();
    let (c, d) = ((b.min + b.max) * 0.5, (b.max - b.min).length());
    camera(c + Vec3::new(0.55, 0.4, 1.1) * d, c, size, 0.4, tiled)
}

/// How many packets of `PACKET_SIZE` consecutive rays `bvh` would trace together.
fn coherent_packets(bvh: &MeshBvh, rays: &[Ray]) -> usize {
    rays.chunks(PACKET_SIZE)
        .filter(|p| bvh.is_packet_coherent(p))
        .count()
}

/// True when `prim` is hit by `ray` at exactly `t`.
fn hits_at(mesh: &TriangleMesh, ray: &Ray, prim: u32, t: f32) -> bool {
    let w = WatertightRay::new(ray);
    intersect_triangle(&w, &mesh.triangle(prim as usize), ray.t_min, ray.t_max)
        .is_some_and(|h| h.t.to_bits() == t.to_bits())
}

/// On every path: the packet queries equal the single-ray ones, and those brute force, ray by ray.
fn packets_match_single(bvh: &mut MeshBvh, mesh: &TriangleMesh, rays: &[Ray], context: &str) {
    let brute: Vec<_> = rays.iter().map(|r| brute_closest(mesh, r)).collect();
    packets_match(bvh, mesh, rays, Some(&brute), context);
}

/// [`packets_match_single`], the single-ray answers also checked against `brute` when given (real
/// meshes are too large for brute force on every ray; `tests/wide.rs` checks their single rays).
fn packets_match(
    bvh: &mut MeshBvh,
    mesh: &TriangleMesh,
    rays: &[Ray],
    brute: Option<&[Option<(f32, u32)>]>,
    context: &str,
) {
    for path in SimdPath::available() {
        bvh.set_simd(path).unwrap();
        let mut packed = vec![None; rays.len()];
        bvh.intersect_coherent(rays, &mut packed);
        let mut batch = vec![None; rays.len()];
        bvh.intersect_batch(rays, &mut batch);
        let mut occluded = vec![false; rays.len()];
        bvh.occluded_coherent(rays, &mut occluded);
        let mut occluded_batch = vec![false; rays.len()];
        bvh.occluded_batch(rays, &mut occluded_batch);
        for (i, ray) in rays.iter().enumerate() {
            let single = bvh.intersect(ray);
            let context = format!("{context} {path} ray {i} {ray:?}");
            for got in [packed[i], batch[i]] {
                same_hit(mesh, ray, got, single, &context);
            }
            if let Some(brute) = brute {
                assert_eq!(single.map(|h| h.t), brute[i].map(|b| b.0), "{context}");
            }
            let any = bvh.occluded(ray);
            assert_eq!(any, single.is_some(), "{context}");
            assert_eq!(occluded[i], any, "{context}");
            assert_eq!(occluded_batch[i], any, "{context}");
        }
    }
}

/// `got` is `single` bit for bit, or a hit at the same `t` on another triangle that brute force says is
/// hit there too (a tie).
fn same_hit(mesh: &TriangleMesh, ray: &Ray, got: Option<Hit>, single: Option<Hit>, context: &str) {
    let bits = |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim));
    match (got, single) {
        (Some(g), Some(s)) if g.prim != s.prim => {
            assert_eq!(g.t.to_bits(), s.t.to_bits(), "{context}: {g:?} vs {s:?}");
            assert!(
                hits_at(mesh, ray, g.prim, g.t) && hits_at(mesh, ray, s.prim, s.t),
                "{context}: not a tie: {g:?} vs {s:?}"
            );
        }
        _ => assert_eq!(bits(got), bits(single), "{context}"),
    }
}

#[test]
fn camera_tiles_and_rows_over_random_soups() {
    let mut rng = Rng(21);
    for (k, n) in [1usize, 7, 300, 3000].into_iter().enumerate() {
        let mesh = triangle_soup(&mut rng, n, 10.0, 1.5);
        for layout in WIDE {
            let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
            for tiled in [true, false] {
                let rays = camera_at(&mesh, 48, tiled);
                let context = format!("soup {k} ({n} tris) {layout} tiled {tiled}");
                assert!(
                    coherent_packets(&bvh, &rays) >= rays.len() / PACKET_SIZE / 2,
                    "{context}: the camera's rays should mostly go in packets"
                );
                packets_match_single(&mut bvh, &mesh, &rays, &context);
                let shadows = shadow_rays(&bvh, &rays);
                packets_match_single(&mut bvh, &mesh, &shadows, &format!("{context} shadows"));
            }
        }
    }
}

/// Shadow rays from a point light above the scene to where `camera` hits, stopping just short of the
/// point (most are coherent: one origin, targets close together).
fn shadow_rays(bvh: &MeshBvh, camera: &[Ray]) -> Vec<Ray> {
    let light = camera[0].origin + Vec3::new(-3.0, 10.0, 2.0);
    camera
        .iter()
        .filter_map(|r| bvh.intersect(r).map(|h| r.at(h.t)))
        .map(|p| Ray::with_range(light, p - light, 0.0, 0.999))
        .collect()
}

#[test]
fn random_rays_fall_back_to_single_rays() {
    let mut rng = Rng(5);
    let mesh = triangle_soup(&mut rng, 500, 10.0, 1.5);
    let b = mesh.bounds();
    let rays: Vec<Ray> = (0..640)
        .map(|_| {
            Ray::new(
                b.min + (b.max - b.min) * rng.vec3(0.0, 1.0),
                rng.direction(),
            )
        })
        .collect();
    for layout in WIDE {
        let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
        assert_eq!(coherent_packets(&bvh, &rays), 0, "{layout}");
        packets_match_single(&mut bvh, &mesh, &rays, &format!("random {layout}"));
    }
}

#[test]
fn mixed_signs_scattered_origins_and_invalid_rays_fall_back() {
    let mut rng = Rng(8);
    let mesh = triangle_soup(&mut rng, 400, 10.0, 1.5);
    let eye = Vec3::new(5.0, 5.0, 30.0);
    // A camera looking straight down -z: its rays' x and y change sign in the middle of the image.
    let centred = camera(eye, Vec3::new(5.0, 5.0, 0.0), 8, 0.4, true);
    // Parallel rays from origins spread over the whole scene.
    let scattered: Vec<Ray> = (0..64)
        .map(|i| {
            Ray::new(
                Vec3::new(i as f32 * 0.2, 5.0, 30.0),
                Vec3::new(0.01, 0.02, -1.0),
            )
        })
        .collect();
    let mut invalid = camera_at(&mesh, 8, true);
    invalid[17] = Ray::new(eye, Vec3::ZERO);
    invalid[40] = Ray::with_range(eye, -Vec3::Z, f32::NAN, 1.0);
    for layout in WIDE {
        let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
        for (name, rays) in [
            ("centred", &centred),
            ("scattered", &scattered),
            ("invalid", &invalid),
        ] {
            assert!(!bvh.is_packet_coherent(rays), "{name} {layout}");
            packets_match_single(&mut bvh, &mesh, rays, &format!("{name} {layout}"));
        }
    }
}

/// Packets of every length from 1 to 63 (the tail of a batch), and batches that end in one.
#[test]
fn partial_packets() {
    let mut rng = Rng(9);
    let mesh = triangle_soup(&mut rng, 800, 10.0, 1.5);
    let rays = camera_at(&mesh, 64, false);
    for layout in WIDE {
        let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
        for len in 1..PACKET_SIZE {
            // A run from the middle of the image, where the rays hit.
            let start = 4 * 512 + 200;
            let part = &rays[start..start + len];
            assert!(bvh.is_packet_coherent(part), "{layout} {len}");
            packets_match_single(&mut bvh, &mesh, part, &format!("{layout} {len} rays"));
        }
        let odd = &rays[..5 * PACKET_SIZE + 37];
        packets_match_single(&mut bvh, &mesh, odd, &format!("{layout} odd batch"));
    }
}

/// Rays with their own `t_min` and `t_max`, some ranges empty or reversed.
#[test]
fn distance_limits() {
    let mut rng = Rng(10);
    let mesh = triangle_soup(&mut rng, 1500, 10.0, 1.5);
    let camera = camera_at(&mesh, 64, true);
    let d = (mesh.bounds().max - mesh.bounds().min).length();
    let rays: Vec<Ray> = camera
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (lo, hi) = (rng.range(0.0, 2.0 * d), rng.range(0.0, 2.0 * d));
            match i % 4 {
                0 => Ray::with_range(r.origin, r.direction, lo.min(hi), lo.max(hi)),
                1 => Ray::with_range(r.origin, r.direction, 0.0, lo),
                2 => Ray::with_range(r.origin, r.direction, lo.max(hi), lo.min(hi)),
                _ => *r,
            }
        })
        .collect();
    for layout in WIDE {
        let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
        assert!(coherent_packets(&bvh, &rays) > 0);
        packets_match_single(&mut bvh, &mesh, &rays, &format!("limits {layout}"));
    }
}

/// A flat grid of unit squares (two triangles each) hit by axis-parallel rays through its vertices and
/// edges (ties between triangles, slabs whose planes hold the rays, `±0` direction components) and by
/// slightly tilted ones.
#[test]
fn rays_through_shared_edges_and_vertices() {
    let n = 32usize;
    let positions: Vec<Vec3> = (0..=n)
        .flat_map(|y| (0..=n).map(move |x| Vec3::new(x as f32, y as f32, 0.0)))
        .collect();
    let at = |x: usize, y: usize| (y * (n + 1) + x) as u32;
    let indices: Vec<[u32; 3]> = (0..n)
        .flat_map(|y| (0..n).map(move |x| (x, y)))
        .flat_map(|(x, y)| {
            [
                [at(x, y), at(x + 1, y), at(x + 1, y + 1)],
                [at(x, y), at(x + 1, y + 1), at(x, y + 1)],
            ]
        })
        .collect();
    let mesh = TriangleMesh::new(positions, indices).unwrap();
    let tile = |step: f32, dir: Vec3| -> Vec<Ray> {
        (0..64)
            .map(|i| {
                Vec3::new(
                    2.0 + (i % 8) as f32 * step,
                    3.0 + (i / 8) as f32 * step,
                    5.0,
                )
            })
            .map(|o| Ray::new(o, dir))
            .collect()
    };
    let sets = [
        ("vertices", tile(1.0, -Vec3::Z)),
        ("edges", tile(0.5, -Vec3::Z)),
        ("negative zeros", tile(0.5, Vec3::new(-0.0, -0.0, -1.0))),
        ("tilted", tile(0.25, Vec3::new(0.01, 0.02, -1.0))),
    ];
    for layout in WIDE {
        let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
        for (name, rays) in &sets {
            assert!(bvh.is_packet_coherent(rays), "{name} {layout}");
            let context = format!("grid {name} {layout}");
            packets_match_single(&mut bvh, &mesh, rays, &context);
            let mut hits = vec![None; rays.len()];
            bvh.intersect_coherent(rays, &mut hits);
            assert!(hits.iter().all(Option::is_some), "{context}: a leak");
        }
    }
}

#[test]
fn empty_mesh_and_bvh2_trace_single_rays() {
    let empty = TriangleMesh::new(vec![], vec![]).unwrap();
    let mut rng = Rng(12);
    let soup = triangle_soup(&mut rng, 200, 10.0, 1.5);
    let rays = camera_at(&soup, 16, true);
    for layout in Layout::ALL {
        let mut bvh = MeshBvh::with_layout(&empty, &BuildConfig::default(), layout).unwrap();
        assert!(!bvh.is_packet_coherent(&rays[..64]));
        packets_match_single(&mut bvh, &empty, &rays, &format!("empty {layout}"));
        let mut none: Vec<Option<Hit>> = vec![];
        bvh.intersect_coherent(&[], &mut none);
    }
    let mut bvh2 = MeshBvh::with_layout(&soup, &BuildConfig::default(), Layout::Bvh2).unwrap();
    assert_eq!(coherent_packets(&bvh2, &rays), 0);
    packets_match_single(&mut bvh2, &soup, &rays, "soup bvh2");
}

/// The SPEC's primary rays on real meshes: runs of 64 consecutive rays from every 37th row.
#[test]
fn real_meshes_spec_primary_rays() {
    for name in ["bunny", "crytek_sponza"] {
        let Some(mesh) = load_shared(name) else {
            continue;
        };
        let primary = boxwood_spec::generate(RaySet::Primary, &mesh).unwrap();
        let rays: Vec<Ray> = primary
            .chunks(1024)
            .step_by(37)
            .flat_map(|row| row.chunks(64).step_by(3).flatten())
            .map(|r| r.to_ray())
            .collect();
        for layout in WIDE {
            let mut bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
            assert!(
                coherent_packets(&bvh, &rays) * 10 >= rays.len() / PACKET_SIZE * 9,
                "{name} {layout}: SPEC primary rows should go in packets"
            );
            packets_match(
                &mut bvh,
                &mesh,
                &rays,
                None,
                &format!("{name} primary {layout}"),
            );
        }
    }
}
