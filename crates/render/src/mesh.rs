//! Triangle meshes as the renderer (and the physics code) see them: f64
//! positions for exact mass properties, plus the prepared parry `TriMesh`
//! (with its BVH) and per-corner shading normals and UVs for rendering.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::math::Vector;
use parry3d::shape::TriMesh;

use crate::convert;

/// Why a mesh was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error("mesh has no triangles, expected at least one")]
    NoTriangles,
    #[error(
        "mesh triangle {triangle} uses vertex {index}, but the mesh has only {vertices} vertices"
    )]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    #[error("mesh vertex {vertex} is {value:?}, expected finite coordinates")]
    NotFinite { vertex: usize, value: [f64; 3] },
    #[error("mesh has {got} texture coordinates, expected one per vertex ({expected})")]
    UvCount { got: usize, expected: usize },
    #[error("mesh texture coordinate {vertex} is {value:?}, expected finite numbers")]
    UvNotFinite { vertex: usize, value: [f64; 2] },
    #[error("mesh has {vertices} vertices, more than the {max} a u32 index can address")]
    TooManyVertices { vertices: usize, max: usize },
    #[error("mesh could not be prepared for ray casting: {0}")]
    Parry(String),
}

/// Smooth normals are averaged only across edges flatter than this, so a box
/// keeps its sharp corners while a tessellated cylinder looks round.
const CREASE_ANGLE_DEGREES: f64 = 50.0;

/// A triangle mesh with outward (counter-clockwise seen from outside)
/// winding. Shading normals are computed per corner: smooth across edges
/// flatter than 50 degrees (vertices are welded by position for this, so UV
/// seams stay smooth), sharp across creases.
#[derive(Clone)]
pub struct Mesh {
    positions: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    uvs: Option<Vec<[f64; 2]>>,
    pub(crate) trimesh: TriMesh,
    /// Outward unit face normals from the winding (zero for degenerate faces).
    pub(crate) face_normals: Vec<Vector>,
    pub(crate) corner_normals: Vec<[Vector; 3]>,
    pub(crate) corner_uvs: Option<Vec<[[f32; 2]; 3]>>,
}

impl std::fmt::Debug for Mesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mesh")
            .field("vertices", &self.positions.len())
            .field("triangles", &self.triangles.len())
            .field("has_uvs", &self.uvs.is_some())
            .finish()
    }
}

impl Mesh {
    pub fn new(positions: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        Self::build(positions, triangles, None)
    }

    /// A mesh with one texture coordinate per vertex.
    pub fn with_uvs(
        positions: Vec<Point3<f64>>,
        triangles: Vec<[u32; 3]>,
        uvs: Vec<[f64; 2]>,
    ) -> Result<Self, MeshError> {
        Self::build(positions, triangles, Some(uvs))
    }

    fn build(
        positions: Vec<Point3<f64>>,
        triangles: Vec<[u32; 3]>,
        uvs: Option<Vec<[f64; 2]>>,
    ) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        if positions.len() > u32::MAX as usize {
            return Err(MeshError::TooManyVertices {
                vertices: positions.len(),
                max: u32::MAX as usize,
            });
        }
        for (vertex, p) in positions.iter().enumerate() {
            // f32 is what parry casts against; beyond ~1e30 it overflows.
            if !p.iter().all(|c| c.is_finite() && c.abs() < 1e30) {
                return Err(MeshError::NotFinite {
                    vertex,
                    value: [p.x, p.y, p.z],
                });
            }
        }
        for (triangle, t) in triangles.iter().enumerate() {
            for &index in t {
                if index as usize >= positions.len() {
                    return Err(MeshError::IndexOutOfRange {
                        triangle,
                        index,
                        vertices: positions.len(),
                    });
                }
            }
        }
        if let Some(uvs) = &uvs {
            if uvs.len() != positions.len() {
                return Err(MeshError::UvCount {
                    got: uvs.len(),
                    expected: positions.len(),
                });
            }
            if let Some((vertex, uv)) = uvs
                .iter()
                .enumerate()
                .find(|(_, uv)| !(uv[0].is_finite() && uv[1].is_finite()))
            {
                return Err(MeshError::UvNotFinite { vertex, value: *uv });
            }
        }

