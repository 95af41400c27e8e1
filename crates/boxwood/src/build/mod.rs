//! Builders: from primitive boxes (and centroids) to a [`Bvh`].
//!
//! Builders see nothing but boxes and centroids, so they serve triangles, custom primitives and instances
//! alike. The splitting builders share one top-down driver (`top_down.rs`) that splits nodes in parallel and
//! lays the tree out identically whatever the number of threads; each only decides how a node splits. The
//! LBVH (`lbvh.rs`) instead sorts primitives along a Morton curve (`morton.rs`, `radix_sort.rs`) and finds
//! all nodes at once from the codes; its tree is just as independent of the thread count.

mod binned_sah;
mod hlbvh;
mod lbvh;
mod median;
pub mod morton;
pub(crate) mod one_per_leaf;
mod partition;
mod ploc;
mod preset;
pub(crate) mod prim_ref;
mod radix_sort;
mod reinsertion;
mod relabel;
mod small_sweep;
mod top_down;

use std::fmt;
use std::str::FromStr;

use glam::Vec3;

pub use preset::Quality;
pub use reinsertion::Reinsertion;

use crate::bvh::SahCost;
use crate::{Aabb, Bvh, Error};

/// Which algorithm splits the nodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BuilderKind {
    /// Split at the middle of the centroid bounds' longest axis (count median when one side would be
    /// empty). Fastest to build, slowest to trace.
    Median,
    /// Binned surface area heuristic (Wald 2007) with SAH leaf termination: the quality default.
    #[default]
    BinnedSah,
    /// Linear BVH (Karras 2012): primitives sorted along a Morton curve, every internal node found
    /// independently from the codes, subtrees the SAH prefers as leaves collapsed (up to
    /// `max_leaf_size`). Much faster to build than the SAH, slower to trace.
    Lbvh,
    /// Parallel locally-ordered clustering (Meister & Bittner 2018): primitives sorted along a Morton
    /// curve, then mutual nearest neighbours within `ploc_radius` positions merged bottom-up, with SAH
    /// leaves as for the LBVH. Close to the SAH's quality at a fraction of its build time.
    Ploc,
    /// Hierarchical LBVH (Pantaleoni & Luebke 2010, Garanzha et al. 2011): an LBVH inside each cluster
    /// of primitives sharing their top `hlbvh_cluster_bits` Morton bits, binned SAH over the clusters.
    Hlbvh,
}

impl BuilderKind {
    /// Every builder (what `boxwood bench` runs when given no `--builder`).
    pub const ALL: [BuilderKind; 5] = [
        BuilderKind::Median,
        BuilderKind::BinnedSah,
        BuilderKind::Lbvh,
        BuilderKind::Ploc,
        BuilderKind::Hlbvh,
    ];

    /// The name that [`FromStr`] parses: `median`, `sah`, `lbvh`, `ploc` or `hlbvh`.
    pub fn name(self) -> &'static str {
        match self {
            BuilderKind::Median => "median",
            BuilderKind::BinnedSah => "sah",
            BuilderKind::Lbvh => "lbvh",
            BuilderKind::Ploc => "ploc",
            BuilderKind::Hlbvh => "hlbvh",
        }
    }
}

impl fmt::Display for BuilderKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BuilderKind {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "median" => Ok(BuilderKind::Median),
            "sah" | "binned_sah" | "binned-sah" => Ok(BuilderKind::BinnedSah),
            "lbvh" => Ok(BuilderKind::Lbvh),
            "ploc" => Ok(BuilderKind::Ploc),
            "hlbvh" => Ok(BuilderKind::Hlbvh),
            other => Err(Error::InvalidConfig(format!(
                "unknown builder {other:?} (known: median, sah, lbvh, ploc, hlbvh)"
            ))),
        }
    }
}

/// How to build a tree.
///
/// ```
/// use boxwood::{BuildConfig, BuilderKind};
/// let fast = BuildConfig::new(BuilderKind::Median);
/// let good = BuildConfig { bins: 32, ..BuildConfig::default() };
/// assert_eq!(good.builder, BuilderKind::BinnedSah);
/// assert!(fast.max_leaf_size <= good.max_leaf_size);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildConfig {
    pub builder: BuilderKind,
    /// Bins per axis for the binned SAH, 2 to 32.
    pub bins: usize,
    /// No leaf holds more primitives than this (1 to 255). The SAH may stop splitting earlier.
    ///
    /// With 1 the binned SAH takes a builder of its own (a scene's top level is built so): every node
    /// is written where it stays, small nodes are binned with fewer bins instead of swept exactly, and
    /// an axis along which the centroids spread under an eighth as far as along the widest is left
    /// out (instances on a ground plane); about 1.5x faster for a SAH cost within a few per cent.
    pub max_leaf_size: u32,
    /// Depth guard: below this depth nodes split at the count median, which bounds the depth by
    /// `max_depth + log2(primitives)` whatever the input.
    pub max_depth: u32,
    /// The constants the SAH weighs a split against a leaf with.
    pub sah: SahCost,
    /// PLOC: how many positions along the Morton order, on each side, a cluster searches for its
    /// nearest neighbour (1 to [`BuildConfig::MAX_PLOC_RADIUS`]). Larger is better and slower.
    pub ploc_radius: u32,
    /// HLBVH: primitives whose Morton codes share this many top bits (0 to 63; 3 per level of an
    /// octree) form one cluster. 0 makes one cluster, the plain LBVH.
    pub hlbvh_cluster_bits: u32,
    /// After building, improve the tree by reinsertion ([`Bvh::reinsert`]); `None` (the default)
    /// keeps the builder's tree.
    pub reinsertion: Option<Reinsertion>,
}

