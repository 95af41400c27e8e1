//! # boxwood-spec
//!
//! The standard ray-tracing benchmark workload of `shared/bench/SPEC.md`, reproduced bit-exactly: the
//! same meshes and rays for boxwood and for every library it is compared with.
//!
//! * [`SplitMix64`]: the generator all randomness comes from (SPEC §2).
//! * [`blobs`]: the procedural 1,179,650-triangle mesh (SPEC §3.2).
//! * [`generate`], [`primary_rays`], [`incoherent_rays`]: the two ray sets of 2^20 rays (SPEC §4).
//! * [`encode_rays`], [`decode_hits`], [`load_rays`], ...: the `.rays` and `.hits` files (SPEC §1).
//!
//! The generators use `f64` arithmetic in exactly the order the spec writes it (Rust never fuses
//! multiply-adds), so their output matches any other IEEE-754 implementation byte for byte;
//! `scripts/spec_reference.py` is an independent NumPy one to check against.
//!
//! ```
//! use boxwood_spec::{decode_rays, encode_rays, generate, RaySet, RAY_COUNT};
//! use boxwood::{TriangleMesh, Vec3};
//!
//! let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]])?;
//! let set: RaySet = "primary".parse()?;
//! let rays = generate(set, &mesh)?;
//! assert_eq!(rays.len(), RAY_COUNT);
//!
//! // A file round trip is lossless.
//! let bytes = encode_rays(&rays)?;
//! assert_eq!(&bytes[..8], b"ABRAYS01");
//! assert_eq!(decode_rays(&bytes)?, rays);
//!
//! // Every primary ray starts at the camera's eye, outside the mesh's box.
//! let ray = rays[0].to_ray();
//! assert!(!mesh.bounds().contains_point(ray.origin));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

mod blobs;
mod error;
mod files;
mod rays;
mod splitmix64;

pub use blobs::{
    blobs, BLOBS_SEED, BLOBS_TRIANGLE_COUNT, BLOBS_VERTEX_COUNT, BLOB_COUNT, FACE_GRID,
};
pub use error::SpecError;
pub use files::{
    decode_hits, decode_rays, encode_hits, encode_rays, load_hits, load_rays, read_hits, read_rays,
    save_hits, save_rays, write_hits, write_rays, Hits, HITS_MAGIC, RAYS_MAGIC,
};
pub use rays::{
    generate, incoherent_rays, primary_eye, primary_rays, Bounds, RaySet, SpecRay, EYE_OFFSET,
    HALF_HEIGHT, IMAGE_SIZE, INCOHERENT_SEED, RAY_COUNT,
};
pub use splitmix64::{mix64, SplitMix64, GAMMA};
