//! Stanford PLY: the header is parsed by `ply-rs-bw`; the body goes to one of three readers.
//!
//! * [`fast`]: the exact layout of boxwood's own files and of `shared/data/meshes/tri`
//!   (binary little endian, `float x, y, z` only, one `uchar`-counted index list per face), read
//!   straight from the bytes, since it is what big meshes come in.
//! * [`binary`]: any other binary layout, element by element through `ply-rs-bw`.
//! * [`ascii`]: a tokenizer of our own, because the `ply-rs-bw` grammar rejects `nan`, `inf`,
//!   `.5` and `1.`, and a NaN in an unused property (a normal, say) should not sink the file.

mod ascii;
mod binary;
mod fast;
mod write;

use boxwood::{TriangleMesh, Vec3};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Encoding, Header, PropertyType, ScalarType};

use crate::faces::{finish, TriangleSink};
use crate::{Format, LoadError, Location};

pub(crate) use write::write_ply;

/// What an element of the file means to us.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    /// `vertex`: positions are taken from `x`, `y` and `z`.
    Vertex,
    /// `face`: one polygon per record.
    Face,
    /// `tristrips`: triangle strips with `-1` restarts.
    Strips,
    /// Anything else is read past.
    Skip,
}

/// The header, read and checked: which element plays which role, and what each index list is
/// called.
struct Layout {
    header: Header,
    roles: Vec<Role>,
    /// The index list of each element (`vertex_indices` or `vertex_index`), if it has a role.
    lists: Vec<Option<String>>,
    vertex_count: usize,
    /// Bytes taken by the header, including `end_header\n`.
    header_len: usize,
    /// Lines taken by the header, so that the first body line is `header_lines + 1`.
    header_lines: usize,
}

/// Reads a whole PLY file from memory.
pub(crate) fn read(bytes: &[u8], file: &str) -> Result<TriangleMesh, LoadError> {
    read_with(bytes, file, true)
}

/// [`read`], with the fast path switched off for tests that compare both paths.
fn read_with(bytes: &[u8], file: &str, allow_fast: bool) -> Result<TriangleMesh, LoadError> {
    let layout = parse_header(bytes, file)?;
    let body = &bytes[layout.header_len..];
    let mut positions = Vec::new();
    let mut sink = TriangleSink::new(file, layout.vertex_count);
    let ascii = layout.header.encoding == Encoding::Ascii;
    if ascii {
        ascii::read_body(body, &layout, file, &mut positions, &mut sink)?;
    } else if allow_fast && fast::applies(&layout) {
        fast::read_body(body, &layout, file, &mut positions, &mut sink)?;
    } else {
        binary::read_body(body, &layout, file, &mut positions, &mut sink)?;
    }
    // The ASCII reader checks positions itself, with lines; this catches binary ones.
    finish(file, positions, sink.triangles, |i| {
        Location::record("vertex", i, None)
    })
}

fn parse_header(bytes: &[u8], file: &str) -> Result<Layout, LoadError> {
    let header_error = |reason: String| LoadError::Header {
        file: file.to_owned(),
        format: Format::Ply,
        reason,
    };
    let missing = |reason: String| LoadError::MissingProperty {
        file: file.to_owned(),
        reason,
    };
    if bytes.is_empty() {
        return Err(header_error("the file is empty".into()));
    }
    let mut reader = Reader::new(bytes);
    let header = Parser::<binary::Record>::new()
        .read_header(&mut reader)
        .map_err(|e| header_error(summarize(&e)))?;
    let header_len = bytes.len() - reader.get_ref().len();
    let header_lines = bytes[..header_len].iter().filter(|&&b| b == b'\n').count();

    let mut roles = Vec::new();
    let mut lists = Vec::new();
    let mut vertex_count = None;
    for (name, element) in &header.elements {
        let role = match name.as_str() {
            "vertex" => Role::Vertex,
            "face" => Role::Face,
            "tristrips" => Role::Strips,
            _ => Role::Skip,
        };
        let mut list = None;
        match role {
            Role::Vertex => {
                for axis in ["x", "y", "z"] {
                    match element.properties.get(axis).map(|p| &p.data_type) {
                        Some(PropertyType::Scalar(_)) => {}
                        Some(PropertyType::List(..)) => {
                            return Err(missing(format!(
                                "property '{axis}' of element 'vertex' is a list, not a number"
                            )))
                        }
                        None => {
                            return Err(missing(format!(
                                "element 'vertex' has no property '{axis}'"
                            )))
                        }
                    }
                }
                vertex_count = Some(element.count);
            }
            Role::Face | Role::Strips => {
                list = Some(index_list(name, element).map_err(missing)?);
            }
            Role::Skip => {}
        }
        roles.push(role);
        lists.push(list);
    }
    let vertex_count =
        vertex_count.ok_or_else(|| missing("the header declares no 'vertex' element".into()))?;
    Ok(Layout {
        header,
        roles,
        lists,
        vertex_count,
        header_len,
        header_lines,
    })
}

/// A one-line account of a `ply-rs-bw` header error: its own message spans several lines and
/// ends in a dump of the grammar's expected tokens.
fn summarize(error: &ply_rs_bw::parser::ParseError) -> String {
    let message = error.to_string();
    let mut parts = message.split("\n\t");
    let what = parts.next().unwrap_or_default();
    let what = what
        .split_once(": ")
        .filter(|_| error.line().is_some())
        .map_or(what, |(_, w)| w);
    let text = parts
        .find_map(|p| p.strip_prefix("String: "))
        .map(|t| t.trim_matches(|c: char| c == '\'' || c.is_whitespace()));
    let mut out = match error.line() {
        Some(line) => format!("line {line}: {what}"),
        None => what.to_owned(),
    };
    if let Some(text) = text {
        out.push_str(&format!(" ('{text}')"));
    }
    out
}

/// The name of the integer list that holds the indices of a `face` or `tristrips` element.
fn index_list(name: &str, element: &ElementDef) -> Result<String, String> {
    let Some(p) = ["vertex_indices", "vertex_index"]
        .iter()
        .find_map(|n| element.properties.get(*n))
    else {
        return Err(format!(
            "element '{name}' has no 'vertex_indices' (or 'vertex_index') property"
        ));
    };
    match &p.data_type {
        PropertyType::List(_, ScalarType::Float | ScalarType::Double) => Err(format!(
            "property '{}' of element '{name}' is a list of floats, not of integers",
            p.name
        )),
        PropertyType::List(..) => Ok(p.name.clone()),
        PropertyType::Scalar(_) => Err(format!(
            "property '{}' of element '{name}' is a number, not a list",
            p.name
        )),
    }
}

/// Adds one record of a `face` or `tristrips` element.
fn add_indices(
    sink: &mut TriangleSink<'_>,
    role: Role,
    indices: &[i64],
    at: impl Fn() -> Location,
) -> Result<(), LoadError> {
    match role {
        Role::Face => sink.polygon(indices, at),
        Role::Strips => sink.strip(indices, at),
        Role::Vertex | Role::Skip => Ok(()),
    }
}

/// `f64` to `f32` for positions: out-of-range doubles become infinite and are then reported.
fn position(p: [f64; 3]) -> Vec3 {
    Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)
}

#[cfg(test)]
mod tests;
