//! The traversal stack: on the machine stack for ordinary trees, on the heap for very deep ones.

use std::mem::MaybeUninit;

/// Entries the binary traversals' stack holds without allocating. A tree of depth `d` needs at most `d`
/// entries.
const INLINE_CAPACITY: usize = 64;

/// The binary traversals' stack.
pub(crate) type TraversalStack = InlineStack<INLINE_CAPACITY>;

/// A node still to visit and the distance at which the ray enters its box. Layouts that store leaves in
/// their parents push leaves too: `count > 0` marks a leaf over slots `node .. node + count`.
#[derive(Clone, Copy, Default)]
pub(crate) struct Entry {
    pub node: u32,
    pub count: u32,
    pub t_near: f32,
}

/// A fixed-capacity stack sized from what the tree can need, so a push can never overflow and no tree
/// is too deep: trees needing more than `N` entries get a heap buffer of that size. The inline buffer is
/// left uninitialised (a wide traversal's buffer is kilobytes, too much to clear for every ray).
///
/// Binary near-first traversal pushes at most one entry per level, so `depth` entries suffice; the
/// buffer holds `depth + 1` so that [`InlineStack::push_if`] can always write.
pub(crate) struct InlineStack<const N: usize> {
    inline: [MaybeUninit<Entry>; N],
    heap: Vec<MaybeUninit<Entry>>,
    len: usize,
}

impl<const N: usize> InlineStack<N> {
    /// A stack for a binary tree of `depth`.
    #[inline(always)]
    pub fn new(depth: u32) -> Self {
        Self::with_capacity(depth as usize + 2)
    }

    /// A stack that holds `needed` entries.
    #[inline(always)]
    pub fn with_capacity(needed: usize) -> Self {
        Self {
            inline: [const { MaybeUninit::uninit() }; N],
            heap: if needed > N {
                vec![MaybeUninit::uninit(); needed]
            } else {
                Vec::new()
            },
            len: 0,
        }
    }

    #[inline(always)]
    fn buffer(&mut self) -> &mut [MaybeUninit<Entry>] {
        if self.heap.is_empty() {
            &mut self.inline
        } else {
            &mut self.heap
        }
    }

    /// Pushes `e` when `keep` holds, without a branch: the entry is always written (there is room for
    /// one more than the tree depth) and the length grows by `keep`.
    #[inline(always)]
    pub fn push_if(&mut self, e: Entry, keep: bool) {
        let len = self.len;
        self.buffer()[len] = MaybeUninit::new(e);
        self.len += keep as usize;
    }

    #[inline(always)]
    pub fn pop(&mut self) -> Option<Entry> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        let len = self.len;
        // SAFETY: every position below the old length was written by `push_if` before it counted.
        Some(unsafe { self.buffer()[len].assume_init() })
    }
}
