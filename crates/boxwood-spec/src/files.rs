//! The `.rays` and `.hits` files of SPEC §1: a 16-byte header (8-byte magic, `u32 n`, `u32 flags = 0`) and
//! little-endian arrays.
//!
//! Readers check the magic, the flags and that the size is exactly what the header promises, so a
//! truncated or foreign file is an error and never a panic. The `.mesh` format lives in `boxwood-io`.

use std::fs;
use std::io::{Read, Write};
use std::path::Path;

use crate::{SpecError, SpecRay};

/// Magic of a `.rays` file.
pub const RAYS_MAGIC: &[u8; 8] = b"ABRAYS01";
/// Magic of a `.hits` file.
pub const HITS_MAGIC: &[u8; 8] = b"ABHITS01";
const HEADER_BYTES: usize = 16;

/// Query results, one entry per ray, as a `.hits` file stores them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Hits {
    /// Hit distance; `+inf` for a miss, `0` for "occluded" in occlusion queries.
    pub t: Vec<f32>,
    /// Primitive id of the hit; [`Hits::NO_PRIM`] for a miss (or when the query gives none).
    pub prim: Vec<u32>,
}

impl Hits {
    /// The primitive id of "no hit".
    pub const NO_PRIM: u32 = u32::MAX;

    /// `n` misses, to be filled in by a query.
    pub fn misses(n: usize) -> Self {
        Hits {
            t: vec![f32::INFINITY; n],
            prim: vec![Self::NO_PRIM; n],
        }
    }

    /// Number of entries (that of `t`; a valid record has as many `prim`).
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when there are no entries.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Number of entries with a finite `t`, i.e. hits (occluded rays included).
    pub fn hit_count(&self) -> usize {
        self.t.iter().filter(|t| t.is_finite()).count()
    }
}

fn header(magic: &[u8; 8], kind: &'static str, n: usize) -> Result<Vec<u8>, SpecError> {
    let n = u32::try_from(n).map_err(|_| SpecError::TooMany { kind, count: n })?;
    let mut h = Vec::with_capacity(HEADER_BYTES);
    h.extend_from_slice(magic);
    h.extend_from_slice(&n.to_le_bytes());
    h.extend_from_slice(&0u32.to_le_bytes());
    Ok(h)
}

/// Checks the header and the exact size; returns `n` and the bytes after the header.
fn parse_header<'a>(
    bytes: &'a [u8],
    magic: &[u8; 8],
    kind: &'static str,
    bytes_per_record: u64,
) -> Result<(usize, &'a [u8]), SpecError> {
    let actual = bytes.len() as u64;
    let Some((head, body)) = bytes.split_first_chunk::<HEADER_BYTES>() else {
        return Err(SpecError::Truncated {
            kind,
            what: "the header".into(),
            expected: HEADER_BYTES as u64,
            actual,
        });
    };
    if &head[..8] != magic {
        return Err(SpecError::BadMagic {
            kind,
            expected: String::from_utf8_lossy(magic).into_owned(),
            found: head[..8].escape_ascii().to_string(),
        });
    }
    let n = u32::from_le_bytes([head[8], head[9], head[10], head[11]]);
    let flags = u32::from_le_bytes([head[12], head[13], head[14], head[15]]);
    if flags != 0 {
        return Err(SpecError::BadFlags { kind, flags });
    }
    let expected = HEADER_BYTES as u64 + u64::from(n) * bytes_per_record;
    if actual < expected {
        return Err(SpecError::Truncated {
            kind,
            what: format!("a header with n = {n}"),
            expected,
            actual,
        });
    }
    if actual > expected {
        return Err(SpecError::TrailingBytes {
            kind,
            expected,
            extra: actual - expected,
        });
    }
    Ok((n as usize, body))
}

