//! The wide traversal's stack: a buffer sized once per ray from the tree's depth, so that pushes and
//! pops need no capacity check and the length lives in a register (the generic [`InlineStack`], which
//! checks, is about a sixth of the instructions of an occlusion ray on crytek_sponza).
//!
//! [`InlineStack`]: crate::query::InlineStack

use std::marker::PhantomData;
use std::mem::MaybeUninit;

use crate::query::Entry;

/// Entries held without allocating: enough for a BVH8 of depth 18 or a BVH4 of depth 42.
const INLINE: usize = 128;

/// A stack over a buffer that holds every entry the traversal can push.
pub(super) struct WideStack<'a> {
    base: *mut Entry,
    len: usize,
    #[cfg(debug_assertions)]
    capacity: usize,
    _buffer: PhantomData<&'a mut [MaybeUninit<Entry>]>,
}

impl WideStack<'_> {
    /// Pushes `e`.
    ///
    /// # Safety
    /// The stack must hold fewer entries than the `needed` it was made with.
    #[inline(always)]
    pub unsafe fn push(&mut self, e: Entry) {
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
    pub unsafe fn push_if(&mut self, e: Entry, keep: bool) {
        #[cfg(debug_assertions)]
        assert!(self.len < self.capacity, "wide traversal stack overflow");
        self.base.add(self.len).write(e);
        self.len += keep as usize;
    }

    #[inline(always)]
    pub fn pop(&mut self) -> Option<Entry> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: every position below the old length was written by `push`.
        Some(unsafe { self.base.add(self.len).read() })
    }

    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Sorts the entries from position `from` to the top by decreasing `t_near`, so the nearest pops
    /// first (insertion sort: a wide node pushes at most a few).
    #[inline(always)]
    pub fn sort_top_nearest_last(&mut self, from: usize) {
        debug_assert!(from <= self.len);
        for i in from + 1..self.len {
            // SAFETY: the entries `from .. len` were written by `push`.
            unsafe {
                let e = self.base.add(i).read();
                let mut j = i;
                while j > from && (*self.base.add(j - 1)).t_near < e.t_near {
                    self.base.add(j).write(self.base.add(j - 1).read());
                    j -= 1;
                }
                self.base.add(j).write(e);
            }
        }
    }
}

/// `entries` in the order [`WideStack::sort_top_nearest_last`] pops them when they are pushed in
/// reverse (nearest first; equal distances in the given order): a stable bubble sort, whose fixed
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

impl<'a> WideStack<'a> {
    /// An empty stack over `buffer`, for a caller that cannot pass its work as a closure (a closure
    /// does not inherit the caller's `#[target_feature]`s, so its SIMD intrinsics would not inline).
    #[inline(always)]
    pub fn over(buffer: &'a mut [MaybeUninit<Entry>]) -> Self {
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
    use super::*;

    fn entry(node: u32, t_near: f32) -> Entry {
        Entry {
            node,
            count: 0,
            t_near,
        }
    }

    #[test]
    fn pops_in_reverse_and_sorts_the_top_nearest_last() {
        for needed in [4, INLINE + 10] {
            with_stack(needed, |s| {
                // SAFETY: four pushes into a stack of at least four.
                unsafe {
                    s.push(entry(0, 0.5));
                    s.push(entry(1, 3.0));
                    s.push(entry(2, 1.0));
                    s.push(entry(3, 2.0));
                }
                s.sort_top_nearest_last(1);
                let order: Vec<u32> = std::iter::from_fn(|| s.pop()).map(|e| e.node).collect();
                assert_eq!(order, [2, 3, 1, 0]);
                assert_eq!(s.len(), 0);
            });
        }
    }

    /// Pushing entries and sorting the top, then popping, gives the order `nearest_first` gives for
    /// the entries reversed, ties included (distances from a set of four, so ties are common).
    #[test]
    fn nearest_first_pops_as_the_stack_sort_does() {
        let mut rng = crate::test_rng::TestRng(11);
        for _ in 0..2000 {
            let pushed: [Entry; 3] =
                std::array::from_fn(|i| entry(i as u32, (rng.next_u64() % 4) as f32));
            let popped: Vec<u32> = with_stack(4, |s| {
                // SAFETY: three pushes into a stack of four.
                unsafe { pushed.iter().for_each(|&e| s.push(e)) };
                s.sort_top_nearest_last(0);
                std::iter::from_fn(|| s.pop()).map(|e| e.node).collect()
            });
            let mut reversed = pushed;
            reversed.reverse();
            let ordered = nearest_first(reversed).map(|e| e.node);
            assert_eq!(popped, ordered, "{:?}", pushed.map(|e| e.t_near));
        }
    }
}
