//! Stable radix sort of codes, giving the permutation that sorts them.
//!
//! 8 bits a digit, starting at the highest bit that varies. The first pass runs over the whole array
//! in parallel chunks: each chunk orders its own codes by the top digit into its own part of a scratch
//! array, so no two threads write the same slice. Each of the up to 256 buckets (in parallel with the
//! `parallel` feature) then takes its pieces from every chunk, in chunk order, which keeps the input
//! order of equal codes, and sorts them by the next three digits least-significant first
//! ([`Scratch::sort_below`]): the histograms of all three in one read, a digit the same for every code
//! of the bucket skipped, the passes on data that stays in cache. That leaves runs equal in the top 32
//! varying bits, mostly one or two codes long on a mesh, each finished by insertion sort, or by further
//! MSD passes where a run is long. Every step is stable, and the codes come in index order, so the
//! result is the unique order of `(code, index)` whatever the number of threads.
//!
//! Codes and indices are kept in two arrays (12 bytes a pair, not a padded 16-byte struct): the first
//! pass is bound by memory traffic, and on this kind of machine by the first touch of fresh pages.

const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;

/// Below this many codes insertion sort beats a histogram pass.
const SMALL: usize = 32;

/// Digits below the first pass's that the LSD passes within one of its buckets sort (see
/// [`Scratch::sort_below`]): with the first digit, the top 32 varying bits.
const WINDOW_DIGITS: usize = 3;
// `Scratch::sort_below` histograms the three digits by name.
const _: () = assert!(WINDOW_DIGITS == 3);

/// Codes per chunk of the first pass.
const CHUNK: usize = 1 << 16;

/// Sorts `codes` (the code of primitive `i` at `i`) in place, keeping the input order of equal codes,
/// and returns the primitive of each sorted position.
pub(crate) fn sort(codes: &mut [u64]) -> Vec<u32> {
    let n = codes.len();
    let mut indices = bytemuck::zeroed_vec::<u32>(n);
    let mut tmp_codes = bytemuck::zeroed_vec::<u64>(n);
    let mut tmp_indices = bytemuck::zeroed_vec::<u32>(n);
    let varying = varying_bits(codes);
    sort_into(
        codes,
        varying,
        &mut indices,
        &mut tmp_codes,
        &mut tmp_indices,
    );
    indices
}

/// The bits set in some code and clear in another.
pub(crate) fn varying_bits(codes: &[u64]) -> u64 {
    varying_of(&crate::parallel::map_chunks(codes, CHUNK, set_and_all_bits))
}

/// The bits set in some of `codes`, and those set in all.
pub(crate) fn set_and_all_bits(codes: &[u64]) -> (u64, u64) {
    codes
        .iter()
        .fold((0, u64::MAX), |(some, all), &x| (some | x, all & x))
}

/// The varying bits of the codes of several chunks, from their [`set_and_all_bits`].
pub(crate) fn varying_of(chunks: &[(u64, u64)]) -> u64 {
    let (some, all) = chunks
        .iter()
        .fold((0, u64::MAX), |(some, all), &(s, a)| (some | s, all & a));
    some & !all
}

