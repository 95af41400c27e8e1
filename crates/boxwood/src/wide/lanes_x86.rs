//! [`Simd`] on x86-64 registers: SSE (`__m128`, and a pair of them for 8 lanes), AVX (`__m256`), and
//! AVX-512VL, which works on the same registers but compares straight into mask registers.
//!
//! Callers guarantee the features: SSE2 is part of the x86-64 baseline; the others are only called from
//! functions compiled with `#[target_feature]` after runtime detection (see `simd.rs`).

use std::arch::x86_64::*;

use super::lanes::Simd;

pub(crate) struct Sse4;
pub(crate) struct SsePair;
pub(crate) struct Avx8;
pub(crate) struct Avx512x4;
pub(crate) struct Avx512x8;

/// Lane-wise arithmetic: one intrinsic each.
macro_rules! register_binary {
    ($f:ty, $($name:ident $op:ident),*) => {$(
        #[inline(always)]
        unsafe fn $name(a: $f, b: $f) -> $f {
            $op(a, b)
        }
    )*};
}

/// Comparisons through `$cmp` with one predicate each.
macro_rules! register_cmps {
    ($f:ty, $cmp:ident, $($name:ident $pred:ident),*) => {$(
        #[inline(always)]
        unsafe fn $name(a: $f, b: $f) -> u32 {
            $cmp::<$pred>(a, b)
        }
    )*};
}

/// The arithmetic shared by implementations on one register type; `$cmp` turns a comparison predicate
/// into a lane mask.
macro_rules! register_ops {
    ($w:literal, $f:ty, $loadu:ident, $storeu:ident, $set1:ident, $add:ident, $sub:ident, $mul:ident,
     $div:ident, $min:ident, $max:ident, $sqrt:ident, $cmp:ident, $select:ident) => {
        type F = $f;
        #[inline(always)]
        unsafe fn splat(x: f32) -> $f {
            $set1(x)
        }
        #[inline(always)]
        unsafe fn load(a: &[f32; $w]) -> $f {
            $loadu(a.as_ptr())
        }
        #[inline(always)]
        unsafe fn store(v: $f) -> [f32; $w] {
            let mut out = [0.0; $w];
            $storeu(out.as_mut_ptr(), v);
            out
        }
        register_binary!($f, add $add, sub $sub, mul $mul, div $div, min $min, max $max);
        #[inline(always)]
        unsafe fn sqrt(a: $f) -> $f {
            $sqrt(a)
        }
        register_cmps!($f, $cmp, le _CMP_LE_OQ, lt _CMP_LT_OQ, eq _CMP_EQ_OQ, ne _CMP_NEQ_UQ);
        #[inline(always)]
        unsafe fn select(mask: u32, a: $f, b: $f) -> $f {
            $select(mask, a, b)
        }
    };
}

/// The lanes of `mask` as an all-ones or all-zeros 32-bit lane each (SSE2 has no mask registers).
#[inline(always)]
unsafe fn sse_lane_mask(mask: u32) -> __m128 {
    let bits = _mm_setr_epi32(1, 2, 4, 8);
    _mm_castsi128_ps(_mm_cmpeq_epi32(
        _mm_and_si128(_mm_set1_epi32(mask as i32), bits),
        bits,
    ))
}

#[inline(always)]
unsafe fn sse_select(mask: u32, a: __m128, b: __m128) -> __m128 {
    let m = sse_lane_mask(mask);
    _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b))
}

#[inline(always)]
unsafe fn avx_select(mask: u32, a: __m256, b: __m256) -> __m256 {
    let bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    let m = _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(mask as i32), bits), bits);
    _mm256_blendv_ps(b, a, _mm256_castsi256_ps(m))
}

#[inline(always)]
unsafe fn avx512_select4(mask: u32, a: __m128, b: __m128) -> __m128 {
    _mm_mask_blend_ps(mask as __mmask8, b, a)
}

#[inline(always)]
unsafe fn avx512_select8(mask: u32, a: __m256, b: __m256) -> __m256 {
    _mm256_mask_blend_ps(mask as __mmask8, b, a)
}

/// SSE has one instruction per predicate rather than an immediate; these are the four used.
#[inline(always)]
unsafe fn sse_cmp<const P: i32>(a: __m128, b: __m128) -> u32 {
    let m = match P {
        _CMP_LE_OQ => _mm_cmple_ps(a, b),
        _CMP_LT_OQ => _mm_cmplt_ps(a, b),
        _CMP_EQ_OQ => _mm_cmpeq_ps(a, b),
        _ => _mm_cmpneq_ps(a, b),
    };
    _mm_movemask_ps(m) as u32
}

