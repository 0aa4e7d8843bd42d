//! Pre-exploration: the point cloud a SLAM reconstruction would give after visiting every
//! viewpoint, by ray casting against the scene mesh.
//!
//! [`explore`] samples points on the surfaces visible from the navigation-graph viewpoints,
//! each with the colour of the triangle it lies on (shaded mildly by the angle of incidence),
//! its mpcat40 label and its instance, then adds the imperfections of a real reconstruction:
//! Gaussian position noise, a few outliers and, optionally, wrong labels.
//! [`visible_objects`] lists, for every viewpoint, the object instances it sees (REVERIE's
//! "visible objects"). Both cast rays with a [`SceneRaycaster`], which other code (a renderer,
//! say) can build once and reuse.
//!
//! Everything is deterministic: the same mesh, viewpoints and seed give byte-identical output
//! whatever the number of threads, because every viewpoint draws from its own ChaCha8 streams
//! and the per-viewpoint results are concatenated in viewpoint order.

use std::collections::HashSet;

use parry3d::math::Vector;
use parry3d::query::Ray;
use parry3d::shape::{CompositeShapeRef, TriMesh as ParryTriMesh, TriMeshFlags};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::category::Category;
use crate::error::{Result, SceneError};
use crate::mesh::TriMesh;
use crate::pointcloud::PointCloud;

/// How a viewpoint that has hit nothing after this many rays is given up (it stands outside
/// the scene or farther than `max_range` from every surface).
const GIVE_UP_AFTER: usize = 1024;

/// How many rays a viewpoint may cast per point it is asked for, at most: a miss (a direction
/// that sees nothing within range, or a ray that slips through a shared edge) draws again.
const ATTEMPTS_PER_POINT: usize = 8;

/// The smallest and largest mpcat40 index a wrong label is drawn from: the 40 real categories,
/// neither `void` (0) nor `unlabeled` (41).
const NOISY_LABELS: (u8, u8) = (1, 40);

/// How the pre-exploration samples a scene: how many points, how far the sensor sees, and how
/// imperfect the reconstruction is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExplorationConfig {
    /// The total number of points wanted, shared evenly between the viewpoints (the first
    /// `points % viewpoints` viewpoints take one more). Fewer come out when some viewpoint sees
    /// too little within `max_range`. Default 200 000.
    pub points: usize,
    /// The sensor's range in metres: surfaces farther from a viewpoint are not seen from it.
    /// Default 10 m.
    pub max_range: f32,
    /// The standard deviation, in metres, of the Gaussian noise added to every coordinate of
    /// every point. Default 0.01 m.
    pub position_noise: f32,
    /// The fraction of points, in `[0, 1]`, moved to a uniformly random position within the
    /// mesh's bounds; they keep the colour and labels of the surface they were sampled on, as a
    /// misregistered depth reading would. Default 0.001.
    pub outlier_fraction: f32,
    /// The fraction of points, in `[0, 1]`, whose label is replaced by a random other mpcat40
    /// category (one of the 40 real ones, never `void` or `unlabeled`) and whose instance is
    /// set to 0. Default 0.
    pub label_noise: f32,
    /// The seed of every random choice.
    pub seed: u64,
}

impl Default for ExplorationConfig {
    fn default() -> Self {
        Self {
            points: 200_000,
            max_range: 10.0,
            position_noise: 0.01,
            outlier_fraction: 0.001,
            label_noise: 0.0,
            seed: 0,
        }
    }
}

impl ExplorationConfig {
    /// Checks that every field is usable: at least one point, a positive finite range, a
    /// finite non-negative noise and fractions in `[0, 1]`.
    pub fn validate(&self) -> Result<()> {
        if self.points == 0 {
            return Err(SceneError::Config(
                "exploration: points is 0 (expected at least 1 point to sample)".into(),
            ));
        }
        check_range("exploration: max_range", self.max_range)?;
        if !(self.position_noise.is_finite() && self.position_noise >= 0.0) {
            return Err(SceneError::Config(format!(
                "exploration: position_noise is {} (expected a finite standard deviation ≥ 0, in metres)",
                self.position_noise
            )));
        }
        for (name, value) in [
            ("outlier_fraction", self.outlier_fraction),
            ("label_noise", self.label_noise),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(SceneError::Config(format!(
                    "exploration: {name} is {value} (expected a fraction in [0, 1])"
                )));
            }
        }
        Ok(())
    }
}

fn check_range(name: &str, max_range: f32) -> Result<()> {
    if max_range.is_finite() && max_range > 0.0 {
        Ok(())
    } else {
        Err(SceneError::Config(format!(
            "{name} is {max_range} (expected a finite distance > 0, in metres)"
        )))
    }
}

/// Where a ray met the scene mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// The point hit, in the world frame.
    pub point: [f32; 3],
    /// The index of the triangle hit in the [`TriMesh`] the caster was built from.
    pub triangle: usize,
    /// The distance from the ray's origin to the point, in metres.
    pub distance: f32,
    /// The unit normal of the triangle hit, turned to face the ray's origin (triangles are
    /// hit from both sides, so the inside of an outward-facing box is seen too).
    pub normal: [f32; 3],
}

