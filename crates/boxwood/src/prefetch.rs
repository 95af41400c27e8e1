//! Asking for memory ahead of use, where a traversal knows what it reads next well before it reads it.

/// Asks for every cache line of `items[i]`: a no-op out of range and on other architectures.
#[inline(always)]
pub(crate) fn prefetch<T>(items: &[T], i: usize) {
    if let Some(item) = items.get(i) {
        prefetch_at(item);
    }
}

/// Asks for every cache line of the `T` at `at`, without a check: a prefetch never faults, so the address
/// may lie anywhere (callers that know their index is valid save the bounds check). A no-op on other
/// architectures.
#[inline(always)]
pub(crate) fn prefetch_at<T>(at: *const T) {
    #[cfg(target_arch = "x86_64")]
    {
        let start = at.cast::<i8>();
        for offset in (0..std::mem::size_of::<T>()).step_by(64) {
            // SAFETY: a prefetch never faults, whatever the address.
            unsafe {
                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                    start.wrapping_add(offset),
                )
            };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = at;
}
