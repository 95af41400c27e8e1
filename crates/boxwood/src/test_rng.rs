//! The unit tests' random source (splitmix64), so failures reproduce, and the random slab cases that
//! every box-test implementation is checked on.

use crate::{Aabb, Ray, Vec3};

pub(crate) struct TestRng(pub u64);

impl TestRng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[-1, 1)`.
    pub fn signed(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    }

    pub fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.signed(), self.signed(), self.signed())
    }

    /// `n` boxes in a cube of side 200 with sizes spread over orders of magnitude, so that a SAH
    /// collapses some subtrees into leaves and keeps others.
    pub fn varied_boxes(&mut self, n: usize) -> Vec<Aabb> {
        (0..n)
            .map(|_| {
                let c = self.vec3() * 100.0;
                Aabb::new(c, c + (self.vec3().abs() * 3.0).powf(4.0))
            })
            .collect()
    }
}

/// A ray, two boxes and a distance limit, with zero and negative-zero direction components and
/// origins on box faces mixed in.
pub(crate) fn slab_cases(seed: u64, count: usize) -> impl Iterator<Item = (Ray, Aabb, Aabb, f32)> {
    let mut r = TestRng(seed);
    (0..count).filter_map(move |i| {
        let mut d = r.vec3();
        match i % 5 {
            0 => d.x = 0.0,
            1 => d.y = -0.0,
            2 => d = Vec3::new(0.0, -0.0, 1.0),
            _ => {}
        }
        let a = Aabb::from_points([r.vec3(), r.vec3()]);
        let b = Aabb::from_points([r.vec3(), r.vec3()]);
        let mut o = r.vec3() * 2.0;
        if i % 7 == 0 {
            o.x = a.min.x;
        }
        let limit = if i % 2 == 0 {
            10.0
        } else {
            r.signed().abs() * 3.0
        };
        let ray = Ray::with_range(o, d, if i % 3 == 0 { -1.0 } else { 0.0 }, 10.0);
        (d != Vec3::ZERO).then_some((ray, a, b, limit))
    })
}