/// [`sort`] with the primitive of each sorted position written into `indices`, and the scratch arrays
/// the caller's (all four of the same length; the contents of `indices` and the scratch do not matter).
/// `varying` must be the codes' [`varying_bits`] (which the caller may have found on the way).
pub(crate) fn sort_into(
    codes: &mut [u64],
    varying: u64,
    indices: &mut [u32],
    tmp_codes: &mut [u64],
    tmp_indices: &mut [u32],
) {
    let n = codes.len();
    assert!(
        indices.len() == n && tmp_codes.len() == n && tmp_indices.len() == n,
        "one index and one scratch slot per code"
    );
    if n <= CHUNK {
        for (k, i) in indices.iter_mut().enumerate() {
            *i = k as u32;
        }
        msd(codes, indices, tmp_codes, tmp_indices);
        return;
    }
    debug_assert_eq!(varying, varying_bits(codes));
    if varying == 0 {
        // All codes equal: already in order.
        crate::parallel::for_each_chunk_mut(indices, CHUNK, |c, chunk| {
            for (k, i) in chunk.iter_mut().enumerate() {
                *i = (c * CHUNK + k) as u32;
            }
        });
        return;
    }
    let shift = top_digit(varying);
    // First pass: every chunk ordered by the top digit within its own part of the scratch arrays.
    let chunk_hists = chunk_pass(codes, tmp_codes, tmp_indices, shift);
    // Where each chunk's piece of each bucket starts in the scratch arrays.
    let mut pieces: Vec<[u32; BUCKETS]> = Vec::with_capacity(chunk_hists.len());
    let mut totals = [0usize; BUCKETS];
    for (c, hist) in chunk_hists.iter().enumerate() {
        let mut start = [0u32; BUCKETS];
        let mut at = (c * CHUNK) as u32;
        for b in 0..BUCKETS {
            start[b] = at;
            at += hist[b];
            totals[b] += hist[b] as usize;
        }
        pieces.push(start);
    }
    // Each bucket's final slices of `codes` and `indices`.
    let mut buckets = Vec::with_capacity(BUCKETS);
    let (mut rest_codes, mut rest_indices) = (codes, indices);
    for (b, &total) in totals.iter().enumerate() {
        let (bc, tc) = std::mem::take(&mut rest_codes).split_at_mut(total);
        let (bi, ti) = std::mem::take(&mut rest_indices).split_at_mut(total);
        if total > 0 {
            buckets.push((b, bc, bi));
        }
        rest_codes = tc;
        rest_indices = ti;
    }
    let (tmp_codes, tmp_indices) = (&*tmp_codes, &*tmp_indices);
    let finish = |scratch: &mut Scratch, (b, bc, bi): (usize, &mut [u64], &mut [u32])| {
        // The bucket's pieces, one per chunk, in chunk order: the input order of equal codes.
        let pieces = || {
            chunk_hists.iter().zip(&pieces).map(|(hist, start)| {
                let (s, len) = (start[b] as usize, hist[b] as usize);
                (&tmp_codes[s..s + len], &tmp_indices[s..s + len])
            })
        };
        if bc.len() <= SMALL || shift < DIGIT_BITS {
            concatenate(pieces(), bc, bi);
            scratch.sort(bc, bi);
            return;
        }
        scratch.sort_below(pieces(), shift, bc, bi);
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        buckets
            .into_par_iter()
            .for_each_init(Scratch::default, finish);
    }
    #[cfg(not(feature = "parallel"))]
    {
        let mut scratch = Scratch::default();
        buckets.into_iter().for_each(|b| finish(&mut scratch, b));
    }
}

/// The shift of the 8-bit digit that ends at the highest bit set in `varying`.
fn top_digit(varying: u64) -> u32 {
    (64 - varying.leading_zeros()).saturating_sub(DIGIT_BITS)
}

#[inline(always)]
fn digit(code: u64, shift: u32) -> usize {
    ((code >> shift) as usize) & (BUCKETS - 1)
}

/// Orders every chunk of `codes` by the digit at `shift` into the same chunk of the scratch arrays
/// (indices global), stably, and returns each chunk's histogram.
fn chunk_pass(
    codes: &[u64],
    tmp_codes: &mut [u64],
    tmp_indices: &mut [u32],
    shift: u32,
) -> Vec<[u32; BUCKETS]> {
    let one = |c: usize, src: &[u64], dst: &mut [u64], dst_indices: &mut [u32]| {
        let mut hist = [0u32; BUCKETS];
        for &x in src {
            hist[digit(x, shift)] += 1;
        }
        let mut offsets = exclusive_sums(&hist);
        let base = (c * CHUNK) as u32;
        for (k, &x) in src.iter().enumerate() {
            let o = &mut offsets[digit(x, shift)];
            dst[*o as usize] = x;
            dst_indices[*o as usize] = base + k as u32;
            *o += 1;
        }
        hist
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        codes
            .par_chunks(CHUNK)
            .zip(tmp_codes.par_chunks_mut(CHUNK))
            .zip(tmp_indices.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((src, dst), di))| one(c, src, dst, di))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        codes
            .chunks(CHUNK)
            .zip(tmp_codes.chunks_mut(CHUNK))
            .zip(tmp_indices.chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((src, dst), di))| one(c, src, dst, di))
            .collect()
    }
}

/// Orders the pairs of `pieces` (slices of codes and their indices, taken in turn) by the digit at
/// `shift` into `out_codes, out_indices`, stably, and returns the histogram of that digit.
fn distribute<'a>(
    pieces: impl Iterator<Item = (&'a [u64], &'a [u32])> + Clone,
    shift: u32,
    out_codes: &mut [u64],
    out_indices: &mut [u32],
) -> [u32; BUCKETS] {
    let mut hist = [0u32; BUCKETS];
    for (codes, _) in pieces.clone() {
        for &x in codes {
            hist[digit(x, shift)] += 1;
        }
    }
    scatter(pieces, shift, &hist, out_codes, out_indices);
    hist
}