/// A ray caster over a scene mesh: a parry triangle mesh with its bounding volume hierarchy,
/// built once and queried from any number of threads.
///
/// Triangles keep the indices they have in the [`TriMesh`] the caster was built from, so a
/// [`Hit::triangle`] indexes that mesh's labels and colours. Both sides of every triangle are
/// hit. A ray may occasionally slip through an edge shared by two triangles; callers should
/// treat a miss as "nothing seen in that direction".
pub struct SceneRaycaster {
    shape: ParryTriMesh,
    /// The unit normal of every triangle, as the mesh's winding gives it (zero if degenerate).
    normals: Vec<[f32; 3]>,
    bounds: ([f32; 3], [f32; 3]),
}

impl std::fmt::Debug for SceneRaycaster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneRaycaster")
            .field("triangles", &self.normals.len())
            .field("bounds", &self.bounds)
            .finish()
    }
}

impl SceneRaycaster {
    /// Builds the caster of a mesh. Fails when the mesh has no triangle or is inconsistent
    /// (see [`TriMesh::validate`]).
    pub fn new(mesh: &TriMesh) -> Result<Self> {
        if mesh.is_empty() {
            return Err(SceneError::Config(
                "scene mesh: no triangle (ray casting needs a non-empty mesh)".into(),
            ));
        }
        mesh.validate()
            .map_err(|e| SceneError::Config(format!("scene mesh: {e}")))?;
        let bounds = mesh.bounds().ok_or_else(|| {
            SceneError::Config("scene mesh: no vertex (ray casting needs a non-empty mesh)".into())
        })?;
        let vertices = mesh
            .positions
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]))
            .collect();
        // No flag: parry must neither merge, delete nor reorder triangles, so that its triangle
        // indices stay ours.
        let shape =
            ParryTriMesh::with_flags(vertices, mesh.triangles.clone(), TriMeshFlags::empty())
                .map_err(|e| SceneError::Config(format!("scene mesh: {e}")))?;
        let normals = (0..mesh.len()).map(|i| mesh.normal(i)).collect();
        Ok(Self {
            shape,
            normals,
            bounds,
        })
    }

    /// The number of triangles.
    pub fn len(&self) -> usize {
        self.normals.len()
    }

    /// Whether the caster has no triangle (never true: [`SceneRaycaster::new`] refuses empty
    /// meshes).
    pub fn is_empty(&self) -> bool {
        self.normals.is_empty()
    }

    /// The axis-aligned bounds `(lo, hi)` of the mesh's vertices.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        self.bounds
    }

    /// The parry triangle mesh, for queries this type does not wrap.
    pub fn shape(&self) -> &ParryTriMesh {
        &self.shape
    }

    /// The first surface a ray from `origin` along `dir` meets within `max_range` metres.
    ///
    /// `dir` need not be unit length; `None` when it is zero or not finite, when `origin` is
    /// not finite, when `max_range` is not positive, or when nothing is hit.
    pub fn cast(&self, origin: [f32; 3], dir: [f32; 3], max_range: f32) -> Option<Hit> {
        let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let usable =
            len.is_finite() && len > 0.0 && origin.iter().all(|x| x.is_finite()) && max_range > 0.0;
        if !usable {
            return None;
        }
        let dir = [dir[0] / len, dir[1] / len, dir[2] / len];
        self.cast_unit(origin, dir, max_range)
    }

    /// [`SceneRaycaster::cast`] for a unit direction and checked inputs.
    #[inline]
    fn cast_unit(&self, origin: [f32; 3], dir: [f32; 3], max_range: f32) -> Option<Hit> {
        let o = Vector::new(origin[0], origin[1], origin[2]);
        let d = Vector::new(dir[0], dir[1], dir[2]);
        let ray = Ray::new(o, d);
        let (triangle, distance) =
            CompositeShapeRef(&self.shape).cast_local_ray(&ray, max_range, false)?;
        let triangle = triangle as usize;
        let p = ray.point_at(distance);
        let mut normal = self.normals[triangle];
        if normal[0] * dir[0] + normal[1] * dir[1] + normal[2] * dir[2] > 0.0 {
            normal = [-normal[0], -normal[1], -normal[2]];
        }
        Some(Hit {
            point: [p.x, p.y, p.z],
            triangle,
            distance,
            normal,
        })
    }
}

/// Samples the point cloud a reconstruction would give after visiting every viewpoint (camera
/// centres, world frame): see [`ExplorationConfig`] for what is sampled and how imperfectly.
///
/// Every viewpoint casts rays in uniformly random directions until it has its share of points;
/// a direction that sees nothing within range draws again, up to 8 rays per point wanted, and
/// a viewpoint that has seen nothing after 1024 rays is given up. The result is the viewpoints'
/// points in viewpoint order, identical whatever the number of rayon threads.
///
/// Fails on an invalid configuration, an empty or inconsistent mesh, no viewpoint, or a
/// viewpoint that is not finite.
pub fn explore(
    mesh: &TriMesh,
    viewpoints: &[[f64; 3]],
    config: &ExplorationConfig,
) -> Result<PointCloud> {
    config.validate()?;
    check_viewpoints(viewpoints)?;
    let caster = SceneRaycaster::new(mesh)?;
    explore_with(&caster, mesh, viewpoints, config)
}

/// [`explore`] with a caster already built from `mesh` (fails if it has another number of
/// triangles).
pub fn explore_with(
    caster: &SceneRaycaster,
    mesh: &TriMesh,
    viewpoints: &[[f64; 3]],
    config: &ExplorationConfig,
) -> Result<PointCloud> {
    config.validate()?;
    check_viewpoints(viewpoints)?;
    check_caster(caster, mesh)?;
    let n = viewpoints.len();
    let (base, extra) = (config.points / n, config.points % n);
    let clouds: Vec<PointCloud> = crate::worker_pool::install(|| {
        viewpoints
            .par_iter()
            .enumerate()
            .map(|(i, vp)| {
                let quota = base + usize::from(i < extra);
                explore_viewpoint(caster, mesh, i, to_f32(*vp), quota, config)
            })
            .collect()
    });
    let mut cloud = PointCloud::with_capacity(clouds.iter().map(PointCloud::len).sum());
    for c in &clouds {
        cloud.append(c);
    }
    Ok(cloud)
}

