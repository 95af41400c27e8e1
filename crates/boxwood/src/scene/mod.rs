//! Acceleration structures over whole scenes: the triangle-mesh accelerator and its update policy for
//! deforming meshes, and two-level scenes of instanced geometries (TLAS over BLAS).

mod all_hits;
mod batch;
mod canonical;
mod closed_mesh;
mod custom;
mod deforming;
mod geometry;
mod inside;
mod instance;
mod instance_boxes;
mod layout;
mod mesh_bvh;
mod proximity;
mod tlas;
mod tree_cost;
mod two_level;

pub use all_hits::AllHits;
pub use closed_mesh::ClosedMesh;
pub use custom::{CustomHit, CustomPrimitives};
pub use deforming::{DeformingMeshBvh, Update, UpdatePolicy};
pub use geometry::GeometryId;
pub use instance::{Instance, InstanceId};
pub use layout::Layout;
pub use mesh_bvh::{Hit, MeshBvh};
pub use proximity::ClosestPoint;
pub use tlas::SceneHit;
pub(crate) use tree_cost::TreeCost;
pub use two_level::{CommitReport, Scene, SceneStats};