fn f32s(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

/// The bytes of a `.rays` file holding `rays`.
pub fn encode_rays(rays: &[SpecRay]) -> Result<Vec<u8>, SpecError> {
    let mut out = header(RAYS_MAGIC, "rays", rays.len())?;
    out.resize(HEADER_BYTES + rays.len() * 24, 0);
    // Filling fixed-size chunks of a zeroed buffer compiles to plain stores (no per-value capacity check).
    for (chunk, r) in out[HEADER_BYTES..].chunks_exact_mut(24).zip(rays) {
        for (dst, x) in chunk
            .chunks_exact_mut(4)
            .zip(r.origin.iter().chain(&r.direction))
        {
            dst.copy_from_slice(&x.to_le_bytes());
        }
    }
    Ok(out)
}

/// Parses the bytes of a `.rays` file.
pub fn decode_rays(bytes: &[u8]) -> Result<Vec<SpecRay>, SpecError> {
    let (_, body) = parse_header(bytes, RAYS_MAGIC, "rays", 24)?;
    Ok(body
        .chunks_exact(24)
        .map(|c| {
            let f =
                |i: usize| f32::from_le_bytes([c[4 * i], c[4 * i + 1], c[4 * i + 2], c[4 * i + 3]]);
            SpecRay {
                origin: [f(0), f(1), f(2)],
                direction: [f(3), f(4), f(5)],
            }
        })
        .collect())
}

/// The bytes of a `.hits` file; `hits.t` and `hits.prim` must have the same length.
pub fn encode_hits(hits: &Hits) -> Result<Vec<u8>, SpecError> {
    if hits.t.len() != hits.prim.len() {
        return Err(SpecError::LengthMismatch {
            t: hits.t.len(),
            prim: hits.prim.len(),
        });
    }
    let n = hits.t.len();
    let mut out = header(HITS_MAGIC, "hits", n)?;
    out.resize(HEADER_BYTES + n * 8, 0);
    let (t_bytes, prim_bytes) = out[HEADER_BYTES..].split_at_mut(n * 4);
    for (dst, t) in t_bytes.chunks_exact_mut(4).zip(&hits.t) {
        dst.copy_from_slice(&t.to_le_bytes());
    }
    for (dst, p) in prim_bytes.chunks_exact_mut(4).zip(&hits.prim) {
        dst.copy_from_slice(&p.to_le_bytes());
    }
    Ok(out)
}

/// Parses the bytes of a `.hits` file.
pub fn decode_hits(bytes: &[u8]) -> Result<Hits, SpecError> {
    let (n, body) = parse_header(bytes, HITS_MAGIC, "hits", 8)?;
    let (t, prim) = body.split_at(n * 4);
    Ok(Hits {
        t: f32s(t).collect(),
        prim: prim
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
    })
}

/// Writes a `.rays` file to `w`.
pub fn write_rays(mut w: impl Write, rays: &[SpecRay]) -> Result<(), SpecError> {
    Ok(w.write_all(&encode_rays(rays)?)?)
}

/// Reads a `.rays` file from `r` (to its end).
pub fn read_rays(mut r: impl Read) -> Result<Vec<SpecRay>, SpecError> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)?;
    decode_rays(&bytes)
}

/// Writes a `.hits` file to `w`.
pub fn write_hits(mut w: impl Write, hits: &Hits) -> Result<(), SpecError> {
    Ok(w.write_all(&encode_hits(hits)?)?)
}

/// Reads a `.hits` file from `r` (to its end).
pub fn read_hits(mut r: impl Read) -> Result<Hits, SpecError> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)?;
    decode_hits(&bytes)
}

/// Saves `rays` as a `.rays` file at `path`; errors name the file.
pub fn save_rays(path: impl AsRef<Path>, rays: &[SpecRay]) -> Result<(), SpecError> {
    let path = path.as_ref();
    encode_rays(rays)
        .and_then(|bytes| Ok(fs::write(path, bytes)?))
        .map_err(|e| e.in_file(path))
}

/// Loads the `.rays` file at `path`; errors name the file.
pub fn load_rays(path: impl AsRef<Path>) -> Result<Vec<SpecRay>, SpecError> {
    let path = path.as_ref();
    fs::read(path)
        .map_err(SpecError::from)
        .and_then(|bytes| decode_rays(&bytes))
        .map_err(|e| e.in_file(path))
}

/// Saves `hits` as a `.hits` file at `path`; errors name the file.
pub fn save_hits(path: impl AsRef<Path>, hits: &Hits) -> Result<(), SpecError> {
    let path = path.as_ref();
    encode_hits(hits)
        .and_then(|bytes| Ok(fs::write(path, bytes)?))
        .map_err(|e| e.in_file(path))
}

/// Loads the `.hits` file at `path`; errors name the file.
pub fn load_hits(path: impl AsRef<Path>) -> Result<Hits, SpecError> {
    let path = path.as_ref();
    fs::read(path)
        .map_err(SpecError::from)
        .and_then(|bytes| decode_hits(&bytes))
        .map_err(|e| e.in_file(path))
}