impl Default for BuildConfig {
    fn default() -> Self {
        Self::new(BuilderKind::BinnedSah)
    }
}

impl BuildConfig {
    /// The largest [`BuildConfig::ploc_radius`].
    pub const MAX_PLOC_RADIUS: u32 = 256;

    /// The defaults for a builder: 16 bins, leaves of at most 8 primitives for the SAH, LBVH, PLOC
    /// and HLBVH (whose leaves the SAH also chooses) and 4 for the median split (which has no cost to
    /// stop it earlier), depth guard at 64, PLOC radius 16, HLBVH clusters of 15 Morton bits,
    /// no reinsertion. [`Quality`] names the presets.
    pub fn new(builder: BuilderKind) -> Self {
        Self {
            builder,
            bins: 16,
            max_leaf_size: match builder {
                BuilderKind::Median => 4,
                BuilderKind::BinnedSah
                | BuilderKind::Lbvh
                | BuilderKind::Ploc
                | BuilderKind::Hlbvh => 8,
            },
            max_depth: 64,
            sah: SahCost::default(),
            ploc_radius: 16,
            hlbvh_cluster_bits: 15,
            reinsertion: None,
        }
    }

    fn check(&self) -> Result<(), Error> {
        if !(2..=binned_sah::MAX_BINS).contains(&self.bins) {
            return Err(Error::InvalidConfig(format!(
                "bins must be 2 to {}, not {}",
                binned_sah::MAX_BINS,
                self.bins
            )));
        }
        if !(1..=255).contains(&self.max_leaf_size) {
            return Err(Error::InvalidConfig(format!(
                "max_leaf_size must be 1 to 255, not {}",
                self.max_leaf_size
            )));
        }
        if !(1..=Self::MAX_PLOC_RADIUS).contains(&self.ploc_radius) {
            return Err(Error::InvalidConfig(format!(
                "ploc_radius must be 1 to {}, not {}",
                Self::MAX_PLOC_RADIUS,
                self.ploc_radius
            )));
        }
        if self.hlbvh_cluster_bits > 63 {
            return Err(Error::InvalidConfig(format!(
                "hlbvh_cluster_bits must be 0 to 63, not {}",
                self.hlbvh_cluster_bits
            )));
        }
        let costs = [self.sah.traversal, self.sah.intersection];
        if costs.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
            return Err(Error::InvalidConfig(format!(
                "SAH costs must be positive and finite, not {:?}",
                self.sah
            )));
        }
        if let Some(r) = &self.reinsertion {
            r.check()?;
        }
        Ok(())
    }
}

impl Bvh {
    /// Builds a tree over primitive boxes, with box centres as centroids.
    ///
    /// ```
    /// use boxwood::{Aabb, BuildConfig, Bvh, Vec3};
    /// let boxes = [Aabb::new(Vec3::ZERO, Vec3::ONE), Aabb::new(Vec3::splat(2.0), Vec3::splat(3.0))];
    /// let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
    /// assert_eq!(bvh.primitive_count(), 2);
    /// assert!(Bvh::build(&[Aabb::EMPTY], &BuildConfig::default()).is_err());
    /// ```
    pub fn build(boxes: &[Aabb], config: &BuildConfig) -> Result<Bvh, Error> {
        if config.builder == BuilderKind::Lbvh {
            // The LBVH derives the centres as it reads the boxes: no array of them.
            let mut bvh = Bvh::default();
            bvh.rebuild_lbvh(boxes, config, true)?;
            return Ok(bvh);
        }
        let centroids: Vec<Vec3> = boxes.iter().map(Aabb::centroid).collect();
        Self::build_with_centroids(boxes, &centroids, config)
    }

