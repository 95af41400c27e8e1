//! The record builders partition: a primitive's box, centroid and index, side by side.

use glam::{Vec3, Vec3A};

use crate::Aabb;

/// One primitive as a builder sees it. Builders move these rather than indices, so every pass over a
/// node's primitives reads memory in sequence.
#[derive(Clone, Copy, Debug, bytemuck::Zeroable)]
pub(crate) struct PrimRef {
    pub min: Vec3A,
    pub max: Vec3A,
    pub centroid: Vec3,
    pub id: u32,
}

/// Box and centroid bounds of a run of primitives, grown together in one pass.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RunBounds {
    pub min: Vec3A,
    pub max: Vec3A,
    pub centroid_min: Vec3A,
    pub centroid_max: Vec3A,
}

impl RunBounds {
    pub const EMPTY: RunBounds = RunBounds {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
        centroid_min: Vec3A::splat(f32::INFINITY),
        centroid_max: Vec3A::splat(f32::NEG_INFINITY),
    };

    #[inline(always)]
    pub fn grow(&mut self, p: &PrimRef) {
        let c = Vec3A::from(p.centroid);
        self.min = self.min.min(p.min);
        self.max = self.max.max(p.max);
        self.centroid_min = self.centroid_min.min(c);
        self.centroid_max = self.centroid_max.max(c);
    }

    /// Merges the bounds of two runs (of parallel passes).
    pub fn union(&self, o: &RunBounds) -> RunBounds {
        RunBounds {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
            centroid_min: self.centroid_min.min(o.centroid_min),
            centroid_max: self.centroid_max.max(o.centroid_max),
        }
    }

    pub fn of(prims: &[PrimRef]) -> RunBounds {
        let mut b = RunBounds::EMPTY;
        for p in prims {
            b.grow(p);
        }
        b
    }

    #[allow(dead_code)]
    pub fn bounds(&self) -> Aabb {
        Aabb::new(self.min.into(), self.max.into())
    }

    pub fn centroid_bounds(&self) -> Aabb {
        Aabb::new(self.centroid_min.into(), self.centroid_max.into())
    }
}