/// [`distribute`] with the histogram `hist` of the digit already known.
fn scatter<'a>(
    pieces: impl Iterator<Item = (&'a [u64], &'a [u32])>,
    shift: u32,
    hist: &[u32; BUCKETS],
    out_codes: &mut [u64],
    out_indices: &mut [u32],
) {
    let mut offsets = exclusive_sums(hist);
    for (codes, indices) in pieces {
        for (&x, &i) in codes.iter().zip(indices) {
            let o = &mut offsets[digit(x, shift)];
            out_codes[*o as usize] = x;
            out_indices[*o as usize] = i;
            *o += 1;
        }
    }
}

/// The pairs of `pieces`, one after the other, into `out_codes, out_indices`.
fn concatenate<'a>(
    pieces: impl Iterator<Item = (&'a [u64], &'a [u32])>,
    out_codes: &mut [u64],
    out_indices: &mut [u32],
) {
    let mut at = 0;
    for (codes, indices) in pieces {
        out_codes[at..at + codes.len()].copy_from_slice(codes);
        out_indices[at..at + codes.len()].copy_from_slice(indices);
        at += codes.len();
    }
}

fn exclusive_sums(hist: &[u32; BUCKETS]) -> [u32; BUCKETS] {
    let mut offsets = [0u32; BUCKETS];
    let mut sum = 0;
    for (o, &c) in offsets.iter_mut().zip(hist) {
        *o = sum;
        sum += c;
    }
    offsets
}

/// One thread's scratch arrays for sorting buckets, reused from bucket to bucket.
#[derive(Default)]
struct Scratch {
    codes: Vec<u64>,
    indices: Vec<u32>,
}

impl Scratch {
    /// Sorts the pairs of `pieces` (in input order, every code equal in the bits from `top` up) into
    /// `codes, indices` (as long as all pieces together), stably.
    ///
    /// LSD passes over the [`WINDOW_DIGITS`] digits below `top` (histograms of all of them in one
    /// read, passes over a digit equal for every pair skipped), which leave the pairs in order but
    /// for runs equal in all those bits, in input order; each such run is then sorted on by its lower
    /// bits. A bucket of the first pass is small enough to stay in cache, and its runs are short.
    fn sort_below<'a>(
        &mut self,
        pieces: impl Iterator<Item = (&'a [u64], &'a [u32])> + Clone,
        top: u32,
        codes: &mut [u64],
        indices: &mut [u32],
    ) {
        let n = codes.len();
        let low = top.saturating_sub(WINDOW_DIGITS as u32 * DIGIT_BITS);
        let shifts: [u32; WINDOW_DIGITS] = std::array::from_fn(|k| low + k as u32 * DIGIT_BITS);
        let mut hists = [[0u32; BUCKETS]; WINDOW_DIGITS];
        let mut some_code = None;
        for (piece, _) in pieces.clone() {
            some_code = some_code.or(piece.first().copied());
            for &x in piece {
                // Constant shifts from `low`: fewer instructions than three variable ones.
                let window = x >> low;
                hists[0][digit(window, 0)] += 1;
                hists[1][digit(window, DIGIT_BITS)] += 1;
                hists[2][digit(window, 2 * DIGIT_BITS)] += 1;
            }
        }
        let Some(some_code) = some_code else {
            return;
        };
        let active: Vec<usize> = (0..WINDOW_DIGITS)
            .filter(|&k| hists[k][digit(some_code, shifts[k])] as usize != n)
            .collect();
        self.codes.resize(n, 0);
        self.indices.resize(n, 0);
        let (scratch_codes, scratch_indices) = (&mut self.codes[..n], &mut self.indices[..n]);
        // The passes alternate between the output and the scratch arrays, ending in the output.
        match active.split_first() {
            None => concatenate(pieces, codes, indices),
            Some((&first, rest)) => {
                let mut in_output = active.len() % 2 == 1;
                if in_output {
                    scatter(pieces, shifts[first], &hists[first], codes, indices);
                } else {
                    scatter(
                        pieces,
                        shifts[first],
                        &hists[first],
                        scratch_codes,
                        scratch_indices,
                    );
                }
                for &k in rest {
                    if in_output {
                        let src = std::iter::once((&*codes, &*indices));
                        scatter(src, shifts[k], &hists[k], scratch_codes, scratch_indices);
                    } else {
                        let src = std::iter::once((&*scratch_codes, &*scratch_indices));
                        scatter(src, shifts[k], &hists[k], codes, indices);
                    }
                    in_output = !in_output;
                }
            }
        }
        if low == 0 {
            return;
        }
        // The runs still equal from `low` up, each sorted on by the bits below.
        let mut start = 0;
        for k in 1..=n {
            if k == n || (codes[k] ^ codes[k - 1]) >> low != 0 {
                if k - start > 1 {
                    self.sort(&mut codes[start..k], &mut indices[start..k]);
                }
                start = k;
            }
        }
    }

    /// Sorts the pairs `(codes[k], indices[k])` by code, stably.
    fn sort(&mut self, codes: &mut [u64], indices: &mut [u32]) {
        if codes.len() <= SMALL {
            insertion_sort(codes, indices);
            return;
        }
        self.codes.resize(codes.len(), 0);
        self.indices.resize(codes.len(), 0);
        msd(
            codes,
            indices,
            &mut self.codes[..codes.len()],
            &mut self.indices[..codes.len()],
        );
    }
}

