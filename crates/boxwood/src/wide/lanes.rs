//! The few vector operations the wide node and triangle tests need, over `W` lanes of `f32`.
//!
//! Every implementation gives bit-for-bit the answers of [`Scalar`], lane by lane: the operations are
//! IEEE (no fused multiply-add, no approximate reciprocals), `min`/`max` return the second operand when
//! either is NaN (as `minps`/`maxps` do), and the comparisons are ordered except `ne`, which, like `!=`,
//! is true for NaN. Comparisons return one bit per lane.

use crate::float::{max_num, min_num};

/// `W` lanes of `f32`. The functions are `unsafe` because the x86 implementations need CPU features that
/// their caller must have checked; the scalar one is safe to call anywhere.
pub(crate) trait Simd<const W: usize> {
    type F: Copy;
    unsafe fn splat(x: f32) -> Self::F;
    unsafe fn load(a: &[f32; W]) -> Self::F;
    unsafe fn store(v: Self::F) -> [f32; W];
    unsafe fn add(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn sub(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn mul(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn div(a: Self::F, b: Self::F) -> Self::F;
    /// `a` where `a < b`, else `b` (so `b` when either is NaN).
    unsafe fn min(a: Self::F, b: Self::F) -> Self::F;
    /// `a` where `a > b`, else `b`.
    unsafe fn max(a: Self::F, b: Self::F) -> Self::F;
    /// The correctly rounded square root (IEEE, as `sqrtps`).
    unsafe fn sqrt(a: Self::F) -> Self::F;
    unsafe fn le(a: Self::F, b: Self::F) -> u32;
    unsafe fn lt(a: Self::F, b: Self::F) -> u32;
    unsafe fn eq(a: Self::F, b: Self::F) -> u32;
    unsafe fn ne(a: Self::F, b: Self::F) -> u32;
    /// `a` in the lanes of `mask`, `b` in the others.
    unsafe fn select(mask: u32, a: Self::F, b: Self::F) -> Self::F;
}

/// The reference: plain `f32` arithmetic, lane by lane.
pub(crate) struct Scalar;

/// One bit per lane where `f` holds.
#[inline(always)]
fn bits<const W: usize>(a: [f32; W], b: [f32; W], f: impl Fn(f32, f32) -> bool) -> u32 {
    (0..W).fold(0, |m, i| m | ((f(a[i], b[i]) as u32) << i))
}

#[inline(always)]
fn lanes<const W: usize>(a: [f32; W], b: [f32; W], f: impl Fn(f32, f32) -> f32) -> [f32; W] {
    std::array::from_fn(|i| f(a[i], b[i]))
}

impl<const W: usize> Simd<W> for Scalar {
    type F = [f32; W];
    #[inline(always)]
    unsafe fn splat(x: f32) -> [f32; W] {
        [x; W]
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; W]) -> [f32; W] {
        *a
    }
    #[inline(always)]
    unsafe fn store(v: [f32; W]) -> [f32; W] {
        v
    }
    #[inline(always)]
    unsafe fn add(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanes(a, b, |x, y| x + y)
    }
    #[inline(always)]
    unsafe fn sub(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanes(a, b, |x, y| x - y)
    }
    #[inline(always)]
    unsafe fn mul(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanes(a, b, |x, y| x * y)
    }
    #[inline(always)]
    unsafe fn div(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanes(a, b, |x, y| x / y)
    }
    #[inline(always)]
    unsafe fn min(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanes(a, b, min_num)
    }
    #[inline(always)]
    unsafe fn max(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanes(a, b, max_num)
    }
    #[inline(always)]
    unsafe fn sqrt(a: [f32; W]) -> [f32; W] {
        a.map(f32::sqrt)
    }
    #[inline(always)]
    unsafe fn le(a: [f32; W], b: [f32; W]) -> u32 {
        bits(a, b, |x, y| x <= y)
    }
    #[inline(always)]
    unsafe fn lt(a: [f32; W], b: [f32; W]) -> u32 {
        bits(a, b, |x, y| x < y)
    }
    #[inline(always)]
    unsafe fn eq(a: [f32; W], b: [f32; W]) -> u32 {
        bits(a, b, |x, y| x == y)
    }
    #[inline(always)]
    unsafe fn ne(a: [f32; W], b: [f32; W]) -> u32 {
        bits(a, b, |x, y| x != y)
    }
    #[inline(always)]
    unsafe fn select(mask: u32, a: [f32; W], b: [f32; W]) -> [f32; W] {
        std::array::from_fn(|i| if mask & (1 << i) != 0 { a[i] } else { b[i] })
    }
}

/// Which lane type each SIMD path uses for `W` lanes: 4 lanes are one SSE register, 8 lanes two SSE
/// registers or one AVX register; the AVX-512 path uses the same registers with mask-register compares.
pub(crate) trait Lanes<const W: usize> {
    type Sse: Simd<W>;
    type Avx2: Simd<W>;
    type Avx512: Simd<W>;
}

/// The lane count as a type, to hang [`Lanes`] on.
pub(crate) struct Width<const W: usize>;

#[cfg(target_arch = "x86_64")]
impl Lanes<4> for Width<4> {
    type Sse = super::lanes_x86::Sse4;
    type Avx2 = super::lanes_x86::Sse4;
    type Avx512 = super::lanes_x86::Avx512x4;
}

#[cfg(target_arch = "x86_64")]
impl Lanes<8> for Width<8> {
    type Sse = super::lanes_x86::SsePair;
    type Avx2 = super::lanes_x86::Avx8;
    type Avx512 = super::lanes_x86::Avx512x8;
}

/// Off x86-64 every path is the scalar one.
#[cfg(not(target_arch = "x86_64"))]
impl<const W: usize> Lanes<W> for Width<W> {
    type Sse = Scalar;
    type Avx2 = Scalar;
    type Avx512 = Scalar;
}
