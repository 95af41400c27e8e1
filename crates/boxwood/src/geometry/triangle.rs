//! The watertight ray/triangle test of Woop, Benthin and Wald (JCGT 2013).
//!
//! The ray is sheared and scaled so that it points along +z from the origin; the triangle's vertices are
//! transformed the same way and the hit is decided by the signs of three 2D edge functions. Two triangles
//! sharing an edge evaluate that edge's function on the same transformed vertices with the same operations,
//! so a ray through the edge (or a shared vertex) hits at least one of them: nothing leaks between
//! neighbours. Edge functions that round to exactly zero are recomputed in `f64`.

use glam::Vec3;

use crate::Ray;

/// A ray prepared for the watertight test: its dominant axis and shear constants.
///
/// The paper swaps the two other axes when the dominant component is negative, to keep the winding;
/// boxwood hits both faces, and the swap flips the signs of all three edge functions and of the
/// determinant together, leaving `t`, `u` and `v` bit-for-bit the same, so it is left out.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    pub origin: Vec3,
    /// The axis (0, 1, 2) along which the direction is largest in magnitude.
    pub kz: usize,
    pub sx: f32,
    pub sy: f32,
    pub sz: f32,
}

impl WatertightRay {
    pub fn new(ray: &Ray) -> Self {
        let d = ray.direction;
        let kz = ray.dominant_axis();
        // The direction's components in the order (kx, ky, kz) with kx = kz + 1 and ky = kz + 2 (mod
        // 3), spelt out per case: indexing by a computed axis costs every query a few dozen
        // instructions.
        let [dx, dy, dz] = match kz {
            0 => [d.y, d.z, d.x],
            1 => [d.z, d.x, d.y],
            _ => [d.x, d.y, d.z],
        };
        Self {
            origin: ray.origin,
            kz,
            sx: dx / dz,
            sy: dy / dz,
            sz: 1.0 / dz,
        }
    }
}

/// Where a ray meets a triangle: distance `t` and barycentrics, the hit point being
/// `(1 - u - v) * v0 + u * v1 + v * v2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

/// The watertight test of `ray` against the triangle `(v0, v1, v2)` for `t` strictly inside
/// `(t_min, t_max)`; both faces count. Degenerate triangles (zero area) are never hit, and any NaN input
/// gives a miss.
///
/// Precision: `t` is the paper's barycentric average of the vertices' sheared depths. On triangles far
/// larger than the distance of the hit (a 270-unit wall hit 1.5 units away) it is off by up to about
/// 2e-4 relative; computing it again from the plane in f64 would fix that, but the refined distance of
/// a grazing hit can then leave the triangle's box and make results depend on traversal order.
///
/// ```
/// use boxwood::{intersect_triangle, Ray, Vec3, WatertightRay};
/// let ray = Ray::new(Vec3::new(0.25, 0.25, -1.0), Vec3::Z);
/// let hit = intersect_triangle(&WatertightRay::new(&ray), &[Vec3::ZERO, Vec3::X, Vec3::Y], 0.0, f32::INFINITY)
///     .expect("hit");
/// assert_eq!((hit.t, hit.u, hit.v), (1.0, 0.25, 0.25));
/// ```
#[inline]
pub fn intersect_triangle(
    ray: &WatertightRay,
    tri: &[Vec3; 3],
    t_min: f32,
    t_max: f32,
) -> Option<TriangleHit> {
    match ray.kz {
        0 => intersect_triangle_along::<0>(ray, tri, t_min, t_max),
        1 => intersect_triangle_along::<1>(ray, tri, t_min, t_max),
        _ => intersect_triangle_along::<2>(ray, tri, t_min, t_max),
    }
}

/// Component `K` of a vector (the dominant axis `kz` of the paper), resolved at compile time.
#[inline(always)]
fn axis_z<const K: usize>(v: Vec3) -> f32 {
    match K {
        0 => v.x,
        1 => v.y,
        _ => v.z,
    }
}

/// [`intersect_triangle`] for a ray whose dominant axis is `KZ` (`ray.kz == KZ`): with the axes known
/// at compile time the vertex permutation costs nothing. Traversal picks the instance once per ray.
#[inline(always)]
pub fn intersect_triangle_along<const KZ: usize>(
    ray: &WatertightRay,
    [v0, v1, v2]: &[Vec3; 3],
    t_min: f32,
    t_max: f32,
) -> Option<TriangleHit> {
    let a = *v0 - ray.origin;
    let b = *v1 - ray.origin;
    let c = *v2 - ray.origin;
    let (az, bz, cz) = (axis_z::<KZ>(a), axis_z::<KZ>(b), axis_z::<KZ>(c));
    let ax = axis_x::<KZ>(a) - ray.sx * az;
    let ay = axis_y::<KZ>(a) - ray.sy * az;
    let bx = axis_x::<KZ>(b) - ray.sx * bz;
    let by = axis_y::<KZ>(b) - ray.sy * bz;
    let cx = axis_x::<KZ>(c) - ray.sx * cz;
    let cy = axis_y::<KZ>(c) - ray.sy * cz;
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        u = (cx as f64 * by as f64 - cy as f64 * bx as f64) as f32;
        v = (ax as f64 * cy as f64 - ay as f64 * cx as f64) as f32;
        w = (bx as f64 * ay as f64 - by as f64 * ax as f64) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let t_scaled = u * (ray.sz * az) + v * (ray.sz * bz) + w * (ray.sz * cz);
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    // Written so that NaN fails the test.
    if !(t > t_min && t < t_max) {
        return None;
    }
    Some(TriangleHit {
        t,
        u: v * inv_det,
        v: w * inv_det,
    })
}

