//! The one place that knows whether rayon is compiled in.

/// Runs both closures, in parallel when the `parallel` feature is on.
pub(crate) fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    #[cfg(feature = "parallel")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "parallel"))]
    {
        (a(), b())
    }
}

/// Runs `f` on a thread of the pool when the `parallel` feature is on (at once, on a thread that is
/// one already). Each parallel pass started from outside the pool hands its work over and waits to
/// be woken again; inside `f` they start and end without that.
pub(crate) fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "parallel")]
    {
        rayon::scope(|_| f())
    }
    #[cfg(not(feature = "parallel"))]
    {
        f()
    }
}

/// `f` over consecutive chunks of `items`, in parallel when the `parallel` feature is on; the results
/// come back in chunk order either way.
pub(crate) fn map_chunks<T, R, F>(items: &[T], chunk: usize, f: F) -> Vec<R>
where
    T: Sync,
    R: Send,
    F: Fn(&[T]) -> R + Sync + Send,
{
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_chunks(chunk.max(1)).map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        items.chunks(chunk.max(1)).map(f).collect()
    }
}

/// `out[i] = f(&items[i])` for every item; in parallel, `chunk` items at a time, when the `parallel`
/// feature is on.
///
/// # Panics
/// When `out` and `items` differ in length.
pub(crate) fn map_into<T: Sync, R: Send>(
    items: &[T],
    out: &mut [R],
    chunk: usize,
    f: impl Fn(&T) -> R + Sync,
) {
    assert_eq!(items.len(), out.len(), "one output per input");
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        out.par_iter_mut()
            .zip(items.par_iter())
            .with_min_len(chunk)
            .for_each(|(o, item)| *o = f(item));
    }
    #[cfg(not(feature = "parallel"))]
    {
        let _ = chunk;
        out.iter_mut().zip(items).for_each(|(o, item)| *o = f(item));
    }
}

/// `f(i)` for every `i` in `0..len`, in order; in parallel, at least `min_len` indices at a time,
/// when the `parallel` feature is on.
pub(crate) fn map_indices<R: Send>(
    len: usize,
    min_len: usize,
    f: impl Fn(usize) -> R + Sync + Send,
) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        (0..len)
            .into_par_iter()
            .with_min_len(min_len.max(1))
            .map(f)
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        let _ = min_len;
        (0..len).map(f).collect()
    }
}

/// Sorts `items`, not stably; in parallel when the `parallel` feature is on.
pub(crate) fn sort_unstable<T: Ord + Send>(items: &mut [T]) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_sort_unstable();
    }
    #[cfg(not(feature = "parallel"))]
    {
        items.sort_unstable();
    }
}

/// `f` of every item, in order; in parallel when the `parallel` feature is on. Each result depends only
/// on its item, so the output does not depend on the thread count.
pub(crate) fn map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        // Chunks of a few hundred queries amortise the scheduling.
        items.par_iter().with_min_len(256).map(&f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        items.iter().map(f).collect()
    }
}

/// `f(k, chunk)` for the `k`-th consecutive chunk of `chunk` items (the last may be shorter), in
/// parallel when the `parallel` feature is on; the results come back in chunk order either way.
pub(crate) fn map_chunks_mut<T: Send, R: Send>(
    items: &mut [T],
    chunk: usize,
    f: impl Fn(usize, &mut [T]) -> R + Sync + Send,
) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items
            .par_chunks_mut(chunk.max(1))
            .enumerate()
            .map(|(k, c)| f(k, c))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        items
            .chunks_mut(chunk.max(1))
            .enumerate()
            .map(|(k, c)| f(k, c))
            .collect()
    }
}

/// `f(k, chunk)` for the `k`-th consecutive chunk of `chunk` items (the last may be shorter), in
/// parallel when the `parallel` feature is on.
pub(crate) fn for_each_chunk_mut<T: Send>(
    items: &mut [T],
    chunk: usize,
    f: impl Fn(usize, &mut [T]) + Sync + Send,
) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items
            .par_chunks_mut(chunk.max(1))
            .enumerate()
            .for_each(|(k, c)| f(k, c));
    }
    #[cfg(not(feature = "parallel"))]
    {
        items
            .chunks_mut(chunk.max(1))
            .enumerate()
            .for_each(|(k, c)| f(k, c));
    }
}

/// [`map_chunks_mut`] over two slices at once, cut at the same places (`b` at least as long as `a`):
/// `f(k, a_chunk, b_chunk)`.
pub(crate) fn map_chunk_pairs_mut<A: Send, B: Send, R: Send>(
    a: &mut [A],
    b: &mut [B],
    chunk: usize,
    f: impl Fn(usize, &mut [A], &mut [B]) -> R + Sync + Send,
) -> Vec<R> {
    let chunk = chunk.max(1);
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .enumerate()
            .map(|(k, (a, b))| f(k, a, b))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        a.chunks_mut(chunk)
            .zip(b.chunks_mut(chunk))
            .enumerate()
            .map(|(k, (a, b))| f(k, a, b))
            .collect()
    }
}