/// The two random streams of a viewpoint: one for ray directions, one for the imperfections,
/// so that changing the noise settings keeps the sampled surface points.
fn viewpoint_rngs(seed: u64, index: usize) -> (ChaCha8Rng, ChaCha8Rng) {
    let mut directions = ChaCha8Rng::seed_from_u64(seed);
    directions.set_stream(2 * index as u64);
    let mut noise = ChaCha8Rng::seed_from_u64(seed);
    noise.set_stream(2 * index as u64 + 1);
    (directions, noise)
}

fn explore_viewpoint(
    caster: &SceneRaycaster,
    mesh: &TriMesh,
    index: usize,
    origin: [f32; 3],
    quota: usize,
    config: &ExplorationConfig,
) -> PointCloud {
    let (mut dir_rng, mut noise_rng) = viewpoint_rngs(config.seed, index);
    // Capped, so that an absurd request fails for lack of memory only as the points come in.
    let mut cloud = PointCloud::with_capacity(quota.min(1 << 20));
    let max_attempts = quota.saturating_mul(ATTEMPTS_PER_POINT);
    let give_up = GIVE_UP_AFTER.min(max_attempts);
    let mut gauss = Gaussian::default();
    let (lo, hi) = caster.bounds();
    let mut attempts = 0;
    while cloud.len() < quota && attempts < max_attempts {
        if attempts == give_up && cloud.is_empty() {
            break;
        }
        attempts += 1;
        let dir = random_direction(&mut dir_rng);
        let Some(hit) = caster.cast_unit(origin, dir, config.max_range) else {
            continue;
        };
        let t = hit.triangle;
        let colour = shade(mesh.colours[t], hit.normal, dir);
        let mut label = mesh.categories[t];
        let mut instance = mesh.instances[t];
        let mut p = hit.point;
        if config.position_noise > 0.0 {
            for x in &mut p {
                *x += config.position_noise * gauss.sample(&mut noise_rng);
            }
        }
        if config.outlier_fraction > 0.0 && noise_rng.random::<f32>() < config.outlier_fraction {
            for d in 0..3 {
                p[d] = lo[d] + (hi[d] - lo[d]) * noise_rng.random::<f32>();
            }
        }
        if config.label_noise > 0.0 && noise_rng.random::<f32>() < config.label_noise {
            label = other_label(label, &mut noise_rng);
            instance = 0;
        }
        cloud.push(p, colour, label, instance);
    }
    cloud
}

/// A uniformly distributed unit vector (Archimedes: uniform height, uniform azimuth).
#[inline]
fn random_direction(rng: &mut ChaCha8Rng) -> [f32; 3] {
    let z = 2.0 * rng.random::<f32>() - 1.0;
    let phi = std::f32::consts::TAU * rng.random::<f32>();
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = phi.sin_cos();
    [r * c, r * s, z]
}

/// A surface colour lit by a light at the sensor: full brightness head-on, 60 % at grazing
/// incidence.
#[inline]
fn shade(colour: [u8; 3], normal: [f32; 3], dir: [f32; 3]) -> [u8; 3] {
    let cos = (normal[0] * dir[0] + normal[1] * dir[1] + normal[2] * dir[2]).abs();
    let f = 0.6 + 0.4 * cos.min(1.0);
    colour.map(|c| (c as f32 * f).round().min(255.0) as u8)
}

/// A random real mpcat40 category other than `label`.
fn other_label(label: Category, rng: &mut ChaCha8Rng) -> Category {
    let (first, last) = NOISY_LABELS;
    let current = label.index();
    let label_is_real = (first..=last).contains(&current);
    let choices = last - first + 1 - u8::from(label_is_real);
    let mut k = first + rng.random_range(0..choices);
    if label_is_real && k >= current {
        k += 1;
    }
    Category::from_index(k).unwrap_or(Category::UNLABELED)
}

/// Standard normal samples by the Box–Muller transform, keeping the second of each pair.
#[derive(Default)]
struct Gaussian {
    spare: Option<f32>,
}

impl Gaussian {
    fn sample(&mut self, rng: &mut ChaCha8Rng) -> f32 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
        let u2 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some((r * s) as f32);
        (r * c) as f32
    }
}

/// Per viewpoint, the object instances (≠ 0) that at least `min_hits` of `rays_per_viewpoint`
/// rays see within `max_range` metres, with their hit counts, sorted by instance id.
///
/// The rays follow a Fibonacci sphere ([`fibonacci_sphere`]), the same for every viewpoint, so
/// the result is deterministic; a count is proportional to the solid angle the object covers.
/// An instance is listed only when hit at least once, whatever `min_hits`.
///
/// Fails on no ray, a range that is not positive and finite, an empty or inconsistent mesh,
/// no viewpoint, or a viewpoint that is not finite.
pub fn visible_objects(
    mesh: &TriMesh,
    viewpoints: &[[f64; 3]],
    rays_per_viewpoint: usize,
    min_hits: usize,
    max_range: f32,
) -> Result<Vec<Vec<(u32, usize)>>> {
    check_visibility_config(rays_per_viewpoint, max_range)?;
    check_viewpoints(viewpoints)?;
    let caster = SceneRaycaster::new(mesh)?;
    visible_objects_with(
        &caster,
        mesh,
        viewpoints,
        rays_per_viewpoint,
        min_hits,
        max_range,
    )
}

