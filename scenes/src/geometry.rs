//! Geometry shared by scenes: oriented boxes and planar polygons, in the world frame (z up,
//! metres).

use serde::{Deserialize, Serialize};

/// An oriented box, as Matterport3D annotates objects: a centre, two unit axes in the box's
/// frame and the half-extents along `axis0`, `axis1` and their cross product.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Obb {
    /// The centre.
    pub center: [f64; 3],
    /// The first axis (unit length).
    pub axis0: [f64; 3],
    /// The second axis (unit length, orthogonal to `axis0`).
    pub axis1: [f64; 3],
    /// Half-extents along `axis0`, `axis1` and `axis0 × axis1`.
    pub radii: [f64; 3],
}

impl Obb {
    /// A box standing upright: turned by `yaw` about z (0 = `axis0` along +x,
    /// counter-clockwise positive, as a rotation of the x-y plane), with half-extents
    /// `radii` along its own x, y and z.
    pub fn upright(center: [f64; 3], yaw: f64, radii: [f64; 3]) -> Self {
        let (s, c) = yaw.sin_cos();
        Self {
            center,
            axis0: [c, s, 0.0],
            axis1: [-s, c, 0.0],
            radii,
        }
    }

    /// An axis-aligned box between two corners.
    pub fn from_corners(lo: [f64; 3], hi: [f64; 3]) -> Self {
        let center = [
            (lo[0] + hi[0]) / 2.0,
            (lo[1] + hi[1]) / 2.0,
            (lo[2] + hi[2]) / 2.0,
        ];
        let radii = [
            (hi[0] - lo[0]).abs() / 2.0,
            (hi[1] - lo[1]).abs() / 2.0,
            (hi[2] - lo[2]).abs() / 2.0,
        ];
        Self::upright(center, 0.0, radii)
    }

    /// The third axis, `axis0 × axis1`.
    pub fn axis2(&self) -> [f64; 3] {
        cross(self.axis0, self.axis1)
    }

    /// The three axes.
    pub fn axes(&self) -> [[f64; 3]; 3] {
        [self.axis0, self.axis1, self.axis2()]
    }

    /// The eight corners. Bit `i` of the corner index picks the sign along axis `i`.
    pub fn corners(&self) -> [[f64; 3]; 8] {
        let axes = self.axes();
        std::array::from_fn(|k| {
            let mut p = self.center;
            for (i, axis) in axes.iter().enumerate() {
                let sign = if k >> i & 1 == 1 { 1.0 } else { -1.0 };
                for d in 0..3 {
                    p[d] += sign * self.radii[i] * axis[d];
                }
            }
            p
        })
    }

    /// The axis-aligned bounds `(lo, hi)`.
    pub fn aabb(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for c in self.corners() {
            for d in 0..3 {
                lo[d] = lo[d].min(c[d]);
                hi[d] = hi[d].max(c[d]);
            }
        }
        (lo, hi)
    }

    /// Whether a point lies inside the box (or within `margin` of it).
    pub fn contains(&self, p: [f64; 3], margin: f64) -> bool {
        let d = sub(p, self.center);
        self.axes()
            .iter()
            .zip(self.radii)
            .all(|(axis, r)| dot(d, *axis).abs() <= r + margin)
    }

    /// The footprint on the floor plane: the four corners of the box seen from above,
    /// counter-clockwise (for an upright box).
    pub fn footprint(&self) -> [[f64; 2]; 4] {
        let (a, b) = (self.axis0, self.axis1);
        let (ra, rb) = (self.radii[0], self.radii[1]);
        let c = self.center;
        let corner = |sa: f64, sb: f64| {
            [
                c[0] + sa * ra * a[0] + sb * rb * b[0],
                c[1] + sa * ra * a[1] + sb * rb * b[1],
            ]
        };
        [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ]
    }

    /// Whether two boxes overlap by more than `tolerance` (separating-axis test over the 15
    /// candidate axes).
    pub fn overlaps(&self, other: &Obb, tolerance: f64) -> bool {
        let a = self.axes();
        let b = other.axes();
        let t = sub(other.center, self.center);
        let mut candidates: Vec<[f64; 3]> = a.iter().chain(b.iter()).copied().collect();
        for x in &a {
            for y in &b {
                let c = cross(*x, *y);
                if dot(c, c) > 1e-12 {
                    candidates.push(c);
                }
            }
        }
        for axis in candidates {
            let norm = dot(axis, axis).sqrt();
            let axis = [axis[0] / norm, axis[1] / norm, axis[2] / norm];
            let ra: f64 = (0..3).map(|i| self.radii[i] * dot(a[i], axis).abs()).sum();
            let rb: f64 = (0..3).map(|i| other.radii[i] * dot(b[i], axis).abs()).sum();
            if dot(t, axis).abs() >= ra + rb - tolerance {
                return false;
            }
        }
        true
    }

    /// The volume.
    pub fn volume(&self) -> f64 {
        8.0 * self.radii[0] * self.radii[1] * self.radii[2]
    }
}

/// `a − b`.
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The dot product.
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The cross product.
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Whether a point lies inside a simple polygon (even-odd rule; points on an edge may go
/// either way).
pub fn polygon_contains(polygon: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// The signed area of a polygon (positive when counter-clockwise).
pub fn polygon_area(polygon: &[[f64; 2]]) -> f64 {
    let n = polygon.len();
    (0..n)
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// The centroid of a polygon's area.
pub fn polygon_centroid(polygon: &[[f64; 2]]) -> [f64; 2] {
    let n = polygon.len();
    let area = polygon_area(polygon);
    if area.abs() < 1e-12 {
        let (sx, sy) = polygon
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
        return [sx / n as f64, sy / n as f64];
    }
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        let w = a[0] * b[1] - b[0] * a[1];
        cx += (a[0] + b[0]) * w;
        cy += (a[1] + b[1]) * w;
    }
    [cx / (6.0 * area), cy / (6.0 * area)]
}

/// The distance from a point to a segment in the plane.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 == 0.0 {
        0.0
    } else {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obb_contains_and_overlaps() {
        let a = Obb::upright([0.0, 0.0, 0.5], 0.3, [1.0, 0.5, 0.5]);
        assert!(a.contains([0.0, 0.0, 0.5], 0.0));
        assert!(!a.contains([0.0, 0.0, 1.2], 0.0));
        let far = Obb::upright([3.0, 0.0, 0.5], 0.0, [0.5, 0.5, 0.5]);
        assert!(!a.overlaps(&far, 0.0));
        let near = Obb::upright([1.2, 0.0, 0.5], 0.0, [0.5, 0.5, 0.5]);
        assert!(a.overlaps(&near, 0.0));
        // Touching faces do not count as overlap.
        let b = Obb::from_corners([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        let c = Obb::from_corners([1.0, 0.0, 0.0], [2.0, 1.0, 1.0]);
        assert!(!b.overlaps(&c, 1e-9));
        assert!((b.volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn polygons() {
        let l = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ];
        assert!((polygon_area(&l) - 3.0).abs() < 1e-12);
        assert!(polygon_contains(&l, [0.5, 1.5]));
        assert!(!polygon_contains(&l, [1.5, 1.5]));
        let c = polygon_centroid(&[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]);
        assert!((c[0] - 1.0).abs() < 1e-12 && (c[1] - 1.0).abs() < 1e-12);
        assert!((point_segment_distance([0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]) - 1.0).abs() < 1e-12);
    }
}