/// Stable MSD radix sort of the pairs in `codes, indices` (result in place), `scratch_*` of the same length.
fn msd(
    codes: &mut [u64],
    indices: &mut [u32],
    scratch_codes: &mut [u64],
    scratch_indices: &mut [u32],
) {
    let n = codes.len();
    if n <= SMALL {
        insertion_sort(codes, indices);
        return;
    }
    let first = codes[0];
    let varying = codes.iter().fold(0, |a, &x| a | (x ^ first));
    if varying == 0 {
        return; // equal codes stay in input order
    }
    let pairs = std::iter::once((&*codes, &*indices));
    let hist = distribute(pairs, top_digit(varying), scratch_codes, scratch_indices);
    // Each digit's run, sorted in the scratch arrays (the input arrays serve as its scratch), then copied back.
    let mut start = 0;
    for &count in &hist {
        let end = start + count as usize;
        if count > 1 {
            msd(
                &mut scratch_codes[start..end],
                &mut scratch_indices[start..end],
                &mut codes[start..end],
                &mut indices[start..end],
            );
        }
        start = end;
    }
    codes.copy_from_slice(scratch_codes);
    indices.copy_from_slice(scratch_indices);
}

/// Stable insertion sort of the pairs by code.
fn insertion_sort(codes: &mut [u64], indices: &mut [u32]) {
    for k in 1..codes.len() {
        let (c, i) = (codes[k], indices[k]);
        let mut j = k;
        while j > 0 && codes[j - 1] > c {
            codes[j] = codes[j - 1];
            indices[j] = indices[j - 1];
            j -= 1;
        }
        codes[j] = c;
        indices[j] = i;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(codes: Vec<u64>) {
        let mut expected: Vec<(u64, u32)> = codes
            .iter()
            .enumerate()
            .map(|(i, &c)| (c, i as u32))
            .collect();
        expected.sort_unstable(); // by (code, index): what stability must give
        let mut sorted = codes;
        let indices = sort(&mut sorted);
        let got: Vec<(u64, u32)> = sorted.into_iter().zip(indices).collect();
        assert_eq!(got, expected);
    }

    #[test]
    fn matches_sort_unstable() {
        let mut s = crate::test_rng::TestRng(7);
        for n in [
            0usize, 1, 2, 31, 32, 33, 255, 256, 257, 1000, 65_536, 65_537, 300_000,
        ] {
            check((0..n).map(|_| s.next_u64() >> 1).collect());
            // Many duplicates and few distinct digits.
            check((0..n).map(|_| s.next_u64() % 7).collect());
            check((0..n).map(|_| (s.next_u64() % 5) << 40).collect());
            check(vec![42; n]);
            check((0..n as u64).rev().collect());
            check((0..n).map(|_| s.next_u64()).collect()); // top bit too
                                                           // Long runs equal in the top 32 varying bits, which differ only below them.
            check(
                (0..n)
                    .map(|i| ((i as u64 % 3) << 61) | (s.next_u64() % 1000))
                    .collect(),
            );
            check(
                (0..n)
                    .map(|_| (s.next_u64() >> 1) & !((1 << 28) - 1) | (s.next_u64() % 4) << 20)
                    .collect(),
            );
            // One huge bucket and a few stragglers: skewed input.
            check(
                (0..n)
                    .map(|i| {
                        if i % 1000 == 0 {
                            u64::MAX - i as u64
                        } else {
                            s.next_u64() % 300
                        }
                    })
                    .collect(),
            );
        }
    }
}