#[inline(always)]
unsafe fn avx_cmp<const P: i32>(a: __m256, b: __m256) -> u32 {
    _mm256_movemask_ps(_mm256_cmp_ps::<P>(a, b)) as u32
}

#[inline(always)]
unsafe fn avx512_cmp4<const P: i32>(a: __m128, b: __m128) -> u32 {
    _mm_cmp_ps_mask::<P>(a, b) as u32
}

#[inline(always)]
unsafe fn avx512_cmp8<const P: i32>(a: __m256, b: __m256) -> u32 {
    _mm256_cmp_ps_mask::<P>(a, b) as u32
}

impl Simd<4> for Sse4 {
    register_ops!(
        4,
        __m128,
        _mm_loadu_ps,
        _mm_storeu_ps,
        _mm_set1_ps,
        _mm_add_ps,
        _mm_sub_ps,
        _mm_mul_ps,
        _mm_div_ps,
        _mm_min_ps,
        _mm_max_ps,
        _mm_sqrt_ps,
        sse_cmp,
        sse_select
    );
}

impl Simd<4> for Avx512x4 {
    register_ops!(
        4,
        __m128,
        _mm_loadu_ps,
        _mm_storeu_ps,
        _mm_set1_ps,
        _mm_add_ps,
        _mm_sub_ps,
        _mm_mul_ps,
        _mm_div_ps,
        _mm_min_ps,
        _mm_max_ps,
        _mm_sqrt_ps,
        avx512_cmp4,
        avx512_select4
    );
}

impl Simd<8> for Avx8 {
    register_ops!(
        8,
        __m256,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        _mm256_set1_ps,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps,
        _mm256_min_ps,
        _mm256_max_ps,
        _mm256_sqrt_ps,
        avx_cmp,
        avx_select
    );
}

impl Simd<8> for Avx512x8 {
    register_ops!(
        8,
        __m256,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        _mm256_set1_ps,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps,
        _mm256_min_ps,
        _mm256_max_ps,
        _mm256_sqrt_ps,
        avx512_cmp8,
        avx512_select8
    );
}

/// Eight lanes as two SSE registers, for the SSE path of 8-wide nodes.
type Pair = (__m128, __m128);

/// Arithmetic on both halves.
macro_rules! pair_ops {
    ($($name:ident $op:ident),*) => {$(
        #[inline(always)]
        unsafe fn $name(a: Pair, b: Pair) -> Pair {
            ($op(a.0, b.0), $op(a.1, b.1))
        }
    )*};
}

/// Comparisons of both halves into one 8-bit mask.
macro_rules! pair_cmps {
    ($($name:ident $pred:ident),*) => {$(
        #[inline(always)]
        unsafe fn $name(a: Pair, b: Pair) -> u32 {
            pair_cmp::<$pred>(a, b)
        }
    )*};
}

#[inline(always)]
unsafe fn pair_cmp<const P: i32>(a: Pair, b: Pair) -> u32 {
    sse_cmp::<P>(a.0, b.0) | (sse_cmp::<P>(a.1, b.1) << 4)
}

impl Simd<8> for SsePair {
    type F = Pair;
    #[inline(always)]
    unsafe fn splat(x: f32) -> Pair {
        (_mm_set1_ps(x), _mm_set1_ps(x))
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; 8]) -> Pair {
        (_mm_loadu_ps(a.as_ptr()), _mm_loadu_ps(a.as_ptr().add(4)))
    }
    #[inline(always)]
    unsafe fn store(v: Pair) -> [f32; 8] {
        let mut out = [0.0; 8];
        _mm_storeu_ps(out.as_mut_ptr(), v.0);
        _mm_storeu_ps(out.as_mut_ptr().add(4), v.1);
        out
    }
    pair_ops!(add _mm_add_ps, sub _mm_sub_ps, mul _mm_mul_ps, div _mm_div_ps, min _mm_min_ps, max _mm_max_ps);
    #[inline(always)]
    unsafe fn sqrt(a: Pair) -> Pair {
        (_mm_sqrt_ps(a.0), _mm_sqrt_ps(a.1))
    }
    pair_cmps!(le _CMP_LE_OQ, lt _CMP_LT_OQ, eq _CMP_EQ_OQ, ne _CMP_NEQ_UQ);
    #[inline(always)]
    unsafe fn select(mask: u32, a: Pair, b: Pair) -> Pair {
        (sse_select(mask, a.0, b.0), sse_select(mask >> 4, a.1, b.1))
    }
}
