//! The wide traversal's stack: a buffer sized once per ray from the tree's depth, so that pushes and
//! pops need no capacity check and the length lives in a register (the generic [`InlineStack`], which
//! checks, is about a sixth of the instructions of an occlusion ray on crytek_sponza).
//!
//! [`InlineStack`]: crate::query::InlineStack

use std::marker::PhantomData;
use std::mem::MaybeUninit;

use super::lanes::Simd;
use crate::query::Entry;

/// Entries held without allocating: enough for a BVH8 of depth 18 or a BVH4 of depth 42.
pub(super) const INLINE: usize = 128;

/// A stack over a buffer that holds every entry the traversal can push.
pub(super) struct WideStack<'a, T = Entry> {
    base: *mut T,
    len: usize,
    #[cfg(debug_assertions)]
    capacity: usize,
    _buffer: PhantomData<&'a mut [MaybeUninit<T>]>,
}

impl<T> WideStack<'_, T> {
    /// Pushes `e`.
    ///
    /// # Safety
    /// The stack must hold fewer entries than the `needed` it was made with.
    #[inline(always)]
    pub unsafe fn push(&mut self, e: T) {
        #[cfg(debug_assertions)]
        assert!(self.len < self.capacity, "wide traversal stack overflow");
        self.base.add(self.len).write(e);
        self.len += 1;
    }

    /// Pushes `e` when `keep` holds, without a branch: the entry is written either way.
    ///
    /// # Safety
    /// The stack must hold fewer entries than the `needed` it was made with.
    #[inline(always)]
    pub unsafe fn push_if(&mut self, e: T, keep: bool) {
        #[cfg(debug_assertions)]
        assert!(self.len < self.capacity, "wide traversal stack overflow");
        self.base.add(self.len).write(e);
        self.len += keep as usize;
    }

    #[inline(always)]
    pub fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: every position below the old length was written by `push`.
        Some(unsafe { self.base.add(self.len).read() })
    }

    /// Pushes the entries of the lanes in `hits` (`entry(lane)`, whose distance is `t[lane]`, the
    /// value of that lane of `t_lanes`) so that they pop nearest first, equal distances the higher lane
    /// first: the order that pushing them in lane order and sorting the top by decreasing distance
    /// with a stable sort gives. Each entry is written straight to its place, the number of the others
    /// that lie farther (or as far, in a lower lane), so no branch depends on the distances (the
    /// insertion sort this replaces mispredicted about two branches per closest-hit ray on
    /// crytek_sponza).
    ///
    /// # Safety
    /// The CPU must support `S`; the stack must have room for `hits.count_ones()` entries more.
    #[inline(always)]
    pub unsafe fn push_nearest_last<S: Simd<W>, const W: usize>(
        &mut self,
        hits: u32,
        t_lanes: S::F,
        t: &[f32; W],
        mut entry: impl FnMut(u32) -> T,
    ) {
        #[cfg(debug_assertions)]
        assert!(self.len + hits.count_ones() as usize <= self.capacity);
        let mut rest = hits;
        while rest != 0 {
            let lane = rest.trailing_zeros();
            let here = S::splat(t[lane as usize]);
            let farther = S::lt(here, t_lanes) | (S::eq(here, t_lanes) & ((1 << lane) - 1));
            let place = self.len + (farther & hits).count_ones() as usize;
            self.base.add(place).write(entry(lane));
            rest &= rest - 1;
        }
        self.len += hits.count_ones() as usize;
    }
}

/// `entries` in the order [`WideStack::push_nearest_last`] pops them when they are given in reverse
/// lane order (nearest first; equal distances in the given order): a stable bubble sort, whose fixed
/// compare-and-swaps stay in registers for a handful of entries.
#[inline(always)]
pub(super) fn nearest_first<const N: usize>(mut entries: [Entry; N]) -> [Entry; N] {
    for pass in 1..N {
        for i in 0..N - pass {
            if entries[i + 1].t_near < entries[i].t_near {
                entries.swap(i, i + 1);
            }
        }
    }
    entries
}

/// Runs `f` with an empty stack that holds `needed` entries: on the machine stack when they fit (the
/// buffer left uninitialised: kilobytes to clear for every ray otherwise), else on the heap.
#[inline(always)]
pub(super) fn with_stack<R>(needed: usize, f: impl FnOnce(&mut WideStack<'_>) -> R) -> R {
    let mut inline = [const { MaybeUninit::<Entry>::uninit() }; INLINE];
    // Made only for a deep tree: an empty `Vec` made and dropped for every ray costs a dozen
    // instructions, a value made in one branch only a flag.
    let mut heap;
    let buffer: &mut [MaybeUninit<Entry>] = if needed <= INLINE {
        &mut inline
    } else {
        heap = vec![MaybeUninit::uninit(); needed];
        &mut heap
    };
    f(&mut WideStack::over(buffer))
}

/// An uninitialised buffer for `needed` entries: `inline` when they fit, else `heap`, grown to that
/// size. For a caller that cannot use [`with_stack`] (see [`WideStack::over`]).
#[inline(always)]
pub(super) fn stack_buffer<'a, T>(
    needed: usize,
    inline: &'a mut [MaybeUninit<T>],
    heap: &'a mut Vec<MaybeUninit<T>>,
) -> &'a mut [MaybeUninit<T>] {
    if needed <= inline.len() {
        inline
    } else {
        heap.resize_with(needed, MaybeUninit::uninit);
        heap
    }
}

