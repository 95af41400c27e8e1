//! The closest point of a triangle to a point, by Voronoi regions (Ericson, *Real-Time Collision
//! Detection*, 5.1.5).
//!
//! The point is classified against the regions of the three vertices, the three edges and the face
//! with dot products of the edges and the vectors to the point; only the region it falls in is
//! projected onto. The region also names the *feature* the closest point lies on, which the signed
//! distance needs for its pseudo-normal.

use glam::Vec3;

/// The part of a triangle a closest point lies on. Vertex `k` is corner `k`; edge `k` joins corners
/// `k` and `(k + 1) % 3`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TriangleFeature {
    Vertex(u8),
    Edge(u8),
    Face,
}

/// A point on a triangle `(v0, v1, v2)`: `point = (1 - u - v) * v0 + u * v1 + v * v2`, and the feature
/// whose interior it lies in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrianglePoint {
    pub point: Vec3,
    pub u: f32,
    pub v: f32,
    pub feature: TriangleFeature,
}

/// `n / d`, or 0 when `d` is 0 (a zero-length edge: every parameter gives the same point).
#[inline(always)]
fn ratio(n: f32, d: f32) -> f32 {
    if d != 0.0 {
        n / d
    } else {
        0.0
    }
}

/// The point of the closed triangle `tri` closest to `p`.
///
/// Degenerate triangles (zero area: a segment or a point) give the closest point of their longest
/// extent, found as the closest of the three edges, so the result is always on the triangle. A NaN
/// anywhere in the input gives a NaN point.
///
/// ```
/// use boxwood::geometry::{closest_point_on_triangle, TriangleFeature};
/// use boxwood::Vec3;
/// let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
/// let c = closest_point_on_triangle(Vec3::new(0.25, 0.25, 3.0), &tri);
/// assert_eq!((c.point, c.u, c.v), (Vec3::new(0.25, 0.25, 0.0), 0.25, 0.25));
/// assert_eq!(c.feature, TriangleFeature::Face);
/// let c = closest_point_on_triangle(Vec3::new(-1.0, -2.0, 0.0), &tri);
/// assert_eq!((c.point, c.feature), (Vec3::ZERO, TriangleFeature::Vertex(0)));
/// ```
#[inline]
pub fn closest_point_on_triangle(p: Vec3, tri: &[Vec3; 3]) -> TrianglePoint {
    let [a, b, c] = *tri;
    // The region tests multiply pairs of dot products, fourth powers of the triangle's size: outside
    // `2^±30` those leave f32's range, so such triangles are measured moved to `a` and scaled by a
    // power of two (exactly), which changes neither the parameters nor the region.
    let size = (b - a).abs().max((c - a).abs()).max_element();
    if size.is_normal() && !(2f32.powi(-30)..=2f32.powi(30)).contains(&size) {
        let scale = 2f32.powi(-(size.log2().floor() as i32));
        let [ab, ac] = [b - a, c - a].map(|e| e * scale);
        let local = closest_point_by_regions((p - a) * scale, &[Vec3::ZERO, ab, ac]);
        return TrianglePoint {
            point: a + local.point / scale,
            ..local
        };
    }
    closest_point_by_regions(p, tri)
}

