//! Which SIMD implementation the wide traversal runs: detected once at run time, or forced.

use std::fmt;
use std::str::FromStr;

use crate::Error;

/// The environment variable that forces a path: `scalar`, `sse`, `avx2` or `avx512` (read when an
/// accelerator is built), so that CI can run every path the machine has.
pub const SIMD_ENV: &str = "BOXWOOD_SIMD";

/// An implementation of the wide node and triangle tests. All give identical results (the scalar one is
/// the reference the tests compare the others with); they differ only in speed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SimdPath {
    /// Plain `f32` code, on any CPU.
    Scalar,
    /// 4-wide SSE (x86-64 baseline); 8-wide nodes as two registers.
    Sse,
    /// AVX2 and FMA: 8-wide nodes in one register. (FMA is enabled for the compiler but no result is
    /// fused: that would change rounding against the scalar reference.)
    Avx2,
    /// AVX-512F and VL on 256-bit registers: compares go to mask registers.
    Avx512,
}

impl SimdPath {
    /// Every path, slowest first.
    pub const ALL: [SimdPath; 4] = [
        SimdPath::Scalar,
        SimdPath::Sse,
        SimdPath::Avx2,
        SimdPath::Avx512,
    ];

    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Scalar => "scalar",
            SimdPath::Sse => "sse",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }

    /// True when this CPU can run the path.
    pub fn is_available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                SimdPath::Scalar | SimdPath::Sse => true,
                SimdPath::Avx2 => {
                    is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
                }
                SimdPath::Avx512 => {
                    SimdPath::Avx2.is_available()
                        && is_x86_feature_detected!("avx512f")
                        && is_x86_feature_detected!("avx512vl")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == SimdPath::Scalar
        }
    }

    /// The paths this CPU can run, slowest first.
    pub fn available() -> Vec<SimdPath> {
        Self::ALL.into_iter().filter(|p| p.is_available()).collect()
    }

    /// The path used unless one is forced: the widest this CPU has. AVX-512 here means AVX-512VL on
    /// 256-bit registers (mask compares and 32 registers, so the traversal keeps the ray in registers;
    /// 4-6 % faster than AVX2 on incoherent occlusion and primary rays, see docs/BENCHMARKS.md), and no
    /// 512-bit operation, which some CPUs lower their clock for.
    pub fn detect() -> SimdPath {
        [SimdPath::Avx512, SimdPath::Avx2, SimdPath::Sse]
            .into_iter()
            .find(|p| p.is_available())
            .unwrap_or(SimdPath::Scalar)
    }

    /// [`SIMD_ENV`] when set, else [`SimdPath::detect`]; an error when the variable names an unknown
    /// path or one this CPU lacks.
    ///
    /// ```
    /// use boxwood::wide::SimdPath;
    /// assert!(SimdPath::from_env().unwrap().is_available());
    /// ```
    pub fn from_env() -> Result<SimdPath, Error> {
        match std::env::var(SIMD_ENV) {
            Ok(name) => name.parse::<SimdPath>()?.checked(),
            Err(_) => Ok(Self::detect()),
        }
    }

    /// `self` when this CPU can run it, else an error naming it.
    pub fn checked(self) -> Result<SimdPath, Error> {
        if self.is_available() {
            Ok(self)
        } else {
            Err(Error::InvalidConfig(format!(
                "SIMD path {self} is not supported by this CPU (available: {})",
                Self::available()
                    .iter()
                    .map(|p| p.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    }
}

impl fmt::Display for SimdPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SimdPath {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                Error::InvalidConfig(format!(
                    "unknown SIMD path {s:?} (known: scalar, sse, avx2, avx512)"
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_scalar_is_always_there() {
        for p in SimdPath::ALL {
            assert_eq!(p.name().parse::<SimdPath>().unwrap(), p);
        }
        assert!("avx9".parse::<SimdPath>().is_err());
        assert!(SimdPath::available().contains(&SimdPath::Scalar));
        assert!(SimdPath::detect().is_available());
    }
}
