//! Polygons and triangle strips to checked triangles, and the final [`TriangleMesh`].

use boxwood::{TriangleMesh, Vec3};

use crate::{LoadError, Location};

/// Collects triangles, checking each index against the vertex count as it comes, so that an
/// error names the face of the file rather than a triangle made from it.
pub(crate) struct TriangleSink<'a> {
    file: &'a str,
    vertex_count: usize,
    pub(crate) triangles: Vec<[u32; 3]>,
}

impl<'a> TriangleSink<'a> {
    pub(crate) fn new(file: &'a str, vertex_count: usize) -> Self {
        Self {
            file,
            vertex_count,
            triangles: Vec::new(),
        }
    }

    fn check(&self, index: i64, at: impl FnOnce() -> Location) -> Result<u32, LoadError> {
        match usize::try_from(index) {
            Ok(i) if i < self.vertex_count => Ok(i as u32),
            _ => Err(LoadError::IndexOutOfRange {
                file: self.file.to_owned(),
                at: at(),
                index,
                vertex_count: self.vertex_count,
            }),
        }
    }

    /// Adds a polygon as the fan `(v0, vi, vi+1)`: a triangle stays as it is, a quad gives two.
    pub(crate) fn polygon(
        &mut self,
        indices: &[i64],
        at: impl Fn() -> Location,
    ) -> Result<(), LoadError> {
        if indices.len() < 3 {
            return Err(LoadError::TooFewVertices {
                file: self.file.to_owned(),
                at: at(),
                count: indices.len(),
            });
        }
        let mut corners = Vec::with_capacity(indices.len());
        for &i in indices {
            corners.push(self.check(i, &at)?);
        }
        for w in corners[1..].windows(2) {
            self.triangles.push([corners[0], w[0], w[1]]);
        }
        Ok(())
    }

    /// Adds a Stanford triangle strip: `-1` restarts it, every other triangle is flipped so all
    /// keep one winding, and the degenerate triangles that stitch strips together (a repeated
    /// index) are dropped.
    pub(crate) fn strip(
        &mut self,
        indices: &[i64],
        at: impl Fn() -> Location,
    ) -> Result<(), LoadError> {
        for run in indices.split(|&i| i == -1) {
            let mut corners = Vec::with_capacity(run.len());
            for &i in run {
                corners.push(self.check(i, &at)?);
            }
            for (k, w) in corners.windows(3).enumerate() {
                let [a, b, c] = [w[0], w[1], w[2]];
                if a == b || b == c || a == c {
                    continue;
                }
                self.triangles
                    .push(if k % 2 == 0 { [a, b, c] } else { [b, a, c] });
            }
        }
        Ok(())
    }
}

/// Builds the mesh, turning the core crate's complaints into errors that name the file;
/// `vertex_at` says where vertex `i` sits in it.
pub(crate) fn finish(
    file: &str,
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    vertex_at: impl Fn(usize) -> Location,
) -> Result<TriangleMesh, LoadError> {
    TriangleMesh::new(positions, triangles).map_err(|e| match e {
        boxwood::Error::NonFiniteVertex { vertex, position } => LoadError::NonFiniteVertex {
            file: file.to_owned(),
            at: vertex_at(vertex),
            position,
        },
        source => LoadError::InvalidMesh {
            file: file.to_owned(),
            source,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at() -> Location {
        Location::record("face", 0, None)
    }

    #[test]
    fn polygons_are_fans() {
        let mut s = TriangleSink::new("t", 5);
        s.polygon(&[0, 1, 2], at).unwrap();
        s.polygon(&[0, 1, 2, 3, 4], at).unwrap();
        assert_eq!(
            s.triangles,
            vec![[0, 1, 2], [0, 1, 2], [0, 2, 3], [0, 3, 4]]
        );
    }

    #[test]
    fn polygon_errors_name_the_face() {
        let mut s = TriangleSink::new("t.ply", 3);
        let e = s.polygon(&[0, 1], at).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.ply: face 0 has only 2 vertices (a face needs at least 3)"
        );
        let e = s.polygon(&[0, 1, -2], at).unwrap_err();
        assert!(e.to_string().contains("uses vertex -2"), "{e}");
        let e = s.polygon(&[0, 1, 3], at).unwrap_err();
        assert!(e.to_string().contains("only 3 vertices"), "{e}");
        assert!(s.triangles.is_empty());
    }

    #[test]
    fn strips_alternate_winding_and_drop_stitches() {
        let mut s = TriangleSink::new("t", 6);
        // 0 1 2 3 gives (0,1,2) and the flipped (2,1,3); the restart begins a new parity;
        // 4 4 5 only stitches and is dropped.
        s.strip(&[0, 1, 2, 3, -1, 3, 4, 5, -1, 4, 4, 5, -1], at)
            .unwrap();
        assert_eq!(s.triangles, vec![[0, 1, 2], [2, 1, 3], [3, 4, 5]]);
        assert!(s.strip(&[0, 1, 9], at).is_err());
        assert!(s.strip(&[0, 1, -3], at).is_err());
    }
}
