//! The two ray sets of SPEC §4: `primary` (a pinhole camera) and `incoherent` (random rays in the box).

use std::fmt;
use std::str::FromStr;

use boxwood::{Ray, TriangleMesh, Vec3};

use crate::{SpecError, SplitMix64};

/// Rays per set: 1024 x 1024 pixels, or 2^20 random rays.
pub const RAY_COUNT: usize = 1 << 20;
/// Width and height of the primary camera's image, in pixels.
pub const IMAGE_SIZE: usize = 1024;
/// The eye sits at `centre + diagonal * EYE_OFFSET` (per axis).
pub const EYE_OFFSET: [f64; 3] = [0.55, 0.40, 1.10];
/// Image-plane half height at distance 1 (vertical field of view `2 atan(0.4)`, about 43.6 degrees).
pub const HALF_HEIGHT: f64 = 0.4;
/// Seed of the master stream of the incoherent set (`0x1BADB002C0FFEE`); ray `i` uses the `i`-th output
/// as its own seed.
pub const INCOHERENT_SEED: u64 = 0x001B_ADB0_02C0_FFEE;

/// One ray of a set, in the float32 form the `.rays` file stores. The direction has unit length (up to
/// float32 rounding).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpecRay {
    /// Where the ray starts (`t = 0`).
    pub origin: [f32; 3],
    /// Its unit direction.
    pub direction: [f32; 3],
}

impl SpecRay {
    /// The query ray of the spec: `t` in `[0, +inf]`.
    pub fn to_ray(&self) -> Ray {
        Ray::new(
            Vec3::from_array(self.origin),
            Vec3::from_array(self.direction),
        )
    }
}

/// Which of the two standard ray sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RaySet {
    /// A 1024 x 1024 pinhole camera looking at the mesh from outside its box (SPEC §4.1).
    Primary,
    /// 2^20 rays with origins uniform in the box and directions uniform on the sphere (SPEC §4.2).
    Incoherent,
}

impl RaySet {
    /// Both sets, in the order the spec lists them.
    pub const ALL: [RaySet; 2] = [RaySet::Primary, RaySet::Incoherent];

    /// The set's name: `"primary"` or `"incoherent"` (what [`FromStr`] accepts).
    pub const fn name(self) -> &'static str {
        match self {
            RaySet::Primary => "primary",
            RaySet::Incoherent => "incoherent",
        }
    }
}

impl fmt::Display for RaySet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for RaySet {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RaySet::ALL
            .into_iter()
            .find(|set| set.name() == s)
            .ok_or_else(|| SpecError::UnknownRaySet(s.to_owned()))
    }
}

/// The bounding box the ray sets are built from, in double precision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Per-axis minimum.
    pub lo: [f64; 3],
    /// Per-axis maximum.
    pub hi: [f64; 3],
}

impl Bounds {
    /// The box of SPEC §4: per-axis min and max over the float32 positions of the vertices referenced by
    /// triangles, converted to double. `None` for a mesh without triangles, which has no box.
    pub fn of_mesh(mesh: &TriangleMesh) -> Option<Bounds> {
        // The min and max of float32 values are float32 values, and widening them is exact: the same box
        // as widening every position first.
        let b = mesh.bounds();
        if mesh.is_empty() || b.is_empty() {
            return None;
        }
        Some(Bounds {
            lo: b.min.to_array().map(f64::from),
            hi: b.max.to_array().map(f64::from),
        })
    }
}

impl From<([f64; 3], [f64; 3])> for Bounds {
    fn from((lo, hi): ([f64; 3], [f64; 3])) -> Self {
        Bounds { lo, hi }
    }
}

/// The rays of `set` for `mesh`, or [`SpecError::EmptyMesh`] when the mesh has no triangles (and so no box).
pub fn generate(set: RaySet, mesh: &TriangleMesh) -> Result<Vec<SpecRay>, SpecError> {
    let bounds = Bounds::of_mesh(mesh).ok_or(SpecError::EmptyMesh)?;
    Ok(match set {
        RaySet::Primary => primary_rays(&bounds),
        RaySet::Incoherent => incoherent_rays(&bounds),
    })
}