/// The first of the two axes after `KZ` (`kx` of the paper).
#[inline(always)]
fn axis_x<const KZ: usize>(v: Vec3) -> f32 {
    match KZ {
        0 => v.y,
        1 => v.z,
        _ => v.x,
    }
}

/// The second of the two axes after `KZ` (`ky`).
#[inline(always)]
fn axis_y<const KZ: usize>(v: Vec3) -> f32 {
    match KZ {
        0 => v.z,
        1 => v.x,
        _ => v.y,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::is_degenerate;

    fn hit(o: Vec3, d: Vec3, tri: [Vec3; 3]) -> Option<TriangleHit> {
        intersect_triangle(
            &WatertightRay::new(&Ray::new(o, d)),
            &tri,
            0.0,
            f32::INFINITY,
        )
    }

    const TRI: [Vec3; 3] = [Vec3::ZERO, Vec3::X, Vec3::Y];

    #[test]
    fn both_faces_and_barycentrics() {
        let front = hit(Vec3::new(0.2, 0.3, -2.0), Vec3::Z, TRI).unwrap();
        let back = hit(Vec3::new(0.2, 0.3, 2.0), -Vec3::Z, TRI).unwrap();
        assert_eq!(front.t, 2.0);
        assert_eq!(back.t, 2.0);
        assert!((front.u - 0.2).abs() < 1e-6 && (front.v - 0.3).abs() < 1e-6);
        assert!((back.u - 0.2).abs() < 1e-6 && (back.v - 0.3).abs() < 1e-6);
    }

    #[test]
    fn misses_outside_and_behind() {
        assert!(hit(Vec3::new(0.8, 0.8, -1.0), Vec3::Z, TRI).is_none());
        assert!(hit(Vec3::new(0.2, 0.2, 1.0), Vec3::Z, TRI).is_none());
    }

    #[test]
    fn t_limits_are_exclusive() {
        let r = WatertightRay::new(&Ray::new(Vec3::new(0.2, 0.2, -1.0), Vec3::Z));
        assert!(intersect_triangle(&r, &TRI, 0.0, 1.0).is_none());
        assert!(intersect_triangle(&r, &TRI, 1.0, 5.0).is_none());
        assert!(intersect_triangle(&r, &TRI, 0.999, 1.001).is_some());
    }

    #[test]
    fn shared_edge_and_vertex_do_not_leak() {
        // A unit quad split along its diagonal; rays exactly through the diagonal and through the shared
        // vertices must hit at least one half.
        let q = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        let t0 = [q[0], q[1], q[2]];
        let t1 = [q[0], q[2], q[3]];
        for i in 1..64 {
            let s = i as f32 / 64.0;
            for d in [Vec3::Z, Vec3::new(0.1, -0.3, 1.0).normalize()] {
                let p = Vec3::new(s, s, 0.0) - d * 3.0;
                assert!(
                    hit(p, d, t0).is_some() || hit(p, d, t1).is_some(),
                    "leak at s={s}"
                );
            }
        }
    }

    #[test]
    fn degenerate_triangles_never_hit() {
        let repeated = [Vec3::ZERO, Vec3::X, Vec3::X];
        let collinear = [Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0)];
        assert!(is_degenerate(repeated) && is_degenerate(collinear));
        assert!(!is_degenerate(TRI));
        for tri in [repeated, collinear] {
            for d in [Vec3::Z, Vec3::Y, Vec3::new(0.3, 1.0, 0.2).normalize()] {
                assert!(hit(Vec3::new(0.5, 0.0, 0.0) - d, d, tri).is_none());
            }
        }
    }

    #[test]
    fn nan_vertices_miss() {
        let t = [Vec3::splat(f32::NAN), Vec3::X, Vec3::Y];
        assert!(hit(Vec3::new(0.2, 0.2, -1.0), Vec3::Z, t).is_none());
    }

    #[test]
    fn every_dominant_axis_and_sign() {
        for axis in 0..3 {
            for sign in [1.0f32, -1.0] {
                let mut d = Vec3::splat(0.1);
                d[axis] = sign;
                let d = d.normalize();
                // A triangle facing the dominant axis, centred on it.
                let (p, q) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut a = Vec3::ZERO;
                a[p] = -1.0;
                a[q] = -1.0;
                let mut b = a;
                b[p] = 2.0;
                let mut c = a;
                c[q] = 2.0;
                let o = -d * 5.0;
                let h = hit(o, d, [a, b, c]).expect("hit");
                assert!(
                    (h.t - 5.0).abs() < 1e-5,
                    "axis {axis} sign {sign}: t={}",
                    h.t
                );
            }
        }
    }
}
