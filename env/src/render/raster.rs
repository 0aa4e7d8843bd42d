//! The egocentric software rasteriser: pictures (colour, depth, semantics, instances) of any
//! labelled scene mesh from a pinhole camera, on the CPU.
//!
//! Conventions are MatterSim's (see DESIGN.md): heading 0 looks along +y, a positive heading
//! turns right (clockwise seen from above, towards +x), a positive elevation looks up; image x
//! grows to the right and image y downwards.
//!
//! The pipeline: triangles are sorted along a Morton curve once and grouped into small
//! clusters with bounding spheres; per view, clusters outside the frustum are skipped,
//! triangles are transformed to the camera frame, culled, clipped against the near plane (and
//! a guard band, so fixed-point coordinates stay small), and rasterised with integer edge
//! functions (8 sub-pixel bits, top-left fill rule) into a buffer of `1/z` and triangle ids.
//! Colour, shading, fog and labels are resolved once per pixel afterwards.

use rayon::prelude::*;
use spatialnav_scenes::TriMesh;

use crate::error::{EnvError, Result};

/// Sub-pixel precision of the fixed-point screen coordinates, in bits.
const SUBPIXEL_BITS: u32 = 8;
/// One pixel in fixed-point units.
const SUB: i64 = 1 << SUBPIXEL_BITS;
/// Triangles per culling cluster.
const CLUSTER: usize = 32;
/// The guard band, in multiples of the half-width of the view: triangles reaching past it are
/// clipped, the rest are only clamped to the image.
const GUARD: f32 = 4.0;
/// The largest image side accepted.
pub const MAX_IMAGE_SIDE: u32 = 8192;
/// The largest number of views of one [`Rasteriser::render_views`] call.
pub const MAX_VIEWS: usize = 4096;
/// The id buffer's "no triangle".
const NONE: u32 = u32::MAX;

/// A pinhole camera with MatterSim's conventions, in the world frame (z up, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// The centre of projection.
    pub position: [f64; 3],
    /// Radians; 0 looks along +y, positive turns right (towards +x).
    pub heading: f64,
    /// Radians; 0 is level, positive looks up.
    pub elevation: f64,
    /// Horizontal field of view in radians, in (0, π); the vertical one follows from the
    /// aspect ratio (square pixels).
    pub hfov: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Distance of the near clipping plane along the view axis (m), > 0.
    pub near: f64,
    /// Distance of the far clipping plane along the view axis (m), > `near` (may be infinite).
    pub far: f64,
}

impl Default for Camera {
    /// At the origin, level, facing +y, 90° field of view, 256×256, near 0.05 m, far 100 m.
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            heading: 0.0,
            elevation: 0.0,
            hfov: std::f64::consts::FRAC_PI_2,
            width: 256,
            height: 256,
            near: 0.05,
            far: 100.0,
        }
    }
}

impl Camera {
    /// The default camera placed at `position`, looking along `heading` and `elevation`.
    pub fn new(position: [f64; 3], heading: f64, elevation: f64) -> Self {
        Self {
            position,
            heading,
            elevation,
            ..Self::default()
        }
    }

