//! Quality presets: named [`BuildConfig`]s that trade build time for trace speed.

use std::fmt;
use std::str::FromStr;

use super::{BuildConfig, BuilderKind, Reinsertion};
use crate::Error;

/// How much build time to spend for how fast a tree traces.
///
/// | preset | builder | build time | trace speed |
/// |---|---|---|---|
/// | `Fast` | LBVH | about a third of `Balanced` | lowest (SAH cost about 20 % above `Balanced`) |
/// | `Balanced` | binned SAH | the reference | the reference |
/// | `High` | binned SAH, then reinsertion | 2 to 4 times `Balanced` | best (lowest SAH cost; 17 % below `Balanced` on crytek_sponza, under 1 % on scanned meshes) |
///
/// `docs/BENCHMARKS.md` has the measured figures per mesh.
///
/// ```
/// use boxwood::build::Quality;
/// use boxwood::{BuildConfig, BuilderKind};
/// assert_eq!(BuildConfig::from(Quality::Balanced), BuildConfig::default());
/// assert_eq!(Quality::Fast.config().builder, BuilderKind::Lbvh);
/// assert!(Quality::High.config().reinsertion.is_some());
/// assert_eq!("high".parse::<Quality>().unwrap(), Quality::High);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Quality {
    /// LBVH: the fastest build, for trees rebuilt every frame or traced by few rays.
    Fast,
    /// Binned SAH: the default, a good tree at a moderate build time.
    #[default]
    Balanced,
    /// Binned SAH improved by reinsertion ([`crate::Bvh::reinsert`]): for trees built once and traced
    /// by many rays.
    High,
}

impl Quality {
    /// Every preset, fastest build first.
    pub const ALL: [Quality; 3] = [Quality::Fast, Quality::Balanced, Quality::High];

    /// The build settings of the preset.
    pub fn config(self) -> BuildConfig {
        match self {
            Quality::Fast => BuildConfig::new(BuilderKind::Lbvh),
            Quality::Balanced => BuildConfig::new(BuilderKind::BinnedSah),
            Quality::High => BuildConfig {
                reinsertion: Some(Reinsertion::default()),
                ..BuildConfig::new(BuilderKind::BinnedSah)
            },
        }
    }

    /// The name that [`FromStr`] parses: `fast`, `balanced` or `high`.
    pub fn name(self) -> &'static str {
        match self {
            Quality::Fast => "fast",
            Quality::Balanced => "balanced",
            Quality::High => "high",
        }
    }
}

impl From<Quality> for BuildConfig {
    fn from(q: Quality) -> Self {
        q.config()
    }
}

impl fmt::Display for Quality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Quality {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        Quality::ALL
            .into_iter()
            .find(|q| q.name() == s)
            .ok_or_else(|| {
                Error::InvalidConfig(format!(
                    "unknown quality {s:?} (known: fast, balanced, high)"
                ))
            })
    }
}
