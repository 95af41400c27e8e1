//! Radix sort of `(code, index)` pairs by code, stable.
//!
//! One most-significant-digit pass on the highest 8 bits that vary splits the pairs into up to 256
//! buckets; each bucket, small enough to stay in cache, is then sorted by least-significant-digit passes
//! of 8 bits over the bits below (in parallel over buckets with the `parallel` feature). Every pass is a
//! stable counting sort, and a digit that is the same for every key of a bucket is skipped. Stability
//! matters: pairs with equal codes keep their input order, and the builders hand in indices in increasing
//! order, so the result is the unique order of `(code, index)`.

const DIGIT_BITS: u32 = 8;
const BUCKETS: usize = 1 << DIGIT_BITS;

/// Below this many pairs the standard library's (stable) sort beats the histogram passes.
const SMALL: usize = 256;

/// A code and the primitive it belongs to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, bytemuck::Zeroable)]
pub(crate) struct Keyed {
    pub code: u64,
    pub index: u32,
}

impl Keyed {
    /// One pair per code, indexed in order.
    pub fn from_codes(codes: &[u64]) -> Vec<Keyed> {
        codes
            .iter()
            .enumerate()
            .map(|(i, &code)| Keyed {
                code,
                index: i as u32,
            })
            .collect()
    }
}

#[inline(always)]
fn digit(code: u64, shift: u32) -> usize {
    ((code >> shift) as usize) & (BUCKETS - 1)
}

/// Stable counting sort of `src` into `dst` by the digit at `shift`, given that digit's histogram.
fn scatter(src: &[Keyed], dst: &mut [Keyed], shift: u32, hist: &[usize; BUCKETS]) {
    let mut offsets = [0usize; BUCKETS];
    let mut sum = 0;
    for (o, &c) in offsets.iter_mut().zip(hist) {
        *o = sum;
        sum += c;
    }
    for p in src {
        let b = digit(p.code, shift);
        dst[offsets[b]] = *p;
        offsets[b] += 1;
    }
}

/// Sorts `pairs` by code, keeping the input order of equal codes.
pub(crate) fn sort(pairs: &mut Vec<Keyed>) {
    let n = pairs.len();
    if n <= SMALL {
        pairs.sort_by_key(|p| p.code);
        return;
    }
    let first = pairs[0].code;
    let varying = pairs.iter().fold(0, |a, p| a | (p.code ^ first));
    if varying == 0 {
        return; // all codes equal: already in order
    }
    // The top digit: the 8 bits ending at the highest bit that varies.
    let shift = (64 - varying.leading_zeros()).saturating_sub(DIGIT_BITS);
    let mut hist = [0usize; BUCKETS];
    for p in pairs.iter() {
        hist[digit(p.code, shift)] += 1;
    }
    // Zeroed pages are mapped on first write, not filled and then written again.
    let mut sorted = bytemuck::zeroed_vec::<Keyed>(n);
    scatter(pairs, &mut sorted, shift, &hist);
    // Split both buffers into matching bucket slices; the input buffer becomes scratch space.
    let mut buckets = Vec::with_capacity(BUCKETS);
    let (mut rest, mut rest_scratch) = (sorted.as_mut_slice(), pairs.as_mut_slice());
    for &count in hist.iter().filter(|&&c| c > 0) {
        let (bucket, tail) = rest.split_at_mut(count);
        let (scratch, scratch_tail) = rest_scratch.split_at_mut(count);
        buckets.push((bucket, scratch));
        rest = tail;
        rest_scratch = scratch_tail;
    }
    let low = |(bucket, scratch): (&mut [Keyed], &mut [Keyed])| sort_low(bucket, scratch, shift);
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        buckets.into_par_iter().for_each(low);
    }
    #[cfg(not(feature = "parallel"))]
    {
        buckets.into_iter().for_each(low);
    }
    *pairs = sorted;
}

/// LSD passes over the bits below `bits` of one bucket, ending with the result in `bucket`.
fn sort_low(bucket: &mut [Keyed], scratch: &mut [Keyed], bits: u32) {
    let n = bucket.len();
    if n <= SMALL {
        bucket.sort_by_key(|p| p.code);
        return;
    }
    let passes = bits.div_ceil(DIGIT_BITS) as usize;
    let mut hist = vec![[0usize; BUCKETS]; passes];
    for p in bucket.iter() {
        for (d, h) in hist.iter_mut().enumerate() {
            h[digit(p.code, d as u32 * DIGIT_BITS)] += 1;
        }
    }
    // A digit above `bits` within the last pass is constant in the bucket, so it does not disturb the order.
    let mut in_scratch = false;
    for (d, h) in hist.iter().enumerate() {
        if h.contains(&n) {
            continue; // a constant digit would copy the keys unchanged
        }
        let shift = d as u32 * DIGIT_BITS;
        if in_scratch {
            scatter(scratch, bucket, shift, h);
        } else {
            scatter(bucket, scratch, shift, h);
        }
        in_scratch = !in_scratch;
    }
    if in_scratch {
        bucket.copy_from_slice(scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(codes: Vec<u64>) {
        let mut pairs = Keyed::from_codes(&codes);
        let mut expected = pairs.clone();
        expected.sort_unstable(); // by (code, index): what stability must give
        sort(&mut pairs);
        assert_eq!(pairs, expected);
    }

    #[test]
    fn matches_sort_unstable() {
        let mut s = crate::test_rng::TestRng(7);
        for n in [0usize, 1, 2, 255, 256, 257, 1000, 100_000] {
            check((0..n).map(|_| s.next_u64() >> 1).collect());
            // Many duplicates and few distinct digits.
            check((0..n).map(|_| s.next_u64() % 7).collect());
            check((0..n).map(|_| (s.next_u64() % 5) << 40).collect());
            check(vec![42; n]);
            check((0..n as u64).rev().collect());
            check((0..n).map(|_| s.next_u64()).collect()); // top bit too
        }
    }
}