        let face_normals_f64: Vec<(Vector3<f64>, f64)> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                let n = (b - a).cross(&(c - a));
                let area2 = n.norm();
                if area2 > 0.0 {
                    (n / area2, area2)
                } else {
                    (Vector3::zeros(), 0.0)
                }
            })
            .collect();
        let corner_normals = smooth_corner_normals(&positions, &triangles, &face_normals_f64);
        let corner_uvs = uvs.as_ref().map(|uvs| {
            triangles
                .iter()
                .map(|t| t.map(|i| uvs[i as usize].map(|c| c as f32)))
                .collect()
        });
        let trimesh = TriMesh::new(
            positions.iter().map(convert::point).collect(),
            triangles.clone(),
        )
        .map_err(|e| MeshError::Parry(e.to_string()))?;
        Ok(Self {
            face_normals: face_normals_f64
                .iter()
                .map(|(n, _)| convert::vector(n))
                .collect(),
            positions,
            triangles,
            uvs,
            trimesh,
            corner_normals,
            corner_uvs,
        })
    }

    pub fn positions(&self) -> &[Point3<f64>] {
        &self.positions
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    pub fn uvs(&self) -> Option<&[[f64; 2]]> {
        self.uvs.as_deref()
    }

    /// The prepared parry mesh (f32), e.g. for collision queries.
    pub fn trimesh(&self) -> &TriMesh {
        &self.trimesh
    }

    /// Axis-aligned bounds (min, max) of the vertices.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
        let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
        for p in &self.positions {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }

    /// This mesh with every vertex moved by `iso` (UVs kept).
    pub fn transformed(&self, iso: &Isometry3<f64>) -> Result<Mesh, MeshError> {
        let positions = self.positions.iter().map(|p| iso * p).collect();
        Self::build(positions, self.triangles.clone(), self.uvs.clone())
    }

    /// This mesh scaled about the origin by `s` per axis (UVs kept). A
    /// negative product of the factors would turn the mesh inside out, so
    /// the winding is flipped in that case.
    pub fn scaled(&self, s: Vector3<f64>) -> Result<Mesh, MeshError> {
        let positions = self
            .positions
            .iter()
            .map(|p| Point3::new(p.x * s.x, p.y * s.y, p.z * s.z))
            .collect();
        let mut triangles = self.triangles.clone();
        if s.x * s.y * s.z < 0.0 {
            for t in &mut triangles {
                t.swap(1, 2);
            }
        }
        Self::build(positions, triangles, self.uvs.clone())
    }

    /// Several meshes, each moved by its isometry, as one (UVs dropped
    /// unless all have them).
    pub fn merged(parts: &[(&Mesh, Isometry3<f64>)]) -> Result<Mesh, MeshError> {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let all_uvs = parts.iter().all(|(m, _)| m.uvs.is_some());
        let mut uvs = Vec::new();
        for (mesh, iso) in parts {
            let base = positions.len() as u32;
            positions.extend(mesh.positions.iter().map(|p| iso * p));
            triangles.extend(mesh.triangles.iter().map(|t| t.map(|i| i + base)));
            if all_uvs {
                uvs.extend_from_slice(mesh.uvs.as_deref().unwrap_or(&[]));
            }
        }
        Self::build(positions, triangles, all_uvs.then_some(uvs))
    }
}

fn smooth_corner_normals(
    positions: &[Point3<f64>],
    triangles: &[[u32; 3]],
    faces: &[(Vector3<f64>, f64)],
) -> Vec<[Vector; 3]> {
    // Weld by position (to 0.1 µm) so duplicated seam vertices share normals.
    let key = |p: &Point3<f64>| p.coords.map(|c| (c * 1e7).round() as i64);
    let mut incident: HashMap<Vector3<i64>, Vec<usize>> = HashMap::new();
    for (f, t) in triangles.iter().enumerate() {
        for &i in t {
            incident
                .entry(key(&positions[i as usize]))
                .or_default()
                .push(f);
        }
    }
    let cos_crease = CREASE_ANGLE_DEGREES.to_radians().cos();
    triangles
        .iter()
        .enumerate()
        .map(|(f, t)| {
            let nf = faces[f].0;
            t.map(|i| {
                if nf == Vector3::zeros() {
                    return Vector::Z;
                }
                let mut sum = Vector3::zeros();
                if let Some(list) = incident.get(&key(&positions[i as usize])) {
                    for &g in list {
                        let (ng, area) = faces[g];
                        if ng.dot(&nf) >= cos_crease {
                            sum += ng * area;
                        }
                    }
                }
                let n = sum.try_normalize(1e-12).unwrap_or(nf);
                convert::vector(&n)
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        (
            vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
                Point3::new(0.0, 0.0, 1.0),
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        )
    }

    #[test]
    fn bad_meshes_are_named_errors() {
        let (p, _) = tetra();
        assert_eq!(
            Mesh::new(p.clone(), vec![]).unwrap_err(),
            MeshError::NoTriangles
        );
        let e = Mesh::new(p.clone(), vec![[0, 1, 9]]).unwrap_err();
        assert!(e.to_string().contains("vertex 9"), "{e}");
        let mut q = p.clone();
        q[2].y = f64::NAN;
        assert!(matches!(
            Mesh::new(q, vec![[0, 1, 2]]),
            Err(MeshError::NotFinite { vertex: 2, .. })
        ));
        assert!(matches!(
            Mesh::with_uvs(p, vec![[0, 1, 2]], vec![[0.0, 0.0]]),
            Err(MeshError::UvCount {
                got: 1,
                expected: 4
            })
        ));
    }

    #[test]
    fn sharp_corners_keep_face_normals() {
        let (p, t) = tetra();
        let m = Mesh::new(p, t).unwrap();
        // Tetrahedron dihedral angles are ~70 degrees: all creases.
        for (f, corners) in m.corner_normals.iter().enumerate() {
            for n in corners {
                assert!((*n - m.face_normals[f]).length() < 1e-6);
            }
        }
        // The bottom face (z = 0) points down, out of the solid.
        assert!((m.face_normals[0] - Vector::new(0.0, 0.0, -1.0)).length() < 1e-6);
    }
}
