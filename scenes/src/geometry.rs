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

    /// The distance from a point to the box (0 inside it).
    pub fn distance_to(&self, p: [f64; 3]) -> f64 {
        let d = sub(p, self.center);
        self.axes()
            .iter()
            .zip(self.radii)
            .map(|(axis, r)| (dot(d, *axis).abs() - r).max(0.0).powi(2))
            .sum::<f64>()
            .sqrt()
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

/// The convex hull of points of the plane, counter-clockwise, by Andrew's monotone chain;
/// collinear points are dropped, and fewer than three distinct points give what remains.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q.iter().all(|v| v.is_finite()))
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let turn = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in ordered {
            while hull.len() >= start + 2
                && turn(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Whether the segment `a`–`b` meets the axis-aligned rectangle `[x0, y0, x1, y1]`
/// (Liang–Barsky clipping); a segment with a non-finite end meets nothing.
pub fn segment_meets_rect(a: [f64; 2], b: [f64; 2], r: [f64; 4]) -> bool {
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-d[0], a[0] - r[0]),
        (d[0], r[2] - a[0]),
        (-d[1], a[1] - r[1]),
        (d[1], r[3] - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    t0.is_finite() && t1.is_finite()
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

/// The intersection of two convex polygons of the plane, by Sutherland–Hodgman clipping.
///
/// Either polygon may be given clockwise or counter-clockwise; the result is
/// counter-clockwise. It is empty when the polygons do not share a region of positive area
/// (disjoint, touching along an edge or at a corner), when either has fewer than three
/// vertices or no area, or when a coordinate is not finite. The result is only the true
/// intersection when both inputs are convex.
pub fn convex_polygon_intersection(a: &[[f64; 2]], b: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let (Some(subject), Some(clip)) = (counter_clockwise(a), counter_clockwise(b)) else {
        return Vec::new();
    };
    let scale = subject
        .iter()
        .chain(&clip)
        .flat_map(|p| p.iter())
        .fold(1.0_f64, |m, v| m.max(v.abs()));
    let mut out = subject;
    let n = clip.len();
    for i in 0..n {
        let (p, q) = (clip[i], clip[(i + 1) % n]);
        // > 0 on the left of p → q, the inside of a counter-clockwise polygon.
        let side = |v: [f64; 2]| (q[0] - p[0]) * (v[1] - p[1]) - (q[1] - p[1]) * (v[0] - p[0]);
        let input = std::mem::take(&mut out);
        let m = input.len();
        for j in 0..m {
            let (prev, cur) = (input[(j + m - 1) % m], input[j]);
            let (sp, sc) = (side(prev), side(cur));
            if (sp < 0.0) != (sc < 0.0) {
                let t = sp / (sp - sc);
                out.push([
                    prev[0] + t * (cur[0] - prev[0]),
                    prev[1] + t * (cur[1] - prev[1]),
                ]);
            }
            if sc >= 0.0 {
                out.push(cur);
            }
        }
        if out.is_empty() {
            return out;
        }
    }
    // Clipping at a vertex or along an edge repeats points; a polygon needs distinct ones.
    let eps = 1e-12 * scale;
    let close = |u: [f64; 2], v: [f64; 2]| (u[0] - v[0]).abs() <= eps && (u[1] - v[1]).abs() <= eps;
    let mut distinct: Vec<[f64; 2]> = Vec::with_capacity(out.len());
    for p in out {
        if distinct.last().is_none_or(|&l| !close(l, p)) {
            distinct.push(p);
        }
    }
    while distinct.len() > 1 && close(distinct[0], distinct[distinct.len() - 1]) {
        distinct.pop();
    }
    if distinct.len() < 3 || polygon_area(&distinct) <= eps * eps {
        return Vec::new();
    }
    distinct
}

/// A copy of a polygon made counter-clockwise; `None` when it has fewer than three vertices, a
/// coordinate that is not finite or no area.
fn counter_clockwise(polygon: &[[f64; 2]]) -> Option<Vec<[f64; 2]>> {
    if polygon.len() < 3 || polygon.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let area = polygon_area(polygon);
    if area == 0.0 || !area.is_finite() {
        return None;
    }
    let mut p = polygon.to_vec();
    if area < 0.0 {
        p.reverse();
    }
    Some(p)
}

/// How close to ±z (in the z component of a unit axis) an axis must be for a box to count as
/// upright in [`obb_iou`] and [`obb_intersection_volume`].
const UPRIGHT_TOLERANCE: f64 = 1e-6;

/// The intersection-over-union of two oriented boxes in 3-D: the volume they share divided by
/// the volume of their union, in `[0, 1]`.
///
/// Degenerate boxes (a radius of zero or less, or a value that is not finite) have IoU 0 with
/// everything, themselves included; the result is never NaN. See
/// [`obb_intersection_volume`] for how the shared volume is computed and how exact it is.
pub fn obb_iou(a: &Obb, b: &Obb) -> f64 {
    if !is_solid(a) || !is_solid(b) {
        return 0.0;
    }
    let inter = obb_intersection_volume(a, b);
    let union = a.volume() + b.volume() - inter;
    if union <= 0.0 || !union.is_finite() {
        return 0.0;
    }
    (inter / union).clamp(0.0, 1.0)
}

/// The volume two oriented boxes share, in m³ (0 for degenerate boxes, never NaN).
///
/// When both boxes are upright — one of their three axes, whichever it is, is ±z to within
/// 1e-6 — the volume is the area of the intersection of their footprints (the rectangles of
/// their two horizontal axes, by [`convex_polygon_intersection`]) times the overlap of their
/// height ranges. Otherwise box `a` is clipped, as a convex polyhedron, by the six face
/// planes of `b`, and the volume of what remains is summed over its faces. Both ways are exact
/// up to floating-point rounding (relative error about 1e-12 for boxes of metres); they agree
/// to better than 1e-9 on upright boxes (see the tests).
pub fn obb_intersection_volume(a: &Obb, b: &Obb) -> f64 {
    if !is_solid(a) || !is_solid(b) {
        return 0.0;
    }
    let v = match (upright_parts(a), upright_parts(b)) {
        (Some(pa), Some(pb)) => upright_intersection_volume(&pa, &pb),
        _ => clipped_intersection_volume(a, b),
    };
    if v.is_finite() {
        v.clamp(0.0, a.volume().min(b.volume()))
    } else {
        0.0
    }
}

/// Whether a box has a positive volume and finite numbers throughout.
fn is_solid(b: &Obb) -> bool {
    let finite = b
        .center
        .iter()
        .chain(&b.axis0)
        .chain(&b.axis1)
        .chain(&b.radii)
        .all(|v| v.is_finite());
    finite && b.radii.iter().all(|&r| r > 0.0) && unit_axes(b).is_some() && b.volume().is_finite()
}

/// An upright box as its footprint on the floor plane and its height range `(z_lo, z_hi)`.
struct UprightParts {
    footprint: [[f64; 2]; 4],
    z: (f64, f64),
}

/// The footprint and height range of a box one of whose axes is vertical, whichever axis that
/// is and whichever way it points; `None` for a tilted box.
fn upright_parts(b: &Obb) -> Option<UprightParts> {
    let axes = unit_axes(b)?;
    let up = (0..3).find(|&i| axes[i][2].abs() >= 1.0 - UPRIGHT_TOLERANCE)?;
    let (i, j) = ((up + 1) % 3, (up + 2) % 3);
    let (u, w) = (axes[i], axes[j]);
    let (ru, rw) = (b.radii[i], b.radii[j]);
    let c = b.center;
    let corner = |su: f64, sw: f64| {
        [
            c[0] + su * ru * u[0] + sw * rw * w[0],
            c[1] + su * ru * u[1] + sw * rw * w[1],
        ]
    };
    let half_height = b.radii[up];
    Some(UprightParts {
        footprint: [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ],
        z: (c[2] - half_height, c[2] + half_height),
    })
}

/// The shared volume of two upright boxes: footprint intersection area × height overlap.
fn upright_intersection_volume(a: &UprightParts, b: &UprightParts) -> f64 {
    let dz = a.z.1.min(b.z.1) - a.z.0.max(b.z.0);
    if dz <= 0.0 {
        return 0.0;
    }
    let area = polygon_area(&convex_polygon_intersection(&a.footprint, &b.footprint));
    area.max(0.0) * dz
}

/// A box's three axes made unit length (`axis2 = axis0 × axis1`); `None` when an axis has no
/// length.
fn unit_axes(b: &Obb) -> Option<[[f64; 3]; 3]> {
    let unit = |v: [f64; 3]| {
        let n = dot(v, v).sqrt();
        (n > 1e-12 && n.is_finite()).then(|| [v[0] / n, v[1] / n, v[2] / n])
    };
    let a0 = unit(b.axis0)?;
    let a1 = unit(b.axis1)?;
    let a2 = unit(cross(a0, a1))?;
    Some([a0, a1, a2])
}

/// One face of a convex polyhedron: its outward unit normal and its vertices in cyclic order.
struct Face {
    normal: [f64; 3],
    points: Vec<[f64; 3]>,
}

/// The six faces of a box, as a convex polyhedron.
fn box_faces(b: &Obb) -> Option<Vec<Face>> {
    let axes = unit_axes(b)?;
    let mut faces = Vec::with_capacity(6);
    for k in 0..3 {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        for sign in [-1.0, 1.0] {
            let normal = axes[k].map(|v| sign * v);
            let at = |si: f64, sj: f64| {
                std::array::from_fn(|d| {
                    b.center[d]
                        + sign * b.radii[k] * axes[k][d]
                        + si * b.radii[i] * axes[i][d]
                        + sj * b.radii[j] * axes[j][d]
                })
            };
            faces.push(Face {
                normal,
                points: vec![at(-1.0, -1.0), at(1.0, -1.0), at(1.0, 1.0), at(-1.0, 1.0)],
            });
        }
    }
    Some(faces)
}

/// The shared volume of two boxes of any orientation: `a`'s polyhedron clipped by the six
/// half-spaces of `b`, then the volume of the clipped polyhedron as the sum over its faces of
/// the pyramids from an interior point.
fn clipped_intersection_volume(a: &Obb, b: &Obb) -> f64 {
    let (Some(mut faces), Some(axes)) = (box_faces(a), unit_axes(b)) else {
        return 0.0;
    };
    let scale = a
        .center
        .iter()
        .chain(&b.center)
        .chain(&a.radii)
        .chain(&b.radii)
        .fold(1.0_f64, |m, v| m.max(v.abs()));
    let eps = 1e-12 * scale;
    for (k, axis) in axes.iter().enumerate() {
        for sign in [-1.0, 1.0] {
            let normal = axis.map(|v| sign * v);
            let offset = dot(normal, b.center) + b.radii[k];
            faces = clip_by_plane(faces, normal, offset, eps);
            if faces.is_empty() {
                return 0.0;
            }
        }
    }
    polyhedron_volume(&faces)
}

/// A convex polyhedron cut by the half-space `normal · x ≤ offset`: every face clipped, and
/// the cut closed by a new face on the plane. Points within `eps` of the plane count as on it.
fn clip_by_plane(faces: Vec<Face>, normal: [f64; 3], offset: f64, eps: f64) -> Vec<Face> {
    let side = |p: [f64; 3]| dot(normal, p) - offset;
    if faces
        .iter()
        .flat_map(|f| &f.points)
        .all(|&p| side(p) <= eps)
    {
        return faces; // nothing outside: the plane at most touches the polyhedron
    }
    let mut cap: Vec<[f64; 3]> = Vec::new();
    let mut out = Vec::with_capacity(faces.len() + 1);
    for face in faces {
        let n = face.points.len();
        let mut points = Vec::with_capacity(n + 2);
        for i in 0..n {
            let (prev, cur) = (face.points[(i + n - 1) % n], face.points[i]);
            let (sp, sc) = (side(prev), side(cur));
            if (sp > eps) != (sc > eps) {
                let t = (sp / (sp - sc)).clamp(0.0, 1.0);
                let p = std::array::from_fn(|d| prev[d] + t * (cur[d] - prev[d]));
                points.push(p);
                cap.push(p);
            }
            if sc <= eps {
                points.push(cur);
                if sc >= -eps {
                    cap.push(cur);
                }
            }
        }
        if points.len() >= 3 {
            out.push(Face {
                normal: face.normal,
                points,
            });
        }
    }
    if let Some(points) = cap_polygon(cap, normal, eps) {
        out.push(Face { normal, points });
    }
    out
}

/// The points of a cut, all on one plane, as a convex polygon in cyclic order (duplicates
/// removed); `None` when fewer than three distinct points remain.
fn cap_polygon(points: Vec<[f64; 3]>, normal: [f64; 3], eps: f64) -> Option<Vec<[f64; 3]>> {
    let mut distinct: Vec<[f64; 3]> = Vec::with_capacity(points.len());
    for p in points {
        if !distinct
            .iter()
            .any(|q| (0..3).all(|d| (p[d] - q[d]).abs() <= eps))
        {
            distinct.push(p);
        }
    }
    if distinct.len() < 3 {
        return None;
    }
    let k = distinct.len() as f64;
    let centroid: [f64; 3] =
        std::array::from_fn(|d| distinct.iter().map(|p| p[d]).sum::<f64>() / k);
    // Two unit vectors spanning the plane.
    let helper = if normal[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let u = cross(normal, helper);
    let un = dot(u, u).sqrt();
    let u = u.map(|v| v / un);
    let w = cross(normal, u);
    let angle = |p: &[f64; 3]| {
        let d = sub(*p, centroid);
        dot(d, w).atan2(dot(d, u))
    };
    distinct.sort_by(|p, q| angle(p).total_cmp(&angle(q)));
    Some(distinct)
}

/// The volume of a convex polyhedron from its faces: the pyramids from the mean of its
/// vertices (an interior point) to each face.
fn polyhedron_volume(faces: &[Face]) -> f64 {
    let count = faces.iter().map(|f| f.points.len()).sum::<usize>();
    if count == 0 {
        return 0.0;
    }
    let inside: [f64; 3] = std::array::from_fn(|d| {
        faces
            .iter()
            .flat_map(|f| &f.points)
            .map(|p| p[d])
            .sum::<f64>()
            / count as f64
    });
    faces
        .iter()
        .map(|f| {
            let p0 = f.points[0];
            let mut twice_area = [0.0; 3];
            for i in 1..f.points.len().saturating_sub(1) {
                let c = cross(sub(f.points[i], p0), sub(f.points[i + 1], p0));
                for d in 0..3 {
                    twice_area[d] += c[d];
                }
            }
            let area = dot(twice_area, f.normal).abs() / 2.0;
            let height = dot(f.normal, sub(p0, inside)).max(0.0);
            area * height / 3.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convex_hull_keeps_the_outer_corners_counter_clockwise() {
        let points = [
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [2.0, 2.0],
            [1.0, 1.0],
            [0.0, 2.0],
            [0.0, 2.0],
        ];
        let hull = convex_hull(&points);
        assert_eq!(hull, vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]);
        assert!(polygon_area(&hull) > 0.0);
        assert_eq!(convex_hull(&[[1.0, 1.0], [1.0, 1.0]]), vec![[1.0, 1.0]]);
    }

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

    fn square(cx: f64, cy: f64, half: f64) -> Vec<[f64; 2]> {
        vec![
            [cx - half, cy - half],
            [cx + half, cy - half],
            [cx + half, cy + half],
            [cx - half, cy + half],
        ]
    }

    #[test]
    fn convex_clipping_of_squares_and_triangles() {
        // Two unit squares overlapping in a 0.5 × 0.5 square.
        let a = square(0.0, 0.0, 0.5);
        let b = square(0.5, 0.5, 0.5);
        let i = convex_polygon_intersection(&a, &b);
        assert_eq!(i.len(), 4);
        assert!((polygon_area(&i) - 0.25).abs() < 1e-12);
        // Clockwise inputs give the same, counter-clockwise, result.
        let (mut a_cw, mut b_cw) = (a.clone(), b.clone());
        a_cw.reverse();
        b_cw.reverse();
        let j = convex_polygon_intersection(&a_cw, &b_cw);
        assert!((polygon_area(&j) - 0.25).abs() < 1e-12, "CCW out");
        // One inside the other: the inner one.
        let inner = square(0.1, 0.0, 0.2);
        assert!((polygon_area(&convex_polygon_intersection(&a, &inner)) - 0.16).abs() < 1e-12);
        assert!((polygon_area(&convex_polygon_intersection(&inner, &a)) - 0.16).abs() < 1e-12);
        // A triangle cutting a corner off the square: legs 0.5 → area 0.125.
        let tri = [[0.0, 0.5], [0.5, 0.0], [1.0, 1.0]];
        let t = convex_polygon_intersection(&a, &tri);
        assert!((polygon_area(&t) - 0.125).abs() < 1e-12, "{t:?}");
        // Disjoint, touching along an edge or at a corner, degenerate: empty.
        assert!(convex_polygon_intersection(&a, &square(3.0, 0.0, 0.5)).is_empty());
        assert!(convex_polygon_intersection(&a, &square(1.0, 0.0, 0.5)).is_empty());
        assert!(convex_polygon_intersection(&a, &square(1.0, 1.0, 0.5)).is_empty());
        assert!(convex_polygon_intersection(&a, &[[0.0, 0.0], [1.0, 1.0]]).is_empty());
        assert!(convex_polygon_intersection(&a, &[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).is_empty());
        assert!(
            convex_polygon_intersection(&a, &[[f64::NAN, 0.0], [1.0, 0.0], [0.0, 1.0]]).is_empty()
        );
        // Identical squares: the square itself.
        assert!((polygon_area(&convex_polygon_intersection(&a, &a)) - 1.0).abs() < 1e-12);
    }

    /// A box turned about an arbitrary unit axis by `angle` (Rodrigues), half-extents `radii`.
    fn turned(center: [f64; 3], axis: [f64; 3], angle: f64, radii: [f64; 3]) -> Obb {
        let n = dot(axis, axis).sqrt();
        let k = axis.map(|v| v / n);
        let rot = |v: [f64; 3]| {
            let (s, c) = angle.sin_cos();
            let kxv = cross(k, v);
            let kv = dot(k, v);
            std::array::from_fn(|d| v[d] * c + kxv[d] * s + k[d] * kv * (1.0 - c))
        };
        Obb {
            center,
            axis0: rot([1.0, 0.0, 0.0]),
            axis1: rot([0.0, 1.0, 0.0]),
            radii,
        }
    }

    #[test]
    fn iou_of_known_overlaps() {
        let cube = Obb::from_corners([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        assert!((obb_iou(&cube, &cube) - 1.0).abs() < 1e-12);
        let far = Obb::from_corners([5.0, 0.0, 0.0], [6.0, 1.0, 1.0]);
        assert_eq!(obb_iou(&cube, &far), 0.0);
        let above = Obb::from_corners([0.0, 0.0, 1.0], [1.0, 1.0, 2.0]);
        assert_eq!(
            obb_iou(&cube, &above),
            0.0,
            "touching faces share no volume"
        );
        // Shifted by half a side: shared 1/2, union 3/2.
        let shifted = Obb::from_corners([0.5, 0.0, 0.0], [1.5, 1.0, 1.0]);
        assert!((obb_iou(&cube, &shifted) - 1.0 / 3.0).abs() < 1e-12);
        // Turned 45° about z about its own centre: the footprints share a regular octagon of
        // inradius 1/2, area 8·(1/2)²·tan(π/8) = 2(√2 − 1); the union is 2 − 2(√2 − 1), so
        // IoU = 2(√2 − 1) / (2√2(√2 − 1)) = 1/√2.
        let c = [0.5, 0.5, 0.5];
        let half = [0.5; 3];
        let turned_z = Obb::upright(c, std::f64::consts::FRAC_PI_4, half);
        let expected = std::f64::consts::FRAC_1_SQRT_2;
        assert!((obb_iou(&cube, &turned_z) - expected).abs() < 1e-12);
        // The same turned about x is tilted (no axis vertical): the clipping path, same value.
        let turned_x = turned(c, [1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_4, half);
        assert!(upright_parts(&turned_x).is_none());
        assert!((obb_iou(&cube, &turned_x) - expected).abs() < 1e-12);
        // A box inside another: IoU is the volume ratio.
        let big = Obb::upright([0.0, 0.0, 0.0], 0.3, [2.0, 1.0, 1.0]);
        let small = turned([0.1, 0.0, 0.0], [1.0, 2.0, 3.0], 0.7, [0.2, 0.2, 0.2]);
        assert!((obb_iou(&big, &small) - small.volume() / big.volume()).abs() < 1e-12);
        // Symmetry.
        for (a, b) in [
            (&cube, &shifted),
            (&cube, &turned_x),
            (&big, &small),
            (&turned_z, &turned_x),
        ] {
            assert!((obb_iou(a, b) - obb_iou(b, a)).abs() < 1e-12);
        }
    }

    #[test]
    fn upright_whichever_axis_is_vertical() {
        let reference = Obb::upright([0.2, -0.1, 1.0], 0.4, [0.8, 0.3, 0.5]);
        let others = [
            Obb::upright([0.5, 0.2, 1.2], 1.1, [0.6, 0.6, 0.4]),
            Obb::upright([-0.3, 0.0, 0.8], -0.2, [0.2, 0.9, 0.3]),
            turned([0.3, 0.1, 1.1], [1.0, -1.0, 0.5], 0.6, [0.5, 0.4, 0.3]),
        ];
        let (s, c) = 0.4_f64.sin_cos();
        let (x, y) = ([c, s, 0.0], [-s, c, 0.0]);
        let neg = |v: [f64; 3]| v.map(|e| -e);
        // The same box written five other ways: axis2 = −z, vertical axis1 (either sign),
        // vertical axis0 (either sign).
        let same = [
            Obb {
                center: reference.center,
                axis0: x,
                axis1: neg(y),
                radii: [0.8, 0.3, 0.5],
            },
            Obb {
                center: reference.center,
                axis0: x,
                axis1: [0.0, 0.0, 1.0],
                radii: [0.8, 0.5, 0.3],
            },
            Obb {
                center: reference.center,
                axis0: y,
                axis1: [0.0, 0.0, -1.0],
                radii: [0.3, 0.5, 0.8],
            },
            Obb {
                center: reference.center,
                axis0: [0.0, 0.0, 1.0],
                axis1: x,
                radii: [0.5, 0.8, 0.3],
            },
            Obb {
                center: reference.center,
                axis0: [0.0, 0.0, -1.0],
                axis1: y,
                radii: [0.5, 0.3, 0.8],
            },
        ];
        for b in &same {
            assert!(upright_parts(b).is_some());
            assert!((obb_iou(&reference, b) - 1.0).abs() < 1e-12, "{b:?}");
            for o in &others {
                assert!((obb_iou(b, o) - obb_iou(&reference, o)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn clipping_agrees_with_the_upright_formula() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut worst = 0.0_f64;
        let mut overlapping = 0;
        for _ in 0..500 {
            let random_box = |rng: &mut rand_chacha::ChaCha8Rng| {
                Obb::upright(
                    [
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(0.0..1.0),
                    ],
                    rng.random_range(-3.2..3.2),
                    [
                        rng.random_range(0.05..1.0),
                        rng.random_range(0.05..1.0),
                        rng.random_range(0.05..1.0),
                    ],
                )
            };
            let (a, b) = (random_box(&mut rng), random_box(&mut rng));
            let (pa, pb) = (upright_parts(&a).unwrap(), upright_parts(&b).unwrap());
            let exact = upright_intersection_volume(&pa, &pb);
            let clipped = clipped_intersection_volume(&a, &b);
            worst = worst.max((exact - clipped).abs());
            overlapping += usize::from(exact > 0.0);
        }
        assert!(
            overlapping > 100,
            "the sample exercises overlaps ({overlapping})"
        );
        assert!(worst < 1e-9, "worst volume difference {worst}");
    }

    #[test]
    fn clipping_agrees_with_sampling_on_tilted_boxes() {
        // A deterministic grid of 80³ cell centres over `a`, counted inside `b`.
        let a = turned([0.0, 0.0, 0.0], [1.0, 2.0, 0.5], 0.9, [0.6, 0.4, 0.3]);
        let b = turned([0.3, 0.2, -0.1], [-0.5, 1.0, 2.0], 0.5, [0.5, 0.5, 0.4]);
        let n = 80;
        let axes = a.axes();
        let mut inside = 0usize;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let t = [i, j, k].map(|m| (m as f64 + 0.5) / n as f64 * 2.0 - 1.0);
                    let p = std::array::from_fn(|d| {
                        a.center[d] + (0..3).map(|e| t[e] * a.radii[e] * axes[e][d]).sum::<f64>()
                    });
                    inside += usize::from(b.contains(p, 0.0));
                }
            }
        }
        let sampled = a.volume() * inside as f64 / (n * n * n) as f64;
        let clipped = obb_intersection_volume(&a, &b);
        assert!(clipped > 0.05 * a.volume());
        assert!(
            (sampled - clipped).abs() < 2e-3 * a.volume(),
            "{sampled} vs {clipped}"
        );
        assert!((obb_intersection_volume(&b, &a) - clipped).abs() < 1e-12);
    }

    #[test]
    fn degenerate_boxes_have_no_overlap() {
        let cube = Obb::from_corners([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        let flat = Obb::upright([0.5, 0.5, 0.5], 0.0, [0.5, 0.5, 0.0]);
        let nan = Obb::upright([f64::NAN, 0.5, 0.5], 0.0, [0.5, 0.5, 0.5]);
        let no_axis = Obb {
            axis0: [0.0; 3],
            ..cube
        };
        for d in [&flat, &nan, &no_axis] {
            for (a, b) in [(&cube, d), (d, &cube), (d, d)] {
                assert_eq!(obb_iou(a, b), 0.0);
                assert_eq!(obb_intersection_volume(a, b), 0.0);
            }
        }
    }
}