/// [`visible_objects`] with a caster already built from `mesh` (fails if it has another number
/// of triangles).
pub fn visible_objects_with(
    caster: &SceneRaycaster,
    mesh: &TriMesh,
    viewpoints: &[[f64; 3]],
    rays_per_viewpoint: usize,
    min_hits: usize,
    max_range: f32,
) -> Result<Vec<Vec<(u32, usize)>>> {
    check_visibility_config(rays_per_viewpoint, max_range)?;
    check_viewpoints(viewpoints)?;
    check_caster(caster, mesh)?;
    let dirs = fibonacci_sphere(rays_per_viewpoint);
    let min_hits = min_hits.max(1);
    Ok(crate::worker_pool::install(|| {
        viewpoints
            .par_iter()
            .map(|vp| {
                let origin = to_f32(*vp);
                let mut seen: Vec<u32> = dirs
                    .iter()
                    .filter_map(|&d| caster.cast_unit(origin, d, max_range))
                    .map(|hit| mesh.instances[hit.triangle])
                    .filter(|&inst| inst != 0)
                    .collect();
                seen.sort_unstable();
                let mut counts = Vec::new();
                for chunk in seen.chunk_by(|a, b| a == b) {
                    if chunk.len() >= min_hits {
                        counts.push((chunk[0], chunk.len()));
                    }
                }
                counts
            })
            .collect()
    }))
}

fn check_visibility_config(rays_per_viewpoint: usize, max_range: f32) -> Result<()> {
    if rays_per_viewpoint == 0 {
        return Err(SceneError::Config(
            "visible objects: rays_per_viewpoint is 0 (expected at least 1 ray)".into(),
        ));
    }
    check_range("visible objects: max_range", max_range)
}

/// `n` unit directions spread almost evenly over the sphere (a Fibonacci lattice: equal-area
/// bands in z, successive azimuths a golden angle apart), from near +z down to near −z.
pub fn fibonacci_sphere(n: usize) -> Vec<[f32; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - (2 * k + 1) as f64 / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let (s, c) = (golden * k as f64).sin_cos();
            [(r * c) as f32, (r * s) as f32, z as f32]
        })
        .collect()
}

/// Keeps the first point (in input order) of every cubic voxel of side `voxel` metres, with
/// its colour and labels; the kept points stay in input order, so the result is deterministic.
///
/// Points that are not finite are dropped. When `voxel` is not a positive finite size the
/// cloud is returned unchanged. Should the cloud's attribute lists differ in length, only as
/// many points as the shortest list holds are considered.
pub fn voxel_downsample(cloud: &PointCloud, voxel: f32) -> PointCloud {
    if !(voxel.is_finite() && voxel > 0.0) {
        return cloud.clone();
    }
    let inv = 1.0 / voxel as f64;
    let mut seen = HashSet::new();
    let mut out = PointCloud::new();
    let points = cloud
        .positions
        .iter()
        .zip(&cloud.colours)
        .zip(&cloud.labels)
        .zip(&cloud.instances);
    for (((p, c), l), i) in points {
        if !p.iter().all(|x| x.is_finite()) {
            continue;
        }
        let key = p.map(|x| (x as f64 * inv).floor() as i64);
        if seen.insert(key) {
            out.push(*p, *c, *l, *i);
        }
    }
    out
}

fn check_viewpoints(viewpoints: &[[f64; 3]]) -> Result<()> {
    if viewpoints.is_empty() {
        return Err(SceneError::Config(
            "viewpoints: none given (expected at least one camera position)".into(),
        ));
    }
    if let Some(i) = viewpoints
        .iter()
        .position(|p| !p.iter().all(|x| x.is_finite() && x.abs() < f32::MAX as f64))
    {
        return Err(SceneError::Config(format!(
            "viewpoints: viewpoint {i} is at {:?} (expected finite coordinates, in metres)",
            viewpoints[i]
        )));
    }
    Ok(())
}

fn check_caster(caster: &SceneRaycaster, mesh: &TriMesh) -> Result<()> {
    let consistent = caster.len() == mesh.len()
        && mesh.categories.len() == mesh.len()
        && mesh.instances.len() == mesh.len()
        && mesh.colours.len() == mesh.len();
    if consistent {
        Ok(())
    } else {
        Err(SceneError::Config(format!(
            "ray caster: built from {} triangles but the mesh has {} triangles, {} categories, {} instances and {} colours (expected the mesh it was built from)",
            caster.len(),
            mesh.len(),
            mesh.categories.len(),
            mesh.instances.len(),
            mesh.colours.len()
        )))
    }
}