    /// Checks that the camera can be rendered: non-zero size of at most
    /// [`MAX_IMAGE_SIDE`], finite pose, field of view in (0, π), 0 < near < far.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(EnvError::Config(format!("camera: {m}")));
        if self.width == 0 || self.height == 0 {
            return bad(format!(
                "image size {}×{} must be at least 1×1",
                self.width, self.height
            ));
        }
        if self.width > MAX_IMAGE_SIDE || self.height > MAX_IMAGE_SIDE {
            return bad(format!(
                "image size {}×{} exceeds {MAX_IMAGE_SIDE} pixels a side",
                self.width, self.height
            ));
        }
        if self.position.iter().any(|v| !v.is_finite()) {
            return bad(format!("position {:?} must be finite", self.position));
        }
        if !self.heading.is_finite() || !self.elevation.is_finite() {
            return bad(format!(
                "heading {} and elevation {} must be finite",
                self.heading, self.elevation
            ));
        }
        if !(self.hfov > 0.0 && self.hfov < std::f64::consts::PI) {
            return bad(format!("hfov {} rad must be in (0, π) radians", self.hfov));
        }
        if !(self.near > 0.0 && self.near.is_finite()) {
            return bad(format!("near {} must be positive and finite", self.near));
        }
        if self.far.is_nan() || self.far <= self.near {
            return bad(format!(
                "far {} must be greater than near {}",
                self.far, self.near
            ));
        }
        Ok(())
    }

    /// The unit axes `[right, up, forward]` of the camera in the world frame.
    pub fn axes(&self) -> [[f64; 3]; 3] {
        let (sh, ch) = self.heading.sin_cos();
        let (se, ce) = self.elevation.sin_cos();
        let forward = [sh * ce, ch * ce, se];
        let right = [ch, -sh, 0.0];
        let up = [-sh * se, -ch * se, ce];
        [right, up, forward]
    }

    /// The focal length in pixels (the same horizontally and vertically).
    pub fn focal(&self) -> f64 {
        self.width as f64 / 2.0 / (self.hfov / 2.0).tan()
    }

    /// Projects a world point to `[x, y, depth]`: continuous pixel coordinates (the centre of
    /// pixel `(i, j)` is `(i + 0.5, j + 0.5)`) and the distance along the view axis; `None`
    /// when the point is not in front of the near plane. The point may fall outside the image.
    pub fn project(&self, point: [f64; 3]) -> Option<[f64; 3]> {
        let d = [
            point[0] - self.position[0],
            point[1] - self.position[1],
            point[2] - self.position[2],
        ];
        let [r, u, f] = self.axes();
        let dot = |a: [f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        let (x, y, z) = (dot(r), dot(u), dot(f));
        if z.is_nan() || z < self.near {
            return None;
        }
        let focal = self.focal();
        Some([
            self.width as f64 / 2.0 + focal * x / z,
            self.height as f64 / 2.0 - focal * y / z,
            z,
        ])
    }
}

/// What to draw and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Darken surfaces seen at grazing angles: factor `0.6 + 0.4·|cos|` between the surface
    /// normal and the viewing ray (as the exploration point clouds are shaded).
    pub shading: bool,
    /// Distance from the camera (m) where fog begins.
    pub fog_start: f64,
    /// Distance (m) where fog hides everything; `fog_start = ∞` turns fog off.
    pub fog_end: f64,
    /// The colour of the fog.
    pub fog_colour: [u8; 3],
    /// The colour of pixels that see nothing.
    pub background: [u8; 3],
    /// Whether to return the depth image.
    pub depth: bool,
    /// Whether to return the semantic and instance images.
    pub semantics: bool,
}

impl Default for RenderOptions {
    /// Shading on, light grey fog from 8 m to 20 m, the same grey as background, depth and
    /// semantics on.
    fn default() -> Self {
        Self {
            shading: true,
            fog_start: 8.0,
            fog_end: 20.0,
            fog_colour: [200, 200, 200],
            background: [200, 200, 200],
            depth: true,
            semantics: true,
        }
    }
}

impl RenderOptions {
    /// Checks the fog distances: not NaN, `0 ≤ fog_start ≤ fog_end`.
    pub fn validate(&self) -> Result<()> {
        if self.fog_start.is_nan()
            || self.fog_end.is_nan()
            || self.fog_start < 0.0
            || self.fog_end < self.fog_start
        {
            return Err(EnvError::Config(format!(
                "render options: fog from {} m to {} m must satisfy 0 ≤ fog_start ≤ fog_end",
                self.fog_start, self.fog_end
            )));
        }
        Ok(())
    }
}

/// One rendered picture.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGB, 3 bytes a pixel, top row first.
    pub rgb: Vec<u8>,
    /// Distance along the view axis (m) per pixel, `f32::INFINITY` where nothing is seen.
    pub depth: Option<Vec<f32>>,
    /// mpcat40 index per pixel, 0 where nothing is seen.
    pub semantic: Option<Vec<u16>>,
    /// Instance id per pixel, 0 where nothing (or no instance) is seen.
    pub instance: Option<Vec<u32>>,
}

impl Frame {
    /// The index of pixel `(x, y)` in the per-pixel vectors (`None` outside the image).
    pub fn index(&self, x: u32, y: u32) -> Option<usize> {
        (x < self.width && y < self.height).then(|| y as usize * self.width as usize + x as usize)
    }

    /// The colour of pixel `(x, y)` (`None` outside the image).
    pub fn rgb_at(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        let i = self.index(x, y)? * 3;
        Some([self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]])
    }

    /// The picture as a binary PPM (P6) file.
    pub fn to_ppm(&self) -> Vec<u8> {
        let mut out = format!("P6\n{} {}\n255\n", self.width, self.height).into_bytes();
        out.extend_from_slice(&self.rgb);
        out
    }
}

