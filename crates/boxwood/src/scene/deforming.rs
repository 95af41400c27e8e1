//! Deforming meshes: refit the accelerator while its tree stays good, rebuild it once it has degraded.

use crate::{BuildConfig, Error, MeshBvh, TriangleMesh};

/// How [`DeformingMeshBvh::update`] (and a [`Scene`](super::Scene) geometry's update) follows moved
/// vertices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UpdatePolicy {
    /// Refit: keep the tree's shape, recompute its boxes ([`MeshBvh::refit`]). Linear time, but
    /// traversal slows down as the mesh deforms. Needs the same triangle count.
    Refit,
    /// Build a new tree with the accelerator's [`BuildConfig`].
    Rebuild,
    /// Refit, then rebuild when the refitted tree's SAH cost exceeds `max_degradation` times the cost
    /// the tree had when it was last built (the measure:
    /// [`DeformingMeshBvh::degradation`]). A mesh
    /// with another triangle count is rebuilt.
    Auto { max_degradation: f64 },
}

impl UpdatePolicy {
    /// The automatic rule with the threshold measured best on the animated benchmark
    /// (`boxwood bench --animated`, docs/BENCHMARKS.md).
    pub const AUTO: UpdatePolicy = UpdatePolicy::Auto {
        max_degradation: Self::DEFAULT_MAX_DEGRADATION,
    };

    /// The threshold of [`UpdatePolicy::AUTO`].
    pub const DEFAULT_MAX_DEGRADATION: f64 = 1.3;
}

impl Default for UpdatePolicy {
    fn default() -> Self {
        Self::AUTO
    }
}

/// What one [`DeformingMeshBvh::update`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Update {
    /// The tree was rebuilt (by the policy's choice or because it always rebuilds).
    pub rebuilt: bool,
    /// SAH cost of the tree now over its cost when last built: 1 right after a build.
    pub degradation: f64,
}

/// A [`MeshBvh`] for a mesh whose vertices move from frame to frame, updated by refit or rebuild as
/// the [`UpdatePolicy`] of each update says. A mesh with another triangle count can follow too, by a
/// rebuild ([`UpdatePolicy::Rebuild`] or [`UpdatePolicy::Auto`]).
///
/// ```
/// use boxwood::{BuildConfig, DeformingMeshBvh, Ray, TriangleMesh, UpdatePolicy, Vec3};
/// let grid = |bend: f32| {
///     let n = 20;
///     let vertices = (0..n * n)
///         .map(|i| {
///             let (x, y) = ((i % n) as f32, (i / n) as f32);
///             Vec3::new(x, y, bend * (x * 0.3).sin())
///         })
///         .collect();
///     let faces = (0..(n - 1) * (n - 1))
///         .map(|c| {
///             let (x, y) = (c % (n - 1), c / (n - 1));
///             let v = (y * n + x) as u32;
///             [v, v + 1, v + n as u32]
///         })
///         .collect();
///     TriangleMesh::new(vertices, faces).unwrap()
/// };
/// let policy = UpdatePolicy::Auto { max_degradation: 1.2 };
/// let mut bvh = DeformingMeshBvh::new(&grid(0.0), &BuildConfig::default()).unwrap();
/// for frame in 1..=10 {
///     let update = bvh.update(&grid(frame as f32), policy).unwrap();
///     assert!(update.degradation <= 1.2 || update.rebuilt);
/// }
/// let ray = Ray::new(Vec3::new(2.2, 3.1, 50.0), -Vec3::Z);
/// assert!(bvh.bvh().intersect(&ray).is_some());
/// ```
#[derive(Clone, Debug)]
pub struct DeformingMeshBvh {
    bvh: MeshBvh,
    config: BuildConfig,
    /// SAH cost of the tree when it was last built, relative to its triangles' boxes.
    built_cost: f64,
    degradation: f64,
}

impl DeformingMeshBvh {
    /// Builds the accelerator for the mesh's first pose.
    pub fn new(mesh: &TriangleMesh, config: &BuildConfig) -> Result<Self, Error> {
        let (bvh, built_cost) = build(mesh, config)?;
        Ok(Self {
            bvh,
            config: *config,
            built_cost,
            degradation: 1.0,
        })
    }