impl<'a, T> WideStack<'a, T> {
    /// An empty stack over `buffer`, for a caller that cannot pass its work as a closure (a closure
    /// does not inherit the caller's `#[target_feature]`s, so its SIMD intrinsics would not inline).
    #[inline(always)]
    pub fn over(buffer: &'a mut [MaybeUninit<T>]) -> Self {
        WideStack {
            base: buffer.as_mut_ptr().cast(),
            len: 0,
            #[cfg(debug_assertions)]
            capacity: buffer.len(),
            _buffer: PhantomData,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::lanes::Scalar;
    use super::*;

    fn entry(node: u32, t_near: f32) -> Entry {
        Entry {
            node,
            count: 0,
            t_near,
        }
    }

    #[test]
    fn a_deep_tree_gets_a_heap_buffer_that_holds_every_entry() {
        for needed in [1, INLINE, INLINE + 1, 10 * INLINE] {
            let mut inline = [const { MaybeUninit::<(u64, f32)>::uninit() }; INLINE];
            let mut heap = Vec::new();
            let buffer = stack_buffer(needed, &mut inline, &mut heap);
            assert!(buffer.len() >= needed);
            let mut stack = WideStack::over(buffer);
            for i in 0..needed {
                // SAFETY: the buffer holds `needed` entries.
                unsafe { stack.push((i as u64, i as f32)) };
            }
            for i in (0..needed).rev() {
                assert_eq!(stack.pop(), Some((i as u64, i as f32)));
            }
            assert_eq!(stack.pop(), None);
            assert_eq!(heap.len(), if needed > INLINE { needed } else { 0 });
        }
    }

    /// The entries of `lanes` (distances `t`) pushed by `push_nearest_last` onto a stack of `needed`
    /// entries holding one already, then popped: their nodes, and the one below them.
    fn popped_from(needed: usize, t: [f32; 8], lanes: u32) -> Vec<u32> {
        with_stack(needed, |s| {
            // SAFETY: the scalar lanes run anywhere; at most nine entries in a stack of nine.
            unsafe {
                s.push(entry(99, 0.0));
                s.push_nearest_last::<Scalar, 8>(lanes, t, &t, |lane| {
                    entry(lane, t[lane as usize])
                });
            }
            std::iter::from_fn(|| s.pop()).map(|e| e.node).collect()
        })
    }

    fn pushed_and_popped(t: [f32; 8], lanes: u32) -> Vec<u32> {
        popped_from(9, t, lanes)
    }

    #[test]
    fn pushes_nearest_last_as_a_stable_sort_would() {
        // On the machine stack and, for a stack too deep for it, on the heap.
        for needed in [9, INLINE + 10] {
            assert_eq!(
                popped_from(needed, [0.5, 3.0, 1.0, 2.0, 9.0, 9.0, 9.0, 9.0], 0b1111),
                [0, 2, 3, 1, 99]
            );
        }
        // Random distances from a set of four (ties are common) on random lanes, against pushing in
        // lane order and a stable sort by decreasing distance.
        let mut rng = crate::test_rng::TestRng(5);
        for _ in 0..5000 {
            let t: [f32; 8] = std::array::from_fn(|_| (rng.next_u64() % 4) as f32);
            let lanes = (rng.next_u64() % 256) as u32;
            let mut expected: Vec<u32> = (0..8).filter(|l| lanes & (1 << l) != 0).collect();
            expected.sort_by(|&a, &b| t[b as usize].total_cmp(&t[a as usize]));
            expected.reverse();
            expected.push(99);
            assert_eq!(pushed_and_popped(t, lanes), expected, "{t:?} {lanes:#b}");
        }
    }

    /// `nearest_first` of three entries in reverse lane order gives the order `push_nearest_last`
    /// pops them in, ties included.
    #[test]
    fn nearest_first_pops_as_the_stack_does() {
        let mut rng = crate::test_rng::TestRng(11);
        for _ in 0..2000 {
            let mut t = [9.0; 8];
            for d in &mut t[..3] {
                *d = (rng.next_u64() % 4) as f32;
            }
            let popped = pushed_and_popped(t, 0b111);
            let reversed = [2, 1, 0].map(|lane| entry(lane, t[lane as usize]));
            let ordered = nearest_first(reversed).map(|e| e.node);
            assert_eq!(popped[..3], ordered, "{t:?}");
        }
    }
}
