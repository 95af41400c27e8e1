//! Axis-aligned bounding boxes.

use glam::Vec3;

/// An axis-aligned bounding box, closed on both sides (`min <= p <= max`).
///
/// The empty box has `min = +inf` and `max = -inf`, so growing it by anything gives that thing's box.
///
/// ```
/// use boxwood::{Aabb, Vec3};
/// let mut b = Aabb::EMPTY;
/// assert!(b.is_empty());
/// b.grow(Vec3::ZERO);
/// b.grow(Vec3::new(1.0, 2.0, 3.0));
/// assert_eq!(b.centroid(), Vec3::new(0.5, 1.0, 1.5));
/// assert_eq!(b.surface_area(), 2.0 * (2.0 + 6.0 + 3.0));
/// assert!(b.contains_point(Vec3::new(1.0, 0.0, 3.0)));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

// SAFETY: two `Vec3`s of `f32`, for which all-zero bits are a valid value. Lets large buffers of boxes
// come from zeroed pages, mapped only when written (the refit's block boxes).
unsafe impl bytemuck::Zeroable for Aabb {}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The box that contains nothing; the identity of [`Aabb::union`].
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    pub const fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    pub fn from_point(p: Vec3) -> Self {
        Self { min: p, max: p }
    }

    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Self {
        let mut b = Self::EMPTY;
        for p in points {
            b.grow(p);
        }
        b
    }

    /// True when the box contains no point (any `min > max`, or a NaN bound).
    pub fn is_empty(&self) -> bool {
        !(self.min.cmple(self.max).all())
    }

    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    pub fn grow_aabb(&mut self, other: &Aabb) {
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
    }

    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    /// `max - min`, zero for the empty box.
    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }

    /// Half the surface area: all the SAH needs, one multiply cheaper.
    pub fn half_area(&self) -> f32 {
        let e = self.extent();
        e.x * e.y + e.y * e.z + e.z * e.x
    }

    pub fn surface_area(&self) -> f32 {
        2.0 * self.half_area()
    }

    /// The centre; halves before adding so that boxes near `f32::MAX` do not overflow.
    pub fn centroid(&self) -> Vec3 {
        self.min * 0.5 + self.max * 0.5
    }

    /// Index (0, 1, 2) of the longest side.
    pub fn largest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// True when the two closed boxes share at least one point.
    pub fn overlaps(&self, other: &Aabb) -> bool {
        self.min.cmple(other.max).all() && other.min.cmple(self.max).all()
    }

    pub fn contains_point(&self, p: Vec3) -> bool {
        self.min.cmple(p).all() && p.cmple(self.max).all()
    }

    /// True when `other` lies inside this box (the empty box lies inside every box).
    pub fn contains_aabb(&self, other: &Aabb) -> bool {
        other.is_empty() || (self.min.cmple(other.min).all() && other.max.cmple(self.max).all())
    }

    /// True when every bound is a finite number.
    pub fn is_finite(&self) -> bool {
        self.min.is_finite() && self.max.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_box_is_identity_of_union() {
        let b = Aabb::new(Vec3::new(-1.0, 0.0, 2.0), Vec3::new(1.0, 3.0, 4.0));
        assert_eq!(Aabb::EMPTY.union(&b), b);
        assert_eq!(b.union(&Aabb::EMPTY), b);
        assert_eq!(Aabb::EMPTY.surface_area(), 0.0);
        assert!(b.contains_aabb(&Aabb::EMPTY));
        assert!(!Aabb::EMPTY.overlaps(&b));
    }

    #[test]
    fn overlap_is_closed() {
        let a = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let touching = Aabb::new(Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 1.0, 1.0));
        let apart = Aabb::new(Vec3::new(1.5, 0.0, 0.0), Vec3::new(2.0, 1.0, 1.0));
        assert!(a.overlaps(&touching) && touching.overlaps(&a));
        assert!(!a.overlaps(&apart));
    }

    #[test]
    fn nan_box_is_empty() {
        let b = Aabb::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE);
        assert!(b.is_empty());
        assert!(!b.is_finite());
    }

    #[test]
    fn largest_axis_and_flat_box() {
        let flat = Aabb::new(Vec3::new(0.0, 5.0, 0.0), Vec3::new(2.0, 5.0, 3.0));
        assert_eq!(flat.largest_axis(), 2);
        assert_eq!(flat.half_area(), 6.0);
        assert!(!flat.is_empty());
    }
}