/// A group of triangles that are culled together.
#[derive(Debug, Clone, Copy)]
struct Cluster {
    start: u32,
    end: u32,
    centre: [f32; 3],
    radius: f32,
}

/// A mesh prepared for rendering: triangles sorted for locality, with their corners, normals,
/// colours and labels. Build it once per mesh and render many views.
#[derive(Debug, Clone)]
pub struct Rasteriser {
    corners: Vec<[[f32; 3]; 3]>,
    normals: Vec<[f32; 3]>,
    colours: Vec<[u8; 3]>,
    categories: Vec<u16>,
    instances: Vec<u32>,
    clusters: Vec<Cluster>,
}

/// How a bounding sphere lies relative to the frustum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Outside,
    Inside,
    Partial,
}

/// The per-view constants.
struct View {
    origin: [f32; 3],
    right: [f32; 3],
    up: [f32; 3],
    forward: [f32; 3],
    width: usize,
    height: usize,
    cx: f32,
    cy: f32,
    focal: f32,
    tan_x: f32,
    tan_y: f32,
    /// `1 / sqrt(1 + tan²)` for the side planes.
    norm_x: f32,
    norm_y: f32,
    near: f32,
    far: f32,
}

impl View {
    fn new(camera: &Camera) -> Self {
        let [r, u, f] = camera.axes();
        let c32 = |a: [f64; 3]| a.map(|v| v as f32);
        let tan_x = (camera.hfov / 2.0).tan();
        let tan_y = tan_x * camera.height as f64 / camera.width as f64;
        Self {
            origin: c32(camera.position),
            right: c32(r),
            up: c32(u),
            forward: c32(f),
            width: camera.width as usize,
            height: camera.height as usize,
            cx: camera.width as f32 / 2.0,
            cy: camera.height as f32 / 2.0,
            focal: camera.focal() as f32,
            tan_x: tan_x as f32,
            tan_y: tan_y as f32,
            norm_x: (1.0 / (1.0 + tan_x * tan_x).sqrt()) as f32,
            norm_y: (1.0 / (1.0 + tan_y * tan_y).sqrt()) as f32,
            near: camera.near as f32,
            far: if camera.far.is_finite() {
                camera.far as f32
            } else {
                f32::INFINITY
            },
        }
    }

    /// A world point in the camera frame `[right, up, forward]`.
    #[inline(always)]
    fn to_camera(&self, p: [f32; 3]) -> [f32; 3] {
        let d = [
            p[0] - self.origin[0],
            p[1] - self.origin[1],
            p[2] - self.origin[2],
        ];
        [dot3(d, self.right), dot3(d, self.up), dot3(d, self.forward)]
    }

    fn classify(&self, centre: [f32; 3], radius: f32) -> Side {
        let [x, y, z] = self.to_camera(centre);
        if z + radius < self.near || z - radius > self.far {
            return Side::Outside;
        }
        let distances = [
            (self.tan_x * z - x) * self.norm_x,
            (self.tan_x * z + x) * self.norm_x,
            (self.tan_y * z - y) * self.norm_y,
            (self.tan_y * z + y) * self.norm_y,
        ];
        if distances.iter().any(|&d| d < -radius) {
            return Side::Outside;
        }
        if z - radius >= self.near
            && z + radius <= self.far
            && distances.iter().all(|&d| d >= radius)
        {
            Side::Inside
        } else {
            Side::Partial
        }
    }

    /// Bits of the frustum planes a camera-frame point is outside of.
    #[inline(always)]
    fn outcode(&self, [x, y, z]: [f32; 3]) -> u8 {
        (u8::from(z < self.near))
            | (u8::from(z > self.far) << 1)
            | (u8::from(x > self.tan_x * z) << 2)
            | (u8::from(-x > self.tan_x * z) << 3)
            | (u8::from(y > self.tan_y * z) << 4)
            | (u8::from(-y > self.tan_y * z) << 5)
    }

    /// Bits of the clipping planes (near, then the guard band) a point is outside of.
    #[inline(always)]
    fn clipcode(&self, [x, y, z]: [f32; 3]) -> u8 {
        // The bits follow the order of CLIP_PLANES.
        let gx = GUARD * self.tan_x * z;
        let gy = GUARD * self.tan_y * z;
        (u8::from(z < self.near))
            | (u8::from(x > gx) << 1)
            | (u8::from(-x > gx) << 2)
            | (u8::from(y > gy) << 3)
            | (u8::from(-y > gy) << 4)
    }

