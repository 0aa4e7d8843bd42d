//! Labelled triangle meshes: the geometry of a scene with, for every triangle, its mpcat40
//! category, its instance and its colour.

use crate::category::Category;
use crate::geometry::Obb;

/// A triangle mesh in the world frame (z up, metres) with per-triangle labels.
///
/// Instance 0 means "no instance" (structure that is not an annotated object); an object's
/// instance id is its object id in the scene's ground truth.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The category of each triangle.
    pub categories: Vec<Category>,
    /// The instance of each triangle (0 = none).
    pub instances: Vec<u32>,
    /// The colour of each triangle (sRGB).
    pub colours: Vec<[u8; 3]>,
}

/// What a triangle added to a mesh is: its category, instance and colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// The category.
    pub category: Category,
    /// The instance (0 = none).
    pub instance: u32,
    /// The colour.
    pub colour: [u8; 3],
}

impl TriMesh {
    /// An empty mesh.
    pub fn new() -> Self {
        Self::default()
    }

    /// The number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether the mesh has no triangle.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Adds a triangle with its labels.
    pub fn push_triangle(&mut self, corners: [[f32; 3]; 3], surface: Surface) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&corners);
        self.triangles.push([base, base + 1, base + 2]);
        self.push_labels(surface);
    }

    fn push_labels(&mut self, surface: Surface) {
        self.categories.push(surface.category);
        self.instances.push(surface.instance);
        self.colours.push(surface.colour);
    }

    /// Adds a planar quad `a b c d` (counter-clockwise seen from the side it faces) as two
    /// triangles.
    pub fn push_quad(&mut self, quad: [[f64; 3]; 4], surface: Surface) {
        let base = self.positions.len() as u32;
        self.positions.extend(quad.iter().map(|p| to_f32(*p)));
        self.triangles.push([base, base + 1, base + 2]);
        self.triangles.push([base, base + 2, base + 3]);
        self.push_labels(surface);
        self.push_labels(surface);
    }

    /// Adds the six faces of a box (12 triangles, outward facing). Faces are not shared between
    /// boxes, so every box keeps its own flat colour.
    pub fn push_box(&mut self, obb: &Obb, surface: Surface) {
        let c = obb.corners();
        // Corner k has bit i set when it lies on the + side of axis i.
        const FACES: [[usize; 4]; 6] = [
            [0, 4, 6, 2], // −axis0
            [1, 3, 7, 5], // +axis0
            [0, 1, 5, 4], // −axis1
            [2, 6, 7, 3], // +axis1
            [0, 2, 3, 1], // −axis2
            [4, 5, 7, 6], // +axis2
        ];
        for f in FACES {
            self.push_quad([c[f[0]], c[f[1]], c[f[2]], c[f[3]]], surface);
        }
    }

    /// The mesh with every triangle cut into `n²` smaller ones with the same labels (`n ≥ 1`):
    /// the same surfaces with more triangles, for timing renderers at a real scan's size.
    pub fn subdivided(&self, n: usize) -> TriMesh {
        let n = n.max(1);
        let mut out = TriMesh::new();
        for t in 0..self.len() {
            let [a, b, c] = self.triangle(t);
            let s = Surface {
                category: self.categories[t],
                instance: self.instances[t],
                colour: self.colours[t],
            };
            let p = |i: usize, j: usize| -> [f32; 3] {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                std::array::from_fn(|d| a[d] + (b[d] - a[d]) * u + (c[d] - a[d]) * v)
            };
            for i in 0..n {
                for j in 0..n - i {
                    out.push_triangle([p(i, j), p(i + 1, j), p(i, j + 1)], s);
                    if i + j + 1 < n {
                        out.push_triangle([p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)], s);
                    }
                }
            }
        }
        out
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        self.categories.extend_from_slice(&other.categories);
        self.instances.extend_from_slice(&other.instances);
        self.colours.extend_from_slice(&other.colours);
    }

    /// The corners of a triangle.
    pub fn triangle(&self, index: usize) -> [[f32; 3]; 3] {
        let t = self.triangles[index];
        [
            self.positions[t[0] as usize],
            self.positions[t[1] as usize],
            self.positions[t[2] as usize],
        ]
    }

    /// The unit normal of a triangle (zero for a degenerate one).
    pub fn normal(&self, index: usize) -> [f32; 3] {
        let n = triangle_cross(self.triangle(index));
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len == 0.0 {
            [0.0; 3]
        } else {
            [n[0] / len, n[1] / len, n[2] / len]
        }
    }

    /// The area of a triangle.
    pub fn area(&self, index: usize) -> f32 {
        let n = triangle_cross(self.triangle(index));
        0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
    }

    /// The axis-aligned bounds `(lo, hi)` of the vertices (`None` when empty).
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.positions.first()?;
        let mut lo = first;
        let mut hi = first;
        for p in &self.positions {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        Some((lo, hi))
    }

    /// Checks that every index is in range and every label list has one entry per triangle.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.triangles.len();
        for (name, len) in [
            ("categories", self.categories.len()),
            ("instances", self.instances.len()),
            ("colours", self.colours.len()),
        ] {
            if len != n {
                return Err(format!("{n} triangles but {len} {name}"));
            }
        }
        let v = self.positions.len() as u32;
        if let Some((i, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&k| k >= v))
        {
            return Err(format!(
                "triangle {i} uses vertex {:?} but there are {v} vertices",
                t
            ));
        }
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| p.iter().any(|x| !x.is_finite()))
        {
            return Err(format!("vertex {i} is not finite"));
        }
        Ok(())
    }
}

/// `(b − a) × (c − a)` of a triangle `a b c`: normal to it (counter-clockwise side), twice its
/// area long.
pub fn triangle_cross([a, b, c]: [[f32; 3]; 3]) -> [f32; 3] {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

fn to_f32(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_has_twelve_outward_triangles() {
        let mut m = TriMesh::new();
        let obb = Obb::from_corners([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]);
        let s = Surface {
            category: Category::WALL,
            instance: 0,
            colour: [1, 2, 3],
        };
        m.push_box(&obb, s);
        assert_eq!(m.len(), 12);
        m.validate().unwrap();
        let total: f32 = (0..m.len()).map(|i| m.area(i)).sum();
        assert!((total - 22.0).abs() < 1e-4);
        // Every normal points away from the centre.
        for i in 0..m.len() {
            let n = m.normal(i);
            let t = m.triangle(i);
            let c = [
                (t[0][0] + t[1][0] + t[2][0]) / 3.0 - 0.5,
                (t[0][1] + t[1][1] + t[2][1]) / 3.0 - 1.0,
                (t[0][2] + t[1][2] + t[2][2]) / 3.0 - 1.5,
            ];
            assert!(
                n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0.0,
                "triangle {i}"
            );
        }
    }
}
