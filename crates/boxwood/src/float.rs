//! Float helpers with the NaN behaviour of the SSE `maxss`/`minss` instructions.

/// `max(a, b)` that returns `b` when `a` is NaN: one `maxss` instruction, unlike `f32::max`, and the
/// same answer as `_mm_max_ps(a, b)` lane by lane.
#[inline(always)]
pub(crate) fn max_num(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// `min(a, b)` that returns `b` when `a` is NaN: one `minss` instruction.
#[inline(always)]
pub(crate) fn min_num(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}