    /// Replaces this tree with the one [`Bvh::build`] makes over `boxes`, reusing its storage: the
    /// call for a tree rebuilt every frame.
    ///
    /// With [`BuilderKind::Lbvh`] the builder works in this tree's storage (Morton codes, sort scratch
    /// and its records of nodes all live there) and keeps it for the next rebuild, about 72 bytes per
    /// primitive, so a rebuild over as many primitives as before maps no fresh memory, which on some
    /// machines costs more than the build itself. Other builders build a new tree and replace this one.
    /// On error the tree is left as it was.
    ///
    /// ```
    /// use boxwood::{Aabb, BuildConfig, BuilderKind, Bvh, Vec3};
    /// let config = BuildConfig::new(BuilderKind::Lbvh);
    /// let mut boxes: Vec<Aabb> = (0..100)
    ///     .map(|i| Aabb::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 1.0)))
    ///     .collect();
    /// let mut bvh = Bvh::build(&boxes, &config).unwrap();
    /// for frame in 1..4 {
    ///     for b in &mut boxes {
    ///         *b = Aabb::new(b.min + Vec3::X, b.max + Vec3::X);
    ///     }
    ///     bvh.rebuild(&boxes, &config).unwrap();
    ///     assert_eq!(bvh, Bvh::build(&boxes, &config).unwrap());
    /// }
    /// assert!(bvh.rebuild(&[Aabb::EMPTY], &config).is_err());
    /// assert_eq!(bvh.primitive_count(), 100);
    /// ```
    pub fn rebuild(&mut self, boxes: &[Aabb], config: &BuildConfig) -> Result<(), Error> {
        if config.builder == BuilderKind::Lbvh {
            return self.rebuild_lbvh(boxes, config, false);
        }
        *self = Bvh::build(boxes, config)?;
        Ok(())
    }

    /// The LBVH over `boxes` in this tree's storage, cut to the tree afterwards with `shrink`.
    fn rebuild_lbvh(
        &mut self,
        boxes: &[Aabb],
        config: &BuildConfig,
        shrink: bool,
    ) -> Result<(), Error> {
        config.check()?;
        check_count(boxes.len())?;
        lbvh::rebuild(self, boxes, config, shrink)?;
        if let Some(r) = &config.reinsertion {
            self.reinsert(r)?;
        }
        Ok(())
    }

    /// Builds a tree over primitive boxes, splitting by the given centroids (one per box, inside it or
    /// not: only their order along each axis matters).
    pub fn build_with_centroids(
        boxes: &[Aabb],
        centroids: &[Vec3],
        config: &BuildConfig,
    ) -> Result<Bvh, Error> {
        config.check()?;
        if boxes.len() != centroids.len() {
            return Err(Error::InvalidConfig(format!(
                "{} boxes but {} centroids",
                boxes.len(),
                centroids.len()
            )));
        }
        check_primitives(boxes, |i| centroids[i])?;
        Self::build_valid(boxes, centroids, config)
    }

    /// [`Bvh::build_with_centroids`] for boxes and centroids known to be valid (a config that passed
    /// its check, one finite centroid per finite, non-empty box): callers that made the boxes
    /// themselves skip the pass over them.
    pub(crate) fn build_valid(
        boxes: &[Aabb],
        centroids: &[Vec3],
        config: &BuildConfig,
    ) -> Result<Bvh, Error> {
        check_count(boxes.len())?;
        let mut bvh = match config.builder {
            BuilderKind::Median => top_down::build(&median::MedianSplit, boxes, centroids, config),
            BuilderKind::BinnedSah if config.max_leaf_size == 1 => {
                one_per_leaf::build(boxes, centroids, config)
            }
            BuilderKind::BinnedSah => top_down::build(
                &binned_sah::BinnedSah::new(config),
                boxes,
                centroids,
                config,
            ),
            BuilderKind::Lbvh => lbvh::build(boxes, centroids, config),
            BuilderKind::Ploc => ploc::build(boxes, centroids, config),
            BuilderKind::Hlbvh => hlbvh::build(boxes, centroids, config),
        };
        if let Some(r) = &config.reinsertion {
            bvh.reinsert(r)?;
        }
        Ok(bvh)
    }
}

/// Trees index primitives and nodes with 31 bits.
fn check_count(count: usize) -> Result<(), Error> {
    if count >= u32::MAX as usize / 2 {
        return Err(Error::TooLarge { count });
    }
    Ok(())
}

/// The error for the first primitive whose box is empty or not finite or whose centroid is not finite.
fn check_primitives(boxes: &[Aabb], centroid: impl Fn(usize) -> Vec3) -> Result<(), Error> {
    match (0..boxes.len())
        .find(|&i| boxes[i].is_empty() || !boxes[i].is_finite() || !centroid(i).is_finite())
    {
        Some(primitive) => Err(Error::InvalidPrimitiveBox {
            primitive,
            min: boxes[primitive].min.to_array(),
            max: boxes[primitive].max.to_array(),
        }),
        None => Ok(()),
    }
}