/// [`closest_point_on_triangle`] for a triangle whose size keeps the region tests in range.
#[inline(always)]
fn closest_point_by_regions(p: Vec3, tri: &[Vec3; 3]) -> TrianglePoint {
    let [a, b, c] = *tri;
    let at = |point: Vec3, u: f32, v: f32, feature: TriangleFeature| TrianglePoint {
        point,
        u,
        v,
        feature,
    };
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return at(a, 0.0, 0.0, TriangleFeature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return at(b, 1.0, 0.0, TriangleFeature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = ratio(d1, d1 - d3);
        return at(a + ab * t, t, 0.0, TriangleFeature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return at(c, 0.0, 1.0, TriangleFeature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = ratio(d2, d2 - d6);
        return at(a + ac * t, 0.0, t, TriangleFeature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let t = ratio(d4 - d3, (d4 - d3) + (d5 - d6));
        return at(b + (c - b) * t, 1.0 - t, t, TriangleFeature::Edge(1));
    }
    let sum = va + vb + vc;
    if sum > 0.0 && sum.is_finite() {
        let (u, v) = (vb / sum, vc / sum);
        return at(a + ab * u + ac * v, u, v, TriangleFeature::Face);
    }
    closest_on_edges(p, tri)
}

/// The closest of the three edges' closest points: the answer for a triangle of zero area, whose
/// region tests do not partition space.
#[cold]
fn closest_on_edges(p: Vec3, tri: &[Vec3; 3]) -> TrianglePoint {
    let mut best: Option<(f32, TrianglePoint)> = None;
    for k in 0..3u8 {
        let (s, e) = (tri[k as usize], tri[(k as usize + 1) % 3]);
        let t = ratio((p - s).dot(e - s), (e - s).length_squared()).clamp(0.0, 1.0);
        let point = s + (e - s) * t;
        // Barycentrics of `s + t (e - s)`: weight `1 - t` on corner k, `t` on corner k + 1.
        let mut w = [0.0; 3];
        w[k as usize] = 1.0 - t;
        w[(k as usize + 1) % 3] = t;
        let candidate = TrianglePoint {
            point,
            u: w[1],
            v: w[2],
            feature: TriangleFeature::Edge(k),
        };
        let d = (p - point).length_squared();
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, candidate));
        }
    }
    best.map_or(
        TrianglePoint {
            point: Vec3::NAN,
            u: f32::NAN,
            v: f32::NAN,
            feature: TriangleFeature::Face,
        },
        |(_, c)| c,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::TestRng;

    /// The closest point by dense sampling of the barycentric domain, refined.
    fn sampled(p: Vec3, tri: &[Vec3; 3]) -> f32 {
        let n = 200;
        let mut best = f32::INFINITY;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                let q = tri[0] * (1.0 - u - v) + tri[1] * u + tri[2] * v;
                best = best.min((p - q).length());
            }
        }
        best
    }

    #[test]
    fn matches_sampling_and_barycentrics_reproduce_the_point() {
        let mut r = TestRng(11);
        for _ in 0..300 {
            let tri = [r.vec3(), r.vec3(), r.vec3()];
            let p = r.vec3() * 2.0 - 0.5;
            let c = closest_point_on_triangle(p, &tri);
            let d = (p - c.point).length();
            let s = sampled(p, &tri);
            assert!(d <= s + 1e-5, "{d} > sampled {s}");
            assert!(d >= s - 0.02, "{d} far below sampled {s}");
            let q = tri[0] * (1.0 - c.u - c.v) + tri[1] * c.u + tri[2] * c.v;
            assert!((q - c.point).length() < 1e-5);
            assert!(c.u >= 0.0 && c.v >= 0.0 && c.u + c.v <= 1.0 + 1e-6);
        }
    }

    #[test]
    fn tiny_and_huge_triangles_are_measured_as_unit_ones() {
        let mut r = TestRng(12);
        for _ in 0..200 {
            let tri = [r.vec3(), r.vec3(), r.vec3()];
            let p = r.vec3() * 2.0;
            let unit = closest_point_on_triangle(p, &tri);
            // 2^-100 and 2^100: fourth powers far outside f32's range.
            for scale in [2f32.powi(-100), 2f32.powi(100)] {
                let c = closest_point_on_triangle(p * scale, &tri.map(|v| v * scale));
                assert_eq!(c.feature, unit.feature);
                assert!((c.u - unit.u).abs() < 1e-5 && (c.v - unit.v).abs() < 1e-5);
                assert!((c.point / scale - unit.point).length() < 1e-5);
            }
        }
    }

    #[test]
    fn degenerate_triangles_give_points_on_them() {
        let seg = [
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
        ];
        let c = closest_point_on_triangle(Vec3::new(1.5, 1.0, 0.0), &seg);
        assert!(
            (c.point - Vec3::new(1.5, 0.0, 0.0)).length() < 1e-6,
            "{c:?}"
        );
        let point = [Vec3::ONE; 3];
        assert_eq!(
            closest_point_on_triangle(Vec3::ZERO, &point).point,
            Vec3::ONE
        );
        let nan = closest_point_on_triangle(Vec3::ZERO, &[Vec3::NAN; 3]);
        assert!(nan.point.is_nan());
    }
}
