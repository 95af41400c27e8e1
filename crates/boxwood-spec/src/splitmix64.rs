//! The splitmix64 generator of SPEC §2, the only source of randomness in the workload.

/// The increment of the splitmix64 state, `floor(2^64 / phi)`.
pub const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The splitmix64 output function (Stafford's "Mix13" variant), a bijection on `u64`.
#[inline]
pub const fn mix64(z: u64) -> u64 {
    let z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    let z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A splitmix64 generator (SPEC §2).
///
/// The `k`-th output (from 0) of a generator seeded with `S` is `mix64(S + (k + 1) * GAMMA)`, so any output
/// can be computed without running the generator up to it.
///
/// ```
/// use boxwood_spec::SplitMix64;
/// let mut rng = SplitMix64::new(0);
/// assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
/// let u = rng.next_f64();
/// assert!((0.0..1.0).contains(&u));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    /// The whole state: the seed plus `GAMMA` times the number of outputs drawn so far.
    pub state: u64,
}

impl SplitMix64 {
    /// A generator whose state starts at `seed`.
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits (`next(s)` of the spec).
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix64(self.state)
    }

    /// A uniform double in `[0, 1)` from the top 53 bits of the next output (`u01(s)` of the spec).
    /// Both the conversion and the scaling by `2^-53` are exact.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kth_output_is_mix_of_seed_plus_k_plus_one_gammas() {
        for seed in [
            0u64,
            1,
            0x005E_ED0B_10B5,
            0x001B_ADB0_02C0_FFEE,
            u64::MAX,
            u64::MAX - GAMMA,
        ] {
            let mut rng = SplitMix64::new(seed);
            for k in 0u64..1000 {
                let expected = mix64(seed.wrapping_add((k + 1).wrapping_mul(GAMMA)));
                assert_eq!(rng.next_u64(), expected, "seed {seed:#x}, output {k}");
            }
        }
    }

    #[test]
    fn reference_outputs() {
        // Vigna's splitmix64.c seeded with 1234567; also recomputed by hand (Python big integers).
        let mut rng = SplitMix64::new(1_234_567);
        let expected = [
            6457827717110365317u64,
            3203168211198807973,
            9817491932198370423,
            4593380528125082431,
            16408922859458223821,
        ];
        for e in expected {
            assert_eq!(rng.next_u64(), e);
        }
        // The first output from seed 0 is mix64(GAMMA).
        assert_eq!(mix64(GAMMA), 0xE220_A839_7B1D_CDAF);
        // The blobs seed (SPEC §3.2), first output.
        assert_eq!(
            SplitMix64::new(0x005E_ED0B_10B5).next_u64(),
            8845444201453749187
        );
    }

    #[test]
    fn u01_uses_the_top_53_bits() {
        let mut a = SplitMix64::new(42);
        let mut b = a;
        let bits = b.next_u64();
        let u = a.next_f64();
        assert_eq!(u, (bits >> 11) as f64 / 9007199254740992.0);
        assert_eq!(a, b);
        // The largest value is 1 - 2^-53, never 1.
        assert!(((u64::MAX >> 11) as f64 * (1.0 / (1u64 << 53) as f64)) < 1.0);
    }
}
