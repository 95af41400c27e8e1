//! Wavefront OBJ through `tobj`, positions and faces only.
//!
//! The text is first cut down to its `v` and `f` lines (every other line becomes blank, so line
//! numbers stay true), for three reasons: `tobj` reports errors without a line, which we can then
//! count ourselves; texture and normal indices are where `tobj` can overflow arithmetic on
//! hostile input; and without `o`/`g`/`usemtl` it returns a single model, so a vertex shared by
//! two groups is not duplicated. Polygons become fans `(v0, vi, vi+1)` in `tobj`; vertices come
//! out in order of first use, and vertices no face uses are dropped.

use std::io::{self, BufRead, Read};

use boxwood::{TriangleMesh, Vec3};

use crate::faces::finish;
use crate::{LoadError, Location};

/// Reads a whole OBJ file from memory.
pub(crate) fn read(bytes: &[u8], file: &str) -> Result<TriangleMesh, LoadError> {
    let text = positions_and_faces(bytes, file)?;
    let mut reader = LineCounter {
        data: &text,
        pos: 0,
    };
    // `tobj`'s `merging`/`reordering` features add fields, and another crate may turn them on.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let loaded = tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    });
    let (models, _materials) = loaded.map_err(|e| {
        let line = text[..reader.pos].iter().filter(|&&b| b == b'\n').count();
        locate(e, &text, line, file)
    })?;

    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for model in models {
        let base = positions.len() as u32;
        let mesh = model.mesh;
        positions.extend(
            mesh.positions
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2])),
        );
        triangles.extend(
            mesh.indices
                .chunks_exact(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    finish(file, positions, triangles, |i| {
        // The mesh's vertex order is not the file's: look for the culprit in the text.
        first_non_finite_vertex(&text).unwrap_or(Location::record("vertex", i, None))
    })
}

/// The `v` (x y z, or x y z w) and `f` lines of the file, each other line left blank; a face
/// with fewer than three corners is an error here, since `tobj` would make it a triangle.
fn positions_and_faces(bytes: &[u8], file: &str) -> Result<Vec<u8>, LoadError> {
    let mut out = Vec::with_capacity(bytes.len());
    let mut faces = 0;
    for (k, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        // Names and comments may be in any encoding; the lines we keep are ASCII when valid.
        let line = String::from_utf8_lossy(raw);
        let mut tokens = line.split_whitespace();
        match tokens.next() {
            Some("v") => {
                let coords: Vec<&str> = tokens.collect();
                // Three coordinates, a fourth is the weight w; more are colours we do not keep.
                let keep = if coords.len() == 4 { 4 } else { 3 };
                out.push(b'v');
                for c in coords.iter().take(keep) {
                    out.push(b' ');
                    out.extend_from_slice(c.as_bytes());
                }
            }
            Some("f") => {
                let corners: Vec<&str> = tokens.collect();
                if corners.len() < 3 {
                    return Err(LoadError::TooFewVertices {
                        file: file.to_owned(),
                        at: Location::record("face", faces, Some(k + 1)),
                        count: corners.len(),
                    });
                }
                faces += 1;
                out.push(b'f');
                for c in corners {
                    out.push(b' ');
                    out.extend_from_slice(c.as_bytes());
                }
            }
            _ => {}
        }
        out.push(b'\n');
    }
    Ok(out)
}

/// Turns a `tobj` error into one that says where; `line` is the line `tobj` had just read.
fn locate(error: tobj::LoadError, text: &[u8], line: usize, file: &str) -> LoadError {
    if matches!(error, tobj::LoadError::FaceVertexOutOfBounds) {
        // Raised when a model is closed, after its last line: find the face ourselves.
        if let Some(e) = first_bad_index(text, file) {
            return e;
        }
    }
    LoadError::Syntax {
        file: file.to_owned(),
        at: Location::Line(line.max(1)),
        reason: error.to_string(),
    }
}

fn lines(text: &[u8]) -> impl Iterator<Item = (usize, &str)> {
    // `text` is made of lossily decoded lines, so it is valid UTF-8.
    text.split(|&b| b == b'\n')
        .enumerate()
        .map(|(k, l)| (k + 1, std::str::from_utf8(l).unwrap_or("")))
}

/// The first face corner that names no vertex, resolving negative indices as OBJ does (`-1` is
/// the latest vertex so far).
fn first_bad_index(text: &[u8], file: &str) -> Option<LoadError> {
    let total = lines(text).filter(|(_, l)| l.starts_with("v ")).count();
    let mut seen = 0i64;
    let mut face = 0;
    for (line, l) in lines(text) {
        if l.starts_with("v ") {
            seen += 1;
        } else if let Some(corners) = l.strip_prefix("f ") {
            for corner in corners.split_whitespace() {
                let Some(Ok(index)) = corner.split('/').next().map(str::parse::<i64>) else {
                    continue;
                };
                let resolved = if index < 0 { seen + index } else { index - 1 };
                if resolved < 0 || resolved >= total as i64 {
                    return Some(LoadError::IndexOutOfRange {
                        file: file.to_owned(),
                        at: Location::record("face", face, Some(line)),
                        index,
                        vertex_count: total,
                    });
                }
            }
            face += 1;
        }
    }
    None
}

/// Where the first `v` line with a NaN or infinite coordinate is.
fn first_non_finite_vertex(text: &[u8]) -> Option<Location> {
    let mut vertex = 0;
    for (line, l) in lines(text) {
        let Some(coords) = l.strip_prefix("v ") else {
            continue;
        };
        let values: Vec<f32> = coords
            .split_whitespace()
            .filter_map(|c| c.parse().ok())
            .collect();
        let w = values.get(3).copied().unwrap_or(1.0);
        if values.iter().take(3).any(|&c| !(c / w).is_finite()) {
            return Some(Location::record("vertex", vertex, Some(line)));
        }
        vertex += 1;
    }
    None
}

/// A `BufRead` over memory that remembers how far it has been read, to find the failing line.
struct LineCounter<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Read for LineCounter<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = (&self.data[self.pos..]).read(buf)?;
        self.pos += n;
        Ok(n)
    }
}

impl BufRead for LineCounter<'_> {
    fn fill_buf(&mut self) -> io::Result<&[u8]> {
        Ok(&self.data[self.pos..])
    }

    fn consume(&mut self, amount: usize) {
        self.pos = (self.pos + amount).min(self.data.len());
    }
}