    /// Signed distance-like value of a point to a clipping plane (≥ 0 inside).
    #[inline(always)]
    fn clip_distance(&self, plane: ClipPlane, [x, y, z]: [f32; 3]) -> f32 {
        match plane {
            ClipPlane::Near => z - self.near,
            ClipPlane::Right => GUARD * self.tan_x * z - x,
            ClipPlane::Left => GUARD * self.tan_x * z + x,
            ClipPlane::Top => GUARD * self.tan_y * z - y,
            ClipPlane::Bottom => GUARD * self.tan_y * z + y,
        }
    }

    /// The fixed-point screen position and `1/z` of a camera-frame point in front of the
    /// near plane.
    #[inline(always)]
    fn project(&self, [x, y, z]: [f32; 3]) -> ScreenVertex {
        let iz = 1.0 / z;
        let sx = self.cx + self.focal * x * iz;
        let sy = self.cy - self.focal * y * iz;
        ScreenVertex {
            x: round_i64(sx * SUB as f32),
            y: round_i64(sy * SUB as f32),
            iz,
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum ClipPlane {
    Near,
    Right,
    Left,
    Top,
    Bottom,
}

const CLIP_PLANES: [ClipPlane; 5] = [
    ClipPlane::Near,
    ClipPlane::Right,
    ClipPlane::Left,
    ClipPlane::Top,
    ClipPlane::Bottom,
];

#[derive(Debug, Clone, Copy)]
struct ScreenVertex {
    x: i64,
    y: i64,
    iz: f32,
}

/// The z-buffer (of `1/z`, larger is nearer) and the id of the triangle seen per pixel.
#[derive(Default)]
struct Target {
    inv_depth: Vec<f32>,
    ids: Vec<u32>,
    /// The length of the viewing ray of each pixel at unit depth, for the view geometry in
    /// `rays_for` (width, height, focal length bits): the same for every view of a ring.
    ray_len: Vec<f32>,
    rays_for: (usize, usize, u32),
}

thread_local! {
    /// Buffers reused by the renders of one thread.
    static SCRATCH: std::cell::RefCell<Target> = std::cell::RefCell::new(Target::default());
}

/// The length of each pixel's viewing ray at unit depth, `√(a² + b² + 1)` for the ray
/// `(a, b, 1)` through the pixel's centre in the camera frame, row by row.
fn ray_lengths(view: &View, out: &mut Vec<f32>) {
    let inv_focal = 1.0 / view.focal;
    let a0 = (0.5 - view.cx) * inv_focal;
    out.clear();
    for y in 0..view.height {
        let b = -((y as f32 + 0.5) - view.cy) * inv_focal;
        let b2 = b * b + 1.0;
        out.extend((0..view.width).map(|x| {
            let a = a0 + x as f32 * inv_focal;
            (a * a + b2).sqrt()
        }));
    }
}

/// Rounds to the nearest integer (halves up) without a libm call.
#[inline(always)]
fn round_i64(v: f32) -> i64 {
    let t = v + 0.5;
    let i = t as i64;
    if (i as f32) > t {
        i - 1
    } else {
        i
    }
}

#[inline(always)]
fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Spreads the low 10 bits of `v` to every third bit.
fn spread_bits(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    x = (x | (x << 2)) & 0x0924_9249;
    x
}

impl Rasteriser {
    /// Prepares a mesh; fails when the mesh is inconsistent (see [`TriMesh::validate`]).
    pub fn new(mesh: &TriMesh) -> Result<Self> {
        mesh.validate()
            .map_err(|m| EnvError::Config(format!("rasteriser: mesh: {m}")))?;
        let n = mesh.len();
        let tris: Vec<[[f32; 3]; 3]> = (0..n).map(|i| mesh.triangle(i)).collect();
        let centroid = |t: &[[f32; 3]; 3]| -> [f32; 3] {
            std::array::from_fn(|d| (t[0][d] + t[1][d] + t[2][d]) / 3.0)
        };
        // Sort along a Morton curve of the centroids so clusters are compact.
        let (lo, hi) = mesh.bounds().unwrap_or(([0.0; 3], [1.0; 3]));
        let scale: [f32; 3] = std::array::from_fn(|d| 1023.0 / (hi[d] - lo[d]).max(1e-6));
        let mut order: Vec<(u32, u32)> = tris
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let c = centroid(t);
                let q = |d: usize| ((c[d] - lo[d]) * scale[d]).clamp(0.0, 1023.0) as u32;
                (
                    spread_bits(q(0)) | spread_bits(q(1)) << 1 | spread_bits(q(2)) << 2,
                    i as u32,
                )
            })
            .collect();
        order.sort_unstable();
        let corners: Vec<[[f32; 3]; 3]> = order.iter().map(|&(_, i)| tris[i as usize]).collect();
        let normals = order
            .iter()
            .map(|&(_, i)| mesh.normal(i as usize))
            .collect();
        let colours = order
            .iter()
            .map(|&(_, i)| mesh.colours[i as usize])
            .collect();
        let categories = order
            .iter()
            .map(|&(_, i)| mesh.categories[i as usize].index() as u16)
            .collect();
        let instances = order
            .iter()
            .map(|&(_, i)| mesh.instances[i as usize])
            .collect();
        let clusters = corners
            .chunks(CLUSTER)
            .enumerate()
            .map(|(k, chunk)| {
                let mut lo = [f32::INFINITY; 3];
                let mut hi = [f32::NEG_INFINITY; 3];
                for p in chunk.iter().flatten() {
                    for d in 0..3 {
                        lo[d] = lo[d].min(p[d]);
                        hi[d] = hi[d].max(p[d]);
                    }
                }
                let centre: [f32; 3] = std::array::from_fn(|d| (lo[d] + hi[d]) / 2.0);
                let radius = chunk
                    .iter()
                    .flatten()
                    .map(|p| {
                        let d: [f32; 3] = std::array::from_fn(|i| p[i] - centre[i]);
                        dot3(d, d)
                    })
                    .fold(0.0f32, f32::max)
                    .sqrt()
                    * 1.0001
                    + 1e-5;
                let start = (k * CLUSTER) as u32;
                Cluster {
                    start,
                    end: start + chunk.len() as u32,
                    centre,
                    radius,
                }
            })
            .collect();
        Ok(Self {
            corners,
            normals,
            colours,
            categories,
            instances,
            clusters,
        })
    }

    /// The number of triangles.
    pub fn len(&self) -> usize {
        self.corners.len()
    }

    /// Whether there is no triangle.
    pub fn is_empty(&self) -> bool {
        self.corners.is_empty()
    }

    /// Renders one view.
    pub fn render(&self, camera: &Camera, options: &RenderOptions) -> Result<Frame> {
        let mut frame = Frame {
            width: 0,
            height: 0,
            rgb: Vec::new(),
            depth: None,
            semantic: None,
            instance: None,
        };
        self.render_into(camera, options, &mut frame)?;
        Ok(frame)
    }

    /// Renders one view into `frame`, reusing its buffers (faster when rendering many views
    /// in a row); on error `frame` is left unchanged.
    pub fn render_into(
        &self,
        camera: &Camera,
        options: &RenderOptions,
        frame: &mut Frame,
    ) -> Result<()> {
        camera.validate()?;
        options.validate()?;
        let view = View::new(camera);
        let pixels = view.width * view.height;
        // The z and id buffers are kept per thread between renders (no page faults per view).
        let mut target = SCRATCH.with(|s| std::mem::take(&mut *s.borrow_mut()));
        target.inv_depth.clear();
        target.inv_depth.resize(pixels, 1.0 / view.far);
        target.ids.clear();
        target.ids.resize(pixels, NONE);
        for cluster in &self.clusters {
            let side = view.classify(cluster.centre, cluster.radius);
            if side == Side::Outside {
                continue;
            }
            for t in cluster.start..cluster.end {
                self.draw_triangle(t, &view, side == Side::Partial, &mut target);
            }
        }
        let key = (view.width, view.height, view.focal.to_bits());
        if target.rays_for != key || target.ray_len.len() != pixels {
            ray_lengths(&view, &mut target.ray_len);
            target.rays_for = key;
        }
        self.resolve(&view, &target, options, frame);
        SCRATCH.with(|s| *s.borrow_mut() = target);
        Ok(())
    }

    /// Renders `count` level-spaced views of `size`×`size` pixels from `position`, the first
    /// looking along `heading`, each next one turned right by 360°/`count`, all with the
    /// default camera's 90° field of view and clipping planes; in parallel.
    pub fn render_views(
        &self,
        position: [f64; 3],
        heading: f64,
        elevation: f64,
        count: usize,
        size: u32,
        options: &RenderOptions,
    ) -> Result<Vec<Frame>> {
        let camera = Camera {
            position,
            heading,
            elevation,
            width: size,
            height: size,
            ..Camera::default()
        };
        self.render_ring(&camera, count, options)
    }

    /// Renders `count` views of `camera`, turned right by 360°/`count` each, in parallel;
    /// 1 ≤ `count` ≤ [`MAX_VIEWS`].
    pub fn render_ring(
        &self,
        camera: &Camera,
        count: usize,
        options: &RenderOptions,
    ) -> Result<Vec<Frame>> {
        let mut frames = Vec::new();
        self.render_ring_into(camera, count, options, &mut frames)?;
        Ok(frames)
    }

    /// As [`Rasteriser::render_ring`], into `frames` (resized to `count`), reusing the
    /// buffers of the frames already there.
    pub fn render_ring_into(
        &self,
        camera: &Camera,
        count: usize,
        options: &RenderOptions,
        frames: &mut Vec<Frame>,
    ) -> Result<()> {
        if count == 0 || count > MAX_VIEWS {
            return Err(EnvError::Config(format!(
                "render views: count {count} must be between 1 and {MAX_VIEWS}"
            )));
        }
        camera.validate()?;
        options.validate()?;
        let step = std::f64::consts::TAU / count as f64;
        frames.resize_with(count, || Frame {
            width: 0,
            height: 0,
            rgb: Vec::new(),
            depth: None,
            semantic: None,
            instance: None,
        });
        frames
            .par_iter_mut()
            .enumerate()
            .try_for_each(|(k, frame)| {
                let view = Camera {
                    heading: (camera.heading + step * k as f64).rem_euclid(std::f64::consts::TAU),
                    ..*camera
                };
                self.render_into(&view, options, frame)
            })
    }

    /// Transforms, culls, clips and rasterises one triangle.
    #[inline]
    fn draw_triangle(&self, t: u32, view: &View, partial: bool, target: &mut Target) {
        let tri = &self.corners[t as usize];
        let c = [
            view.to_camera(tri[0]),
            view.to_camera(tri[1]),
            view.to_camera(tri[2]),
        ];
        if partial {
            if view.outcode(c[0]) & view.outcode(c[1]) & view.outcode(c[2]) != 0 {
                return;
            }
            let clip = view.clipcode(c[0]) | view.clipcode(c[1]) | view.clipcode(c[2]);
            if clip != 0 {
                self.draw_clipped(t, c, clip, view, target);
                return;
            }
        }
        let s = [view.project(c[0]), view.project(c[1]), view.project(c[2])];
        rasterise(s, t, view, target);
    }

    /// Clips a camera-frame triangle against the planes in `clip` (Sutherland–Hodgman) and
    /// rasterises the fan of the remaining polygon.
    fn draw_clipped(&self, t: u32, c: [[f32; 3]; 3], clip: u8, view: &View, target: &mut Target) {
        const CAP: usize = 3 + CLIP_PLANES.len();
        let mut poly = [[0.0f32; 3]; CAP];
        let mut len = 3;
        poly[..3].copy_from_slice(&c);
        let mut next = [[0.0f32; 3]; CAP];
        for (k, plane) in CLIP_PLANES.iter().enumerate() {
            if clip & (1 << k) == 0 {
                continue;
            }
            let mut out = 0;
            for i in 0..len {
                let a = poly[i];
                let b = poly[(i + 1) % len];
                let da = view.clip_distance(*plane, a);
                let db = view.clip_distance(*plane, b);
                if da >= 0.0 && out < CAP {
                    next[out] = a;
                    out += 1;
                }
                if (da >= 0.0) != (db >= 0.0) {
                    let s = da / (da - db);
                    if out < CAP {
                        next[out] = std::array::from_fn(|d| a[d] + (b[d] - a[d]) * s);
                        out += 1;
                    }
                }
            }
            len = out;
            poly[..len].copy_from_slice(&next[..len]);
            if len < 3 {
                return;
            }
        }
        // Guard against points a rounding error put just behind the near plane.
        for p in &mut poly[..len] {
            p[2] = p[2].max(view.near);
        }
        let first = view.project(poly[0]);
        let mut prev = view.project(poly[1]);
        for p in &poly[2..len] {
            let cur = view.project(*p);
            rasterise([first, prev, cur], t, view, target);
            prev = cur;
        }
    }

    /// Turns the id and depth buffers into a frame.
    fn resolve(&self, view: &View, target: &Target, options: &RenderOptions, frame: &mut Frame) {
        let pixels = view.width * view.height;
        frame.width = view.width as u32;
        frame.height = view.height as u32;
        let mut rgb = std::mem::take(&mut frame.rgb);
        rgb.clear();
        rgb.resize(pixels * 3, 0);
        let ids = &target.ids;
        match (options.depth, &mut frame.depth) {
            (false, d) => *d = None,
            (true, d) => {
                let d = d.get_or_insert_with(Vec::new);
                d.clear();
                d.extend(ids.iter().zip(&target.inv_depth).map(|(&id, &iz)| {
                    if id == NONE {
                        f32::INFINITY
                    } else {
                        1.0 / iz
                    }
                }));
            }
        }
        match (options.semantics, &mut frame.semantic) {
            (false, s) => *s = None,
            (true, s) => {
                let s = s.get_or_insert_with(Vec::new);
                s.clear();
                s.extend(
                    ids.iter()
                        .map(|&id| self.categories.get(id as usize).copied().unwrap_or(0)),
                );
            }
        }
        match (options.semantics, &mut frame.instance) {
            (false, s) => *s = None,
            (true, s) => {
                let s = s.get_or_insert_with(Vec::new);
                s.clear();
                s.extend(
                    ids.iter()
                        .map(|&id| self.instances.get(id as usize).copied().unwrap_or(0)),
                );
            }
        }
        let fog_start = options.fog_start as f32;
        let fog_end = options.fog_end as f32;
        let fog_scale = if fog_end > fog_start {
            1.0 / (fog_end - fog_start)
        } else {
            f32::INFINITY
        };
        let fog_colour = options.fog_colour.map(f32::from);
        let inv_focal = 1.0 / view.focal;
        let a0 = (0.5 - view.cx) * inv_focal;
        // The colour and camera-frame normal of the last triangle seen: neighbours repeat.
        let mut last = NONE;
        let flat = !options.shading && fog_start == f32::INFINITY;
        let mut base_colour = [0.0f32; 3];
        let mut n_cam = [0.0f32; 3];
        for y in 0..view.height {
            let b = -((y as f32 + 0.5) - view.cy) * inv_focal;
            let start = y * view.width;
            let rays = &target.ray_len[start..start + view.width];
            let ids = &target.ids[start..start + view.width];
            let inv = &target.inv_depth[start..start + view.width];
            let out_row = &mut rgb[start * 3..(start + view.width) * 3];
            for (x, (((&id, &iz), out), &ray_len)) in ids
                .iter()
                .zip(inv)
                .zip(out_row.chunks_exact_mut(3))
                .zip(rays)
                .enumerate()
            {
                if id == NONE {
                    out.copy_from_slice(&options.background);
                    continue;
                }
                if flat {
                    // No shading and no fog: the triangle's colour as it is.
                    out.copy_from_slice(&self.colours[id as usize]);
                    continue;
                }
                if id != last {
                    last = id;
                    base_colour = self.colours[id as usize].map(f32::from);
                    let n = self.normals[id as usize];
                    n_cam = [dot3(n, view.right), dot3(n, view.up), dot3(n, view.forward)];
                }
                let a = a0 + x as f32 * inv_focal;
                let mut colour = base_colour;
                if options.shading {
                    let cos = ((a * n_cam[0] + b * n_cam[1] + n_cam[2]) / ray_len)
                        .abs()
                        .min(1.0);
                    let f = 0.6 + 0.4 * cos;
                    colour = colour.map(|c| c * f);
                }
                let distance = (1.0 / iz) * ray_len;
                if distance >= fog_start {
                    let fog = ((distance - fog_start) * fog_scale).min(1.0);
                    for d in 0..3 {
                        colour[d] += (fog_colour[d] - colour[d]) * fog;
                    }
                }
                for d in 0..3 {
                    // Round half up; `as` saturates at 0 and 255.
                    out[d] = (colour[d] + 0.5) as u8;
                }
            }
        }
        frame.rgb = rgb;
    }
}

/// The edge function of `a → b` at `p` (fixed point): positive on the interior side of a
/// triangle with positive area.
#[inline(always)]
fn edge(a: ScreenVertex, b: ScreenVertex, px: i64, py: i64) -> i64 {
    (b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x)
}

/// Rasterises one screen triangle with the top-left fill rule into the z-buffer, interpolating
/// `1/z` linearly in screen space (perspective correct depth).
#[inline]
fn rasterise(s: [ScreenVertex; 3], id: u32, view: &View, target: &mut Target) {
    let [v0, mut v1, mut v2] = s;
    let mut area = edge(v0, v1, v2.x, v2.y);
    if area == 0 {
        return;
    }
    if area < 0 {
        std::mem::swap(&mut v1, &mut v2);
        area = -area;
    }
    // The pixels whose centres (at +½) lie in the bounding box.
    let first = |v: i64| (v - SUB / 2 + SUB - 1) >> SUBPIXEL_BITS;
    let last = |v: i64| (v - SUB / 2) >> SUBPIXEL_BITS;
    let min_x = first(v0.x.min(v1.x).min(v2.x)).max(0);
    let max_x = last(v0.x.max(v1.x).max(v2.x)).min(view.width as i64 - 1);
    let min_y = first(v0.y.min(v1.y).min(v2.y)).max(0);
    let max_y = last(v0.y.max(v1.y).max(v2.y)).min(view.height as i64 - 1);
    if min_x > max_x || min_y > max_y {
        return;
    }
    // Edges opposite v0, v1, v2: (v1→v2), (v2→v0), (v0→v1).
    let edges = [(v1, v2), (v2, v0), (v0, v1)];
    let px = min_x * SUB + SUB / 2;
    let py = min_y * SUB + SUB / 2;
    let mut row = [0i64; 3];
    let mut step_x = [0i64; 3];
    let mut step_y = [0i64; 3];
    for (k, (a, b)) in edges.iter().enumerate() {
        let ea = a.y - b.y; // ∂E/∂x
        let eb = b.x - a.x; // ∂E/∂y
        let top_left = ea > 0 || (ea == 0 && eb > 0);
        row[k] = edge(*a, *b, px, py) - i64::from(!top_left);
        step_x[k] = ea * SUB;
        step_y[k] = eb * SUB;
    }
    // 1/z = Σ wₖ·izₖ / area, linear in the pixel position.
    let inv_area = 1.0 / area as f64;
    let iz = [v0.iz as f64, v1.iz as f64, v2.iz as f64];
    let dz_dx = ((step_x[0] as f64 * iz[0] + step_x[1] as f64 * iz[1] + step_x[2] as f64 * iz[2])
        * inv_area) as f32;
    let dz_dy =
        (step_y[0] as f64 * iz[0] + step_y[1] as f64 * iz[1] + step_y[2] as f64 * iz[2]) * inv_area;
    let mut z_row = (edge(v1, v2, px, py) as f64 * iz[0]
        + edge(v2, v0, px, py) as f64 * iz[1]
        + edge(v0, v1, px, py) as f64 * iz[2])
        * inv_area;
    let span = max_x - min_x + 1;
    for y in min_y as usize..=max_y as usize {
        // The covered pixels of the row, exactly: where every edge value is ≥ 0.
        let mut lo = 0i64;
        let mut hi = span - 1;
        for k in 0..3 {
            let (w, s) = (row[k], step_x[k]);
            if s > 0 {
                if w < 0 {
                    lo = lo.max((-w + s - 1) / s);
                }
            } else if s < 0 {
                if w < 0 {
                    hi = -1;
                } else {
                    hi = hi.min(w / -s);
                }
            } else if w < 0 {
                hi = -1;
            }
        }
        if lo <= hi {
            let mut z = (z_row + lo as f64 * dz_dx as f64) as f32;
            let base = y * view.width + (min_x + lo) as usize;
            let n = (hi - lo + 1) as usize;
            let depths = &mut target.inv_depth[base..base + n];
            let ids = &mut target.ids[base..base + n];
            for (d, i) in depths.iter_mut().zip(ids.iter_mut()) {
                if z > *d {
                    *d = z;
                    *i = id;
                }
                z += dz_dx;
            }
        }
        row[0] += step_y[0];
        row[1] += step_y[1];
        row[2] += step_y[2];
        z_row += dz_dy;
    }
}
