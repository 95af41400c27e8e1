//! Indexed triangle meshes, validated on construction.

use glam::Vec3;

use crate::{Aabb, Error};

/// An indexed triangle mesh: positions and one `[u32; 3]` per triangle.
///
/// [`TriangleMesh::new`] checks what every query relies on: finite positions and indices in range.
/// Degenerate (zero-area) triangles are allowed: they keep their index and are never hit.
///
/// ```
/// use boxwood::{TriangleMesh, Vec3};
/// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
/// assert_eq!(mesh.triangle_count(), 1);
/// assert!(TriangleMesh::new(vec![Vec3::ZERO], vec![[0, 1, 2]]).is_err());
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    positions: Vec<Vec3>,
    indices: Vec<[u32; 3]>,
}

impl TriangleMesh {
    pub fn new(positions: Vec<Vec3>, indices: Vec<[u32; 3]>) -> Result<Self, Error> {
        if let Some((vertex, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(Error::NonFiniteVertex {
                vertex,
                position: p.to_array(),
            });
        }
        let n = positions.len();
        for (triangle, tri) in indices.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(Error::IndexOutOfRange {
                    triangle,
                    index,
                    vertex_count: n,
                });
            }
        }
        if n > u32::MAX as usize || indices.len() >= u32::MAX as usize {
            return Err(Error::TooLarge {
                count: n.max(indices.len()),
            });
        }
        Ok(Self { positions, indices })
    }

    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    pub fn indices(&self) -> &[[u32; 3]] {
        &self.indices
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// The three corners of triangle `i`.
    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[i];
        // SAFETY: `new` checked every index against the positions, and neither changes after.
        let corner = |k: u32| unsafe { *self.positions.get_unchecked(k as usize) };
        [corner(a), corner(b), corner(c)]
    }

    /// The box of every vertex referenced by a triangle (unreferenced vertices do not count).
    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::EMPTY;
        for tri in &self.indices {
            for &k in tri {
                b.grow(self.positions[k as usize]);
            }
        }
        b
    }

    /// One box per triangle, the input of every builder.
    pub fn triangle_bounds(&self) -> Vec<Aabb> {
        // In parallel: a refit computes these every frame.
        crate::parallel::map(&self.indices, |t| {
            Aabb::from_points(t.map(|k| self.positions[k as usize]))
        })
    }

    /// Takes the mesh apart into positions and indices.
    pub fn into_parts(self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        (self.positions, self.indices)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_non_finite_vertices() {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let e =
                TriangleMesh::new(vec![Vec3::ZERO, Vec3::new(0.0, bad, 0.0)], vec![]).unwrap_err();
            assert!(matches!(e, Error::NonFiniteVertex { vertex: 1, .. }), "{e}");
        }
    }

    #[test]
    fn rejects_out_of_range_index() {
        let e = TriangleMesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 2], [2, 3, 0]]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "triangle 1 uses vertex 3, but the mesh has only 3 vertices"
        );
    }

    #[test]
    fn empty_mesh_is_valid() {
        let m = TriangleMesh::new(vec![], vec![]).unwrap();
        assert!(m.is_empty());
        assert!(m.bounds().is_empty());
    }

    #[test]
    fn bounds_ignore_unreferenced_vertices() {
        let m = TriangleMesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::splat(100.0)],
            vec![[0, 1, 2]],
        )
        .unwrap();
        assert_eq!(m.bounds(), Aabb::new(Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0)));
    }
}
