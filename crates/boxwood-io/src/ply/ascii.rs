//! ASCII PLY bodies: one record per line, tokens split on whitespace and parsed by `str::parse`,
//! which takes what real writers emit (`nan`, `inf`, `.5`, `1.`, `1e-3`).

use boxwood::Vec3;
use ply_rs_bw::ply::PropertyType;

use super::{add_indices, position, Layout, Role};
use crate::faces::TriangleSink;
use crate::{Format, LoadError, Location};

pub(super) fn read_body(
    body: &[u8],
    layout: &Layout,
    file: &str,
    positions: &mut Vec<Vec3>,
    sink: &mut TriangleSink<'_>,
) -> Result<(), LoadError> {
    let first_line = layout.header_lines + 1;
    // Blank lines carry no record; skipping them is kinder than failing.
    let mut lines = body
        .split(|&b| b == b'\n')
        .enumerate()
        .map(|(k, text)| (first_line + k, text))
        .filter(|(_, text)| !text.iter().all(u8::is_ascii_whitespace));
    let mut indices = Vec::new();
    for (((name, element), &role), list) in layout
        .header
        .elements
        .iter()
        .zip(&layout.roles)
        .zip(&layout.lists)
    {
        for index in 0..element.count {
            let Some((line, text)) = lines.next() else {
                return Err(LoadError::Truncated {
                    file: file.to_owned(),
                    format: Format::Ply,
                    reason: format!(
                        "the header declares {} '{name}' records, but the data ends after {index}",
                        element.count
                    ),
                });
            };
            let at = || Location::record(name, index, Some(line));
            let syntax = |reason: String| LoadError::Syntax {
                file: file.to_owned(),
                at: at(),
                reason,
            };
            let text = std::str::from_utf8(text)
                .map_err(|_| syntax("the line is not valid UTF-8 text".into()))?;
            let mut tokens = text.split_ascii_whitespace();
            let mut xyz = [0.0f64; 3];
            indices.clear();
            for (pname, property) in &element.properties {
                let mut next = |what: &str| {
                    tokens.next().ok_or_else(|| {
                        syntax(format!(
                            "the line ends before the {what} of property '{pname}'"
                        ))
                    })
                };
                match &property.data_type {
                    PropertyType::Scalar(_) => {
                        let token = next("value")?;
                        let axis = match pname.as_str() {
                            "x" => 0,
                            "y" => 1,
                            "z" => 2,
                            _ => continue,
                        };
                        if role == Role::Vertex {
                            xyz[axis] = token.parse().map_err(|_| {
                                syntax(format!("'{token}' is not a number ('{pname}')"))
                            })?;
                        }
                    }
                    PropertyType::List(..) => {
                        let token = next("length")?;
                        let count: usize = token.parse().map_err(|_| {
                            syntax(format!("'{token}' is not a list length ('{pname}')"))
                        })?;
                        let wanted = list.as_deref() == Some(pname.as_str());
                        for _ in 0..count {
                            let token = next("items")?;
                            if wanted {
                                indices.push(token.parse().map_err(|_| {
                                    syntax(format!("'{token}' is not an integer index ('{pname}')"))
                                })?);
                            }
                        }
                    }
                }
            }
            match role {
                Role::Vertex => {
                    let p = position(xyz);
                    // Checked here rather than in the core crate so the error can give the line.
                    if !p.is_finite() {
                        return Err(LoadError::NonFiniteVertex {
                            file: file.to_owned(),
                            at: at(),
                            position: p.to_array(),
                        });
                    }
                    positions.push(p);
                }
                Role::Face | Role::Strips => add_indices(sink, role, &indices, at)?,
                Role::Skip => {}
            }
        }
    }
    Ok(())
}