fn to_f32(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Obb;
    use crate::mesh::Surface;

    const EPS: f32 = 1e-4;
    const CHAIR_INSTANCE: u32 = 7;
    /// Inside room A, which holds the chair.
    const A: [f64; 3] = [4.5, 2.0, 1.5];
    /// Inside room B, behind the partition at x = 6.
    const B: [f64; 3] = [8.0, 2.0, 1.5];

    fn chair() -> Category {
        Category::from_name("chair").unwrap()
    }

    fn surface(category: Category, instance: u32, colour: [u8; 3]) -> Surface {
        Surface {
            category,
            instance,
            colour,
        }
    }

    /// Two closed rooms, x ∈ [0, 6] (A, with a chair) and [6, 10] (B), y ∈ [0, 4], z ∈ [0, 3],
    /// built from inward quads, with a partition wall at x = 6.
    fn two_rooms() -> TriMesh {
        let mut m = TriMesh::new();
        let floor = surface(Category::FLOOR, 0, [100, 100, 100]);
        let ceiling = surface(Category::CEILING, 0, [250, 250, 250]);
        let wall = surface(Category::WALL, 0, [180, 160, 140]);
        let (x, y, z) = (10.0, 4.0, 3.0);
        m.push_quad(
            [[0.0, 0.0, 0.0], [x, 0.0, 0.0], [x, y, 0.0], [0.0, y, 0.0]],
            floor,
        );
        m.push_quad(
            [[0.0, 0.0, z], [0.0, y, z], [x, y, z], [x, 0.0, z]],
            ceiling,
        );
        m.push_quad(
            [[0.0, 0.0, 0.0], [0.0, y, 0.0], [0.0, y, z], [0.0, 0.0, z]],
            wall,
        );
        m.push_quad([[x, 0.0, 0.0], [x, 0.0, z], [x, y, z], [x, y, 0.0]], wall);
        m.push_quad(
            [[0.0, 0.0, 0.0], [0.0, 0.0, z], [x, 0.0, z], [x, 0.0, 0.0]],
            wall,
        );
        m.push_quad([[0.0, y, 0.0], [x, y, 0.0], [x, y, z], [0.0, y, z]], wall);
        m.push_quad(
            [[6.0, 0.0, 0.0], [6.0, y, 0.0], [6.0, y, z], [6.0, 0.0, z]],
            wall,
        );
        m.push_box(
            &Obb::from_corners([2.0, 1.5, 0.0], [3.0, 2.5, 0.8]),
            surface(chair(), CHAIR_INSTANCE, [200, 50, 50]),
        );
        m.validate().unwrap();
        m
    }

    /// No noise, no outlier, no wrong label.
    fn quiet(points: usize, seed: u64) -> ExplorationConfig {
        ExplorationConfig {
            points,
            position_noise: 0.0,
            outlier_fraction: 0.0,
            label_noise: 0.0,
            seed,
            ..ExplorationConfig::default()
        }
    }

    /// Whether `p` lies on a triangle of `mesh` with these labels (the test meshes are made of
    /// axis-aligned quads, so a triangle's bounding box is the plane patch it spans).
    fn on_surface(mesh: &TriMesh, p: [f32; 3], label: Category, instance: u32) -> bool {
        (0..mesh.len()).any(|t| {
            if mesh.categories[t] != label || mesh.instances[t] != instance {
                return false;
            }
            let tri = mesh.triangle(t);
            (0..3).all(|d| {
                let lo = tri.iter().map(|v| v[d]).fold(f32::INFINITY, f32::min);
                let hi = tri.iter().map(|v| v[d]).fold(f32::NEG_INFINITY, f32::max);
                p[d] >= lo - EPS && p[d] <= hi + EPS
            })
        })
    }

    #[test]
    fn every_point_lies_on_a_surface_with_its_labels() {
        let mesh = two_rooms();
        let cloud = explore(&mesh, &[A, B], &quiet(4000, 1)).unwrap();
        assert_eq!(cloud.len(), 4000);
        cloud.validate().unwrap();
        for i in 0..cloud.len() {
            let (p, l, inst) = (cloud.positions[i], cloud.labels[i], cloud.instances[i]);
            assert!(
                on_surface(&mesh, p, l, inst),
                "point {i} {p:?} ({l}, {inst})"
            );
        }
        for (label, instance) in [
            (Category::FLOOR, 0),
            (Category::CEILING, 0),
            (Category::WALL, 0),
            (chair(), CHAIR_INSTANCE),
        ] {
            assert!(
                (0..cloud.len())
                    .any(|i| cloud.labels[i] == label && cloud.instances[i] == instance),
                "no {label} point"
            );
        }
        // Colours are the surface's, shaded to between 60 % and 100 %.
        for i in 0..cloud.len() {
            let base = match cloud.labels[i] {
                Category::FLOOR => [100, 100, 100],
                Category::CEILING => [250, 250, 250],
                Category::WALL => [180, 160, 140],
                _ => [200, 50, 50],
            };
            for (c, b) in cloud.colours[i].iter().zip(base) {
                let (c, b) = (*c as f32, b as f32);
                assert!(c >= (0.6 * b).floor() && c <= b, "point {i}: {c} from {b}");
            }
        }
    }

    #[test]
    fn quotas_are_shared_in_viewpoint_order_and_walls_occlude() {
        let mesh = two_rooms();
        let cloud = explore(&mesh, &[A, B], &quiet(1001, 2)).unwrap();
        assert_eq!(cloud.len(), 1001);
        // The first 501 points come from A (x ≤ 6), the other 500 from B (x ≥ 6).
        assert!(cloud.positions[..501].iter().all(|p| p[0] <= 6.0 + EPS));
        assert!(cloud.positions[501..].iter().all(|p| p[0] >= 6.0 - EPS));
        assert!(cloud.instances[..501].contains(&CHAIR_INSTANCE));
        assert!(!cloud.instances[501..].contains(&CHAIR_INSTANCE));
    }

    #[test]
    fn the_inside_of_an_outward_box_is_seen() {
        let mut mesh = TriMesh::new();
        mesh.push_box(
            &Obb::from_corners([0.0, 0.0, 0.0], [5.0, 4.0, 3.0]),
            surface(Category::WALL, 0, [10, 20, 30]),
        );
        let cloud = explore(&mesh, &[[2.5, 2.0, 1.5]], &quiet(2000, 3)).unwrap();
        assert_eq!(cloud.len(), 2000);
        let hi = [5.0, 4.0, 3.0];
        for p in &cloud.positions {
            assert!((0..3).all(|d| p[d] >= -EPS && p[d] <= hi[d] + EPS), "{p:?}");
            assert!(
                (0..3).any(|d| p[d].abs() < EPS || (p[d] - hi[d]).abs() < EPS),
                "{p:?} is not on the box"
            );
        }
    }

    #[test]
    fn the_seed_decides_the_cloud() {
        let mesh = two_rooms();
        let config = ExplorationConfig {
            points: 3000,
            label_noise: 0.1,
            outlier_fraction: 0.01,
            seed: 42,
            ..ExplorationConfig::default()
        };
        let a = explore(&mesh, &[A, B], &config).unwrap();
        let b = explore(&mesh, &[A, B], &config).unwrap();
        assert_eq!(a, b);
        let c = explore(&mesh, &[A, B], &ExplorationConfig { seed: 43, ..config }).unwrap();
        assert_eq!(c.len(), a.len());
        assert_ne!(a.positions, c.positions);
    }

    #[test]
    fn the_thread_count_does_not_change_anything() {
        let mesh = two_rooms();
        let viewpoints: Vec<[f64; 3]> = (0..12)
            .map(|k| {
                let x = 0.5 + 0.75 * k as f64;
                [x, 1.0 + 0.15 * k as f64, 1.2 + 0.05 * k as f64]
            })
            .collect();
        let config = ExplorationConfig {
            points: 5003,
            label_noise: 0.05,
            outlier_fraction: 0.01,
            seed: 7,
            ..ExplorationConfig::default()
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    (
                        explore(&mesh, &viewpoints, &config).unwrap(),
                        visible_objects(&mesh, &viewpoints, 500, 1, 10.0).unwrap(),
                    )
                })
        };
        let (one, vis_one) = run(1);
        let (two, vis_two) = run(2);
        assert_eq!(one.len(), 5003);
        assert_eq!(one, two);
        assert_eq!(vis_one, vis_two);
    }

    #[test]
    fn noise_moves_points_by_the_requested_spread_and_keeps_the_samples() {
        let mesh = two_rooms();
        let clean = explore(&mesh, &[A, B], &quiet(6000, 5)).unwrap();
        let sigma = 0.02;
        let noisy = explore(
            &mesh,
            &[A, B],
            &ExplorationConfig {
                position_noise: sigma,
                ..quiet(6000, 5)
            },
        )
        .unwrap();
        // The same surface samples, only moved.
        assert_eq!(clean.labels, noisy.labels);
        assert_eq!(clean.instances, noisy.instances);
        assert_eq!(clean.colours, noisy.colours);
        let mut sum = 0.0f64;
        let mut n = 0usize;
        for (c, p) in clean.positions.iter().zip(&noisy.positions) {
            for d in 0..3 {
                let e = (p[d] - c[d]) as f64;
                assert!(e.abs() < 10.0 * sigma as f64);
                sum += e * e;
                n += 1;
            }
        }
        let std = (sum / n as f64).sqrt();
        assert!((std - sigma as f64).abs() < 0.1 * sigma as f64, "std {std}");
    }

    #[test]
    fn outliers_stay_within_the_bounds_and_keep_their_labels() {
        let mesh = two_rooms();
        let clean = explore(&mesh, &[A, B], &quiet(4000, 6)).unwrap();
        let all = explore(
            &mesh,
            &[A, B],
            &ExplorationConfig {
                outlier_fraction: 1.0,
                ..quiet(4000, 6)
            },
        )
        .unwrap();
        assert_eq!(clean.labels, all.labels);
        assert_eq!(clean.instances, all.instances);
        for p in &all.positions {
            assert!(p[0] >= 0.0 && p[0] <= 10.0 && p[1] >= 0.0 && p[1] <= 4.0);
            assert!(p[2] >= 0.0 && p[2] <= 3.0);
        }
        let some = explore(
            &mesh,
            &[A, B],
            &ExplorationConfig {
                outlier_fraction: 0.1,
                ..quiet(4000, 6)
            },
        )
        .unwrap();
        let off = (0..some.len())
            .filter(|&i| !on_surface(&mesh, some.positions[i], some.labels[i], some.instances[i]))
            .count();
        assert!((280..=520).contains(&off), "{off} outliers of 4000");
    }

    #[test]
    fn label_noise_draws_other_real_categories() {
        let mesh = two_rooms();
        let clean = explore(&mesh, &[A, B], &quiet(3000, 8)).unwrap();
        let wrong = explore(
            &mesh,
            &[A, B],
            &ExplorationConfig {
                label_noise: 1.0,
                ..quiet(3000, 8)
            },
        )
        .unwrap();
        assert_eq!(clean.positions, wrong.positions);
        let mut drawn = HashSet::new();
        for i in 0..wrong.len() {
            assert_ne!(wrong.labels[i], clean.labels[i]);
            assert!((1..=40).contains(&wrong.labels[i].index()));
            assert_eq!(wrong.instances[i], 0);
            drawn.insert(wrong.labels[i]);
        }
        assert_eq!(drawn.len(), 40);
        // Unlabelled surfaces get a real category too.
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for _ in 0..200 {
            let l = other_label(Category::UNLABELED, &mut rng);
            assert!((1..=40).contains(&l.index()));
        }
    }

    #[test]
    fn viewpoints_that_see_little_or_nothing() {
        let mesh = two_rooms();
        // Out of range of everything: no point, and the others still get their share.
        let cloud = explore(&mesh, &[A, [100.0, 100.0, 100.0]], &quiet(2000, 9)).unwrap();
        assert_eq!(cloud.len(), 1000);
        // A lone floor seen from above: half the rays miss, yet the quota is met.
        let mut floor = TriMesh::new();
        floor.push_quad(
            [
                [-50.0, -50.0, 0.0],
                [50.0, -50.0, 0.0],
                [50.0, 50.0, 0.0],
                [-50.0, 50.0, 0.0],
            ],
            surface(Category::FLOOR, 0, [1, 2, 3]),
        );
        let cloud = explore(&floor, &[[0.0, 0.0, 1.5]], &quiet(1000, 9)).unwrap();
        assert_eq!(cloud.len(), 1000);
        assert!(cloud.positions.iter().all(|p| p[2].abs() < EPS));
        // Every point within range.
        assert!(cloud
            .positions
            .iter()
            .all(|p| (p[0] * p[0] + p[1] * p[1] + 1.5 * 1.5).sqrt() <= 10.0 + EPS));
    }

    #[test]
    fn the_raycaster_finds_the_first_surface() {
        let mesh = two_rooms();
        let caster = SceneRaycaster::new(&mesh).unwrap();
        assert_eq!(caster.len(), mesh.len());
        let o = to_f32(A);
        let hit = caster.cast(o, [-1.0, 0.0, 0.0], 10.0).unwrap();
        assert!((hit.distance - 4.5).abs() < EPS);
        assert!((hit.point[0]).abs() < EPS);
        assert_eq!(mesh.categories[hit.triangle], Category::WALL);
        assert_eq!(hit.normal, [1.0, 0.0, 0.0]);
        // The chair's top, with a direction that is not unit length.
        let hit = caster.cast(o, [-2.0, 0.0, -0.7], 10.0).unwrap();
        assert_eq!(mesh.instances[hit.triangle], CHAIR_INSTANCE);
        assert!((hit.point[2] - 0.8).abs() < EPS && (hit.point[0] - 2.5).abs() < EPS);
        assert_eq!(hit.normal, [0.0, 0.0, 1.0]);
        // From B, the partition is hit from its other side.
        let hit = caster.cast(to_f32(B), [-1.0, 0.0, 0.0], 10.0).unwrap();
        assert!((hit.distance - 2.0).abs() < EPS);
        assert_eq!(hit.normal[0], 1.0);
        let hit = caster.cast(to_f32(B), [1.0, 0.0, 0.0], 10.0).unwrap();
        assert_eq!(hit.normal[0], -1.0);
        // Out of range, or no direction.
        assert_eq!(caster.cast(o, [-1.0, 0.0, 0.0], 4.0), None);
        assert_eq!(caster.cast(o, [0.0; 3], 10.0), None);
        assert_eq!(caster.cast(o, [f32::NAN, 0.0, 0.0], 10.0), None);
        assert_eq!(caster.cast([f32::NAN; 3], [1.0, 0.0, 0.0], 10.0), None);
        assert_eq!(caster.cast(o, [1.0, 0.0, 0.0], -1.0), None);
        // Outside the house, looking away.
        assert_eq!(caster.cast([20.0, 2.0, 1.0], [1.0, 0.0, 0.0], 100.0), None);
    }

    #[test]
    fn the_chair_is_visible_from_its_room_only() {
        let mesh = two_rooms();
        let seen = visible_objects(&mesh, &[A, B], 2000, 5, 10.0).unwrap();
        assert_eq!(seen.len(), 2);
        assert_eq!(seen[0].len(), 1);
        assert_eq!(seen[0][0].0, CHAIR_INSTANCE);
        assert!(seen[0][0].1 >= 5);
        assert!(seen[1].is_empty());
        assert_eq!(
            seen,
            visible_objects(&mesh, &[A, B], 2000, 5, 10.0).unwrap()
        );
        let many = seen[0][0].1;
        let strict = visible_objects(&mesh, &[A, B], 2000, many + 1, 10.0).unwrap();
        assert!(strict[0].is_empty());
        // Out of range, the chair is not seen.
        let near = visible_objects(&mesh, &[A], 2000, 1, 1.0).unwrap();
        assert!(near[0].is_empty());
    }

    #[test]
    fn visible_objects_are_sorted_by_instance() {
        let mut mesh = two_rooms();
        for (k, inst) in [9u32, 3, 12].into_iter().enumerate() {
            let x = 0.5 + k as f64 * 1.5;
            mesh.push_box(
                &Obb::from_corners([x, 3.0, 0.0], [x + 0.5, 3.5, 1.0]),
                surface(chair(), inst, [0, 0, 0]),
            );
        }
        let seen = visible_objects(&mesh, &[A], 4000, 1, 10.0).unwrap();
        let ids: Vec<u32> = seen[0].iter().map(|&(i, _)| i).collect();
        assert_eq!(ids, vec![3, CHAIR_INSTANCE, 9, 12]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mesh = two_rooms();
        let good = ExplorationConfig::default();
        assert!(good.validate().is_ok());
        let bad = [
            ExplorationConfig { points: 0, ..good },
            ExplorationConfig {
                position_noise: -0.1,
                ..good
            },
            ExplorationConfig {
                position_noise: f32::NAN,
                ..good
            },
            ExplorationConfig {
                position_noise: f32::INFINITY,
                ..good
            },
            ExplorationConfig {
                outlier_fraction: 1.5,
                ..good
            },
            ExplorationConfig {
                outlier_fraction: f32::NAN,
                ..good
            },
            ExplorationConfig {
                label_noise: -0.01,
                ..good
            },
            ExplorationConfig {
                max_range: 0.0,
                ..good
            },
            ExplorationConfig {
                max_range: f32::NAN,
                ..good
            },
        ];
        for config in bad {
            let e = config.validate().unwrap_err();
            assert!(matches!(e, SceneError::Config(_)), "{e}");
            assert!(explore(&mesh, &[A], &config).is_err(), "{config:?}");
        }
        let small = quiet(10, 0);
        assert!(explore(&TriMesh::new(), &[A], &small).is_err());
        assert!(explore(&mesh, &[], &small).is_err());
        assert!(explore(&mesh, &[[f64::NAN, 0.0, 0.0]], &small).is_err());
        assert!(explore(&mesh, &[[1e300, 0.0, 0.0]], &small).is_err());
        let mut broken = mesh.clone();
        broken.categories.pop();
        assert!(explore(&broken, &[A], &small).is_err());
        let mut broken = mesh.clone();
        broken.triangles.push([0, 1, 99_999]);
        assert!(SceneRaycaster::new(&broken).is_err());
        // A caster built from another mesh.
        let caster = SceneRaycaster::new(&mesh).unwrap();
        let mut other = mesh.clone();
        other.push_box(
            &Obb::from_corners([1.0; 3], [2.0; 3]),
            surface(chair(), 1, [0; 3]),
        );
        assert!(explore_with(&caster, &other, &[A], &small).is_err());
        assert!(visible_objects_with(&caster, &other, &[A], 10, 1, 10.0).is_err());
        assert!(visible_objects(&mesh, &[A], 0, 1, 10.0).is_err());
        assert!(visible_objects(&mesh, &[A], 10, 1, 0.0).is_err());
        assert!(visible_objects(&mesh, &[A], 10, 1, f32::INFINITY).is_err());
        assert!(visible_objects(&mesh, &[], 10, 1, 10.0).is_err());
        assert!(visible_objects(&TriMesh::new(), &[A], 10, 1, 10.0).is_err());
    }

    #[test]
    fn voxel_downsampling_keeps_the_first_point_of_each_voxel() {
        let mut cloud = PointCloud::new();
        let pts = [
            [0.1, 0.1, 0.1],
            [0.2, 0.2, 0.2],
            [0.6, 0.0, 0.0],
            [-0.1, 0.0, 0.0],
            [f32::NAN, 0.0, 0.0],
            [0.3, 0.3, 0.3],
            [0.0, 0.0, -0.0001],
        ];
        for (k, p) in pts.iter().enumerate() {
            cloud.push(*p, [k as u8; 3], Category::WALL, k as u32);
        }
        let down = voxel_downsample(&cloud, 0.5);
        down.validate().unwrap();
        assert_eq!(down.instances, vec![0, 2, 3, 6]);
        assert_eq!(down.positions[1], [0.6, 0.0, 0.0]);
        assert_eq!(down.colours[2], [3; 3]);
        assert_eq!(voxel_downsample(&cloud, 0.0).len(), cloud.len());
        assert_eq!(voxel_downsample(&cloud, f32::NAN).len(), cloud.len());
        // On an explored cloud: no two points share a voxel, and it is deterministic.
        let mesh = two_rooms();
        let cloud = explore(&mesh, &[A, B], &quiet(5000, 10)).unwrap();
        let down = voxel_downsample(&cloud, 0.25);
        assert!(down.len() < cloud.len() && !down.is_empty());
        let keys: HashSet<[i64; 3]> = down
            .positions
            .iter()
            .map(|p| p.map(|x| (x as f64 / 0.25).floor() as i64))
            .collect();
        assert_eq!(keys.len(), down.len());
        assert_eq!(down, voxel_downsample(&cloud, 0.25));
    }

    #[test]
    fn fibonacci_directions_are_unit_and_balanced() {
        let dirs = fibonacci_sphere(1000);
        assert_eq!(dirs.len(), 1000);
        let mut mean = [0.0f64; 3];
        for d in &dirs {
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-5);
            for k in 0..3 {
                mean[k] += d[k] as f64 / 1000.0;
            }
        }
        assert!(mean.iter().all(|m| m.abs() < 0.01), "{mean:?}");
        assert!(fibonacci_sphere(0).is_empty());
        assert_eq!(fibonacci_sphere(1).len(), 1);
    }

    #[test]
    fn random_directions_are_uniform() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 20_000;
        let mut octants = [0usize; 8];
        for _ in 0..n {
            let d = random_direction(&mut rng);
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-5);
            let k = usize::from(d[0] > 0.0)
                | usize::from(d[1] > 0.0) << 1
                | usize::from(d[2] > 0.0) << 2;
            octants[k] += 1;
        }
        for c in octants {
            assert!(
                (c as f64 - n as f64 / 8.0).abs() < 0.06 * n as f64 / 8.0,
                "{octants:?}"
            );
        }
    }
}
