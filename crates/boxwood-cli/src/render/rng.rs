//! The per-sample random numbers: a splitmix64 stream keyed by seed, pixel and sample.

/// The splitmix64 increment, `floor(2^64 / phi)`.
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The splitmix64 output function: a bijection on `u64` that scrambles every bit.
fn mix64(z: u64) -> u64 {
    let z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    let z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A small, fast generator whose stream depends only on `(seed, pixel, sample)`.
///
/// Keying each sample's stream by its position (not by a thread's running state) is what makes the image
/// independent of the number of threads and of the order rows are scheduled in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// The stream of sample `sample` of pixel `pixel` (row-major index) under `seed`.
    pub fn for_sample(seed: u64, pixel: u64, sample: u32) -> Self {
        // Nested mixing: neighbouring pixels and samples land on unrelated states.
        let key = mix64(mix64(seed.wrapping_add(GAMMA)) ^ pixel);
        Self {
            state: mix64(key ^ mix64(u64::from(sample).wrapping_add(GAMMA))),
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix64(self.state)
    }

    /// A uniform `f32` in `[0, 1)`: the top 24 bits, so every value is exact and 1 is never reached.
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u32 << 24) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_key_same_stream() {
        let draw = |seed, pixel, sample| {
            let mut r = Rng::for_sample(seed, pixel, sample);
            (0..8).map(|_| r.next_u64()).collect::<Vec<_>>()
        };
        assert_eq!(draw(7, 123, 4), draw(7, 123, 4));
        assert_ne!(draw(7, 123, 4), draw(7, 124, 4));
        assert_ne!(draw(7, 123, 4), draw(7, 123, 5));
        assert_ne!(draw(7, 123, 4), draw(8, 123, 4));
    }

    #[test]
    fn floats_are_in_unit_interval_and_spread() {
        let mut r = Rng::for_sample(0, 0, 0);
        let xs: Vec<f32> = (0..10_000).map(|_| r.next_f32()).collect();
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        let mean = xs.iter().sum::<f32>() / xs.len() as f32;
        assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
    }
}