fn dot_self(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]) + a[2] * a[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn scale_inv(a: [f64; 3], l: f64) -> [f64; 3] {
    a.map(|x| x / l)
}

fn to_f32(a: [f64; 3]) -> [f32; 3] {
    a.map(|x| x as f32)
}

/// The primary camera's eye in double precision (SPEC §4.1): `centre + diagonal * EYE_OFFSET`.
pub fn primary_eye(bounds: &Bounds) -> [f64; 3] {
    let (lo, hi) = (bounds.lo, bounds.hi);
    let e: [f64; 3] = std::array::from_fn(|i| hi[i] - lo[i]);
    let d = dot_self(e).sqrt();
    std::array::from_fn(|i| 0.5 * (lo[i] + hi[i]) + d * EYE_OFFSET[i])
}

/// The `primary` set (SPEC §4.1): one ray per pixel of a 1024 x 1024 image, top row first, all from the
/// float32 eye.
pub fn primary_rays(bounds: &Bounds) -> Vec<SpecRay> {
    let (lo, hi) = (bounds.lo, bounds.hi);
    let c: [f64; 3] = std::array::from_fn(|i| 0.5 * (lo[i] + hi[i]));
    let eye = primary_eye(bounds);
    let f: [f64; 3] = std::array::from_fn(|i| c[i] - eye[i]);
    let w = scale_inv(f, dot_self(f).sqrt());
    // The cross product with (0, 1, 0) is written out in full, multiplications by 0 and 1 included, so that
    // the signs of zeros are the spec's.
    let u = cross(w, [0.0, 1.0, 0.0]);
    let u = scale_inv(u, dot_self(u).sqrt());
    let v = cross(u, w);
    let origin = to_f32(eye);

    let size = IMAGE_SIZE as f64;
    let mut rays = Vec::with_capacity(RAY_COUNT);
    for py in 0..IMAGE_SIZE {
        let sy = (1.0 - (2.0 * (py as f64 + 0.5)) / size) * HALF_HEIGHT;
        for px in 0..IMAGE_SIZE {
            let sx = ((2.0 * (px as f64 + 0.5)) / size - 1.0) * HALF_HEIGHT;
            let d: [f64; 3] = std::array::from_fn(|i| (w[i] + sx * u[i]) + sy * v[i]);
            let d = scale_inv(d, dot_self(d).sqrt());
            rays.push(SpecRay {
                origin,
                direction: to_f32(d),
            });
        }
    }
    rays
}

/// The `incoherent` set (SPEC §4.2): ray `i` draws from its own splitmix64 stream, seeded with output `i`
/// of a master stream; origin uniform in the box, direction by rejection sampling in the cube `[-1, 1)^3`.
pub fn incoherent_rays(bounds: &Bounds) -> Vec<SpecRay> {
    let (lo, hi) = (bounds.lo, bounds.hi);
    let mut master = SplitMix64::new(INCOHERENT_SEED);
    (0..RAY_COUNT)
        .map(|_| {
            let mut s = SplitMix64::new(master.next_u64());
            // Draw order matters: x, y, z of the origin, then x, y, z of each direction candidate.
            let origin: [f64; 3] = std::array::from_fn(|k| lo[k] + s.next_f64() * (hi[k] - lo[k]));
            loop {
                let x = 2.0 * s.next_f64() - 1.0;
                let y = 2.0 * s.next_f64() - 1.0;
                let z = 2.0 * s.next_f64() - 1.0;
                let r2 = dot_self([x, y, z]);
                if (1e-8..=1.0).contains(&r2) {
                    let r = r2.sqrt();
                    break SpecRay {
                        origin: to_f32(origin),
                        direction: to_f32([x / r, y / r, z / r]),
                    };
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Bounds {
        Bounds {
            lo: [0.0; 3],
            hi: [1.0; 3],
        }
    }

    #[test]
    fn ray_set_names_round_trip() {
        for set in RaySet::ALL {
            assert_eq!(set.to_string().parse::<RaySet>().unwrap(), set);
        }
        let e = "Primary".parse::<RaySet>().unwrap_err();
        assert!(e.to_string().contains("primary"), "{e}");
    }

    #[test]
    fn primary_rays_are_unit_and_centred() {
        let b = unit_box();
        let rays = primary_rays(&b);
        assert_eq!(rays.len(), RAY_COUNT);
        let eye = to_f32(primary_eye(&b));
        for r in rays.iter().step_by(997) {
            assert_eq!(r.origin, eye);
            let len = Vec3::from_array(r.direction).length();
            assert!((len - 1.0).abs() < 1e-6);
        }
        // The four pixels around the image centre look (nearly) at the box centre.
        let c = Vec3::splat(0.5) - Vec3::from_array(eye);
        let mid = IMAGE_SIZE / 2 * IMAGE_SIZE + IMAGE_SIZE / 2;
        let d = Vec3::from_array(rays[mid].direction);
        assert!(d.dot(c.normalize()) > 0.99999);
        // Top row first: the first ray points up relative to the last.
        assert!(rays[0].direction[1] > rays[RAY_COUNT - 1].direction[1]);
    }

    #[test]
    fn incoherent_rays_are_in_the_box_and_unit() {
        let b = Bounds {
            lo: [-2.0, 1.0, 3.0],
            hi: [-1.0, 5.0, 3.5],
        };
        let rays = incoherent_rays(&b);
        assert_eq!(rays.len(), RAY_COUNT);
        let mut mean = Vec3::ZERO;
        for r in &rays {
            for k in 0..3 {
                assert!(r.origin[k] as f64 >= b.lo[k] && r.origin[k] as f64 <= b.hi[k]);
            }
            let d = Vec3::from_array(r.direction);
            assert!((d.length() - 1.0).abs() < 1e-6);
            mean += d;
        }
        // Uniform directions: the mean is close to zero (its standard deviation is about 0.0006 per axis).
        assert!((mean / RAY_COUNT as f32).length() < 0.005);
    }

    #[test]
    fn empty_mesh_has_no_rays() {
        let empty = TriangleMesh::new(vec![Vec3::ZERO], vec![]).unwrap();
        assert!(Bounds::of_mesh(&empty).is_none());
        assert!(matches!(
            generate(RaySet::Primary, &empty),
            Err(SpecError::EmptyMesh)
        ));
    }

    #[test]
    fn bounds_use_referenced_vertices_only() {
        let mesh = TriangleMesh::new(
            vec![
                Vec3::new(0.1, -0.2, 0.3),
                Vec3::X,
                Vec3::Y,
                Vec3::splat(100.0),
            ],
            vec![[0, 1, 2]],
        )
        .unwrap();
        let b = Bounds::of_mesh(&mesh).unwrap();
        assert_eq!(b.lo, [0.0, f64::from(-0.2f32), 0.0]);
        assert_eq!(b.hi, [1.0, 1.0, f64::from(0.3f32)]);
    }
}
