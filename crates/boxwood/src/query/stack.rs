//! The traversal stack: on the machine stack for ordinary trees, on the heap for very deep ones.

/// Entries a traversal stack holds without allocating. A tree of depth `d` needs at most `d` entries.
const INLINE_CAPACITY: usize = 64;

/// A node still to visit and the distance at which the ray enters its box. Layouts that store leaves in
/// their parents push leaves too: `count > 0` marks a leaf over slots `node .. node + count`.
#[derive(Clone, Copy, Default)]
pub(crate) struct Entry {
    pub node: u32,
    pub count: u32,
    pub t_near: f32,
}

/// A fixed-capacity stack sized from the tree depth, so a push can never overflow and no tree is too
/// deep: trees deeper than [`INLINE_CAPACITY`] get a heap buffer of their depth.
///
/// Near-first traversal pushes at most one entry per level, so `depth` entries suffice; the buffer holds
/// `depth + 1` so that [`TraversalStack::push_if`] can always write.
pub(crate) struct TraversalStack {
    inline: [Entry; INLINE_CAPACITY],
    heap: Vec<Entry>,
    len: usize,
}

impl TraversalStack {
    #[inline(always)]
    pub fn new(depth: u32) -> Self {
        let needed = depth as usize + 2;
        Self {
            inline: [Entry::default(); INLINE_CAPACITY],
            heap: if needed > INLINE_CAPACITY {
                vec![Entry::default(); needed]
            } else {
                Vec::new()
            },
            len: 0,
        }
    }

    #[inline(always)]
    fn buffer(&mut self) -> &mut [Entry] {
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
        self.buffer()[len] = e;
        self.len += keep as usize;
    }

    #[inline(always)]
    pub fn pop(&mut self) -> Option<Entry> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        let len = self.len;
        Some(self.buffer()[len])
    }
}
