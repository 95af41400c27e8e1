//! Stable radix sort of codes, giving the permutation that sorts them.
//!
//! Most-significant digit first, 8 bits a pass, starting at the highest bit that varies. The first pass
//! runs over the whole array in parallel chunks: each chunk orders its own codes by the top digit
//! into its own part of a scratch array, so no two threads write the same slice. Each of the up to
//! 256 buckets then moves its pieces from every chunk (in chunk order, which keeps the input order
//! of equal codes) straight to their final place by the next digit, and each run of codes equal in both
//! digits is sorted there, in cache (in parallel over buckets with the `parallel` feature).
//!
//! A run of codes equal in all but their low `b` bits, of `m` codes with `b + log2 m <= 64`, is sorted
//! by one comparison sort of single words: those bits above the code's position in the run
//! (`packed_sort`). Runs of tens to hundreds of codes, the common case after two digits of Morton
//! codes, cost a fraction of the histogram passes that would otherwise follow (256 buckets for a few
//! codes each). Longer runs take further MSD passes first. A digit that is the same for every code of
//! a run is skipped, and a run of equal codes is done. Every step is stable, and the codes come in
//! index order, so the result is the unique order of `(code, index)` whatever the number of threads.
//!
//! Codes and indices are kept in two arrays (12 bytes a pair, not a padded 16-byte struct): the first
//! pass is bound by memory traffic, and on this kind of machine by the first touch of fresh pages.

const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;

/// Buckets of at most this many codes are gathered and sorted whole rather than distributed by the
/// next digit first.
const SMALL: usize = 32;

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
            let mut at = 0;
            for (codes, indices) in pieces() {
                bc[at..at + codes.len()].copy_from_slice(codes);
                bi[at..at + codes.len()].copy_from_slice(indices);
                at += codes.len();
            }
            scratch.sort(bc, bi);
            return;
        }
        // The pieces go straight to their place by the next digit (no gathering first); each run of
        // codes equal in both digits is then sorted on in place.
        let hist = distribute(pieces(), shift - DIGIT_BITS, bc, bi);
        let mut start = 0;
        for &count in &hist {
            let end = start + count as usize;
            if count > 1 {
                scratch.sort(&mut bc[start..end], &mut bi[start..end]);
            }
            start = end;
        }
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
    let mut offsets = exclusive_sums(&hist);
    for (codes, indices) in pieces {
        for (&x, &i) in codes.iter().zip(indices) {
            let o = &mut offsets[digit(x, shift)];
            out_codes[*o as usize] = x;
            out_indices[*o as usize] = i;
            *o += 1;
        }
    }
    hist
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
    /// Sorts the pairs `(codes[k], indices[k])` by code, stably.
    fn sort(&mut self, codes: &mut [u64], indices: &mut [u32]) {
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
    if n <= 1 {
        return;
    }
    let first = codes[0];
    let varying = codes.iter().fold(0, |a, &x| a | (x ^ first));
    if varying == 0 {
        return; // equal codes stay in input order
    }
    let code_bits = 64 - varying.leading_zeros();
    let position_bits = 32 - ((n - 1) as u32).leading_zeros();
    if n <= PACKED_MAX && code_bits + position_bits <= 64 {
        packed_sort(
            codes,
            indices,
            scratch_codes,
            scratch_indices,
            code_bits,
            position_bits,
        );
        return;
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

/// Runs of at most this many codes are sorted as single words by comparison.
const PACKED_MAX: usize = 1 << 16;

/// Sorts codes that agree above their low `code_bits` as one word each: those bits, then the input
/// position in the low `position_bits`. The words are distinct, so any sort of them gives the stable order.
fn packed_sort(
    codes: &mut [u64],
    indices: &mut [u32],
    keys: &mut [u64],
    scratch_indices: &mut [u32],
    code_bits: u32,
    position_bits: u32,
) {
    let low = u64::MAX >> (64 - code_bits);
    let high = codes[0] & !low;
    for (k, (key, &code)) in keys.iter_mut().zip(codes.iter()).enumerate() {
        *key = ((code & low) << position_bits) | k as u64;
    }
    scratch_indices.copy_from_slice(indices);
    keys.sort_unstable();
    let position = (1u64 << position_bits) - 1;
    for ((code, index), &key) in codes.iter_mut().zip(indices.iter_mut()).zip(keys.iter()) {
        *code = high | (key >> position_bits);
        *index = scratch_indices[(key & position) as usize];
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
            // 48 varying bits: at 2^16 codes, one packed word of exactly 64 bits.
            check((0..n).map(|_| s.next_u64() >> 16).collect());
            // Runs longer than `PACKED_MAX` that differ only in their low bits.
            check(
                (0..n)
                    .map(|i| ((i as u64 % 3) << 50) | (s.next_u64() >> 44))
                    .collect(),
            );
            check((0..n as u64).rev().collect());
            check((0..n).map(|_| s.next_u64()).collect()); // top bit too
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
