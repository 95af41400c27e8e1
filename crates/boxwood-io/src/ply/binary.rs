//! Binary PLY bodies of any layout, element by element through `ply-rs-bw`.

use std::io::ErrorKind;

use boxwood::Vec3;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{Encoding, Property, PropertyAccess, PropertyAccessResult};

use super::{add_indices, position, Layout, Role};
use crate::faces::TriangleSink;
use crate::{Format, LoadError, Location};

/// One record of any element: the coordinates and the index list, whatever else it holds.
#[derive(Debug)]
pub(super) struct Record {
    xyz: [f64; 3],
    indices: Vec<i64>,
}

impl PropertyAccess for Record {
    fn new() -> Self {
        Record {
            xyz: [0.0; 3],
            indices: Vec::new(),
        }
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let axis = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            "vertex_indices" | "vertex_index" => {
                self.indices = match property {
                    Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
                    Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
                    Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
                    Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
                    Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
                    Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
                    // The header check turned float lists away already.
                    _ => return PropertyAccessResult::Ignored,
                };
                return PropertyAccessResult::Set;
            }
            _ => return PropertyAccessResult::Ignored,
        };
        self.xyz[axis] = match property {
            Property::Char(v) => f64::from(v),
            Property::UChar(v) => f64::from(v),
            Property::Short(v) => f64::from(v),
            Property::UShort(v) => f64::from(v),
            Property::Int(v) => f64::from(v),
            Property::UInt(v) => f64::from(v),
            Property::Float(v) => f64::from(v),
            Property::Double(v) => v,
            _ => return PropertyAccessResult::Ignored,
        };
        PropertyAccessResult::Set
    }
}

pub(super) fn read_body(
    body: &[u8],
    layout: &Layout,
    file: &str,
    positions: &mut Vec<Vec3>,
    sink: &mut TriangleSink<'_>,
) -> Result<(), LoadError> {
    let parser = Parser::<Record>::new();
    let big_endian = layout.header.encoding == Encoding::BinaryBigEndian;
    let mut rest = body;
    for ((name, element), &role) in layout.header.elements.iter().zip(&layout.roles) {
        if element.properties.is_empty() {
            // Its records take no bytes: counting to a forged 10^18 would only waste time.
            continue;
        }
        for index in 0..element.count {
            let start = layout.header_len + (body.len() - rest.len());
            let record = if big_endian {
                parser.read_big_endian_element(&mut rest, element)
            } else {
                parser.read_little_endian_element(&mut rest, element)
            };
            let record = record.map_err(|e| {
                let at = Location::record(name, index, None);
                if e.kind() == ErrorKind::UnexpectedEof {
                    LoadError::Truncated {
                        file: file.to_owned(),
                        format: Format::Ply,
                        reason: format!(
                            "{at} of {} starts at byte {start}, but the data ends at byte {}",
                            element.count,
                            layout.header_len + body.len()
                        ),
                    }
                } else {
                    LoadError::Syntax {
                        file: file.to_owned(),
                        at,
                        reason: format!("at byte {start}: {e}"),
                    }
                }
            })?;
            match role {
                Role::Vertex => positions.push(position(record.xyz)),
                Role::Face | Role::Strips => add_indices(sink, role, &record.indices, || {
                    Location::record(name, index, None)
                })?,
                Role::Skip => {}
            }
        }
    }
    Ok(())
}