    /// Whether [`DeformingMeshBvh::update`] can follow `mesh` with `policy`: a refit needs the same
    /// triangle count, and an automatic threshold must be finite and at least 1.
    pub fn check(&self, mesh: &TriangleMesh, policy: UpdatePolicy) -> Result<(), Error> {
        match policy {
            UpdatePolicy::Refit if mesh.triangle_count() != self.bvh.triangle_count() => {
                Err(Error::PrimitiveCountMismatch {
                    primitives: self.bvh.triangle_count(),
                    triangles: mesh.triangle_count(),
                })
            }
            UpdatePolicy::Auto { max_degradation }
                if !(max_degradation.is_finite() && max_degradation >= 1.0) =>
            {
                Err(Error::InvalidConfig(format!(
                    "max_degradation must be finite and at least 1, not {max_degradation}"
                )))
            }
            _ => Ok(()),
        }
    }

    /// Follows the mesh to its new pose as `policy` says. Fails, changing nothing, when
    /// [`DeformingMeshBvh::check`] fails or the new mesh cannot be built over.
    pub fn update(&mut self, mesh: &TriangleMesh, policy: UpdatePolicy) -> Result<Update, Error> {
        self.check(mesh, policy)?;
        let same_triangles = mesh.triangle_count() == self.bvh.triangle_count();
        let rebuilt = match policy {
            UpdatePolicy::Refit => {
                self.refit(mesh)?;
                false
            }
            UpdatePolicy::Auto { max_degradation } if same_triangles => {
                self.refit(mesh)?;
                self.degradation > max_degradation
            }
            UpdatePolicy::Auto { .. } | UpdatePolicy::Rebuild => true,
        };
        if rebuilt {
            self.rebuild(mesh)?;
        }
        Ok(Update {
            rebuilt,
            degradation: self.degradation,
        })
    }

    /// Rebuilds over `mesh` now (any triangle count).
    pub fn rebuild(&mut self, mesh: &TriangleMesh) -> Result<(), Error> {
        (self.bvh, self.built_cost) = build(mesh, &self.config)?;
        self.degradation = 1.0;
        Ok(())
    }

    fn refit(&mut self, mesh: &TriangleMesh) -> Result<(), Error> {
        // The refit measures the tree on its way.
        let cost = self.bvh.refit_measured(mesh)?;
        self.degradation = degradation(self.built_cost, cost.relative());
        Ok(())
    }

    /// The accelerator, for queries.
    pub fn bvh(&self) -> &MeshBvh {
        &self.bvh
    }

    /// SAH cost now over the cost when last built, as of the last update (1 right after a build).
    ///
    /// A refit keeps the tree's shape, so its cost grows as triangles move away from where they were
    /// when it was built. This measures it: the refitted tree's SAH cost over the cost it had when
    /// built, each taken relative to the sum of the triangles' own box areas (the cost of an ideal
    /// tree, which tests a triangle only when a ray enters its box). Relative to the triangles, not to
    /// the root box as [`crate::Bvh::sah_cost`] is, so that a mesh whose bounds grow as it deforms (a
    /// twist, a wave) does not look better, and scaling the whole mesh changes nothing. Unlike a rule
    /// on vertex displacement ("rebuild once vertices have moved by a tenth of a triangle's size"),
    /// [`UpdatePolicy::Auto`] on this measure never rebuilds for rigid motion, which a refit follows
    /// perfectly, and it sees the slow drift of many small steps. Where the triangles themselves
    /// stretch across the mesh, their own boxes grow with the tree's and the measure stays low:
    /// no rebuild could separate them either.
    ///
    /// The tree measured is the one the queries traverse: for the wide layouts (the default) the wide
    /// tree, with the weights its collapse chooses leaves by (a node test per interior node, a block test
    /// per block of four triangles), measured by the refit on its way; for `Bvh2` the binary tree.
    pub fn degradation(&self) -> f64 {
        self.degradation
    }
}

/// The accelerator over `mesh` and its cost relative to its triangles (see [`super::TreeCost`]); the triangles'
/// boxes computed once, for the build and the measure.
fn build(mesh: &TriangleMesh, config: &BuildConfig) -> Result<(MeshBvh, f64), Error> {
    let boxes = mesh.triangle_bounds();
    let bvh = MeshBvh::from_bvh(mesh, crate::Bvh::build(&boxes, config)?)?;
    let cost = bvh.cost(&boxes).relative();
    Ok((bvh, cost))
}

/// The ratio of SAH costs, 1 when the tree had no cost to begin with (every triangle on one line or point:
/// nothing to degrade that the SAH can see).
fn degradation(built: f64, now: f64) -> f64 {
    if built > 0.0 {
        now / built
    } else {
        1.0
    }
}
