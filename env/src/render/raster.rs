//! The egocentric software rasteriser: pictures (colour, depth, semantics, instances) of any
//! labelled scene mesh from a pinhole camera, on the CPU.
//!
//! Conventions are MatterSim's (see DESIGN.md): heading 0 looks along +y, a positive heading
//! turns right (clockwise seen from above, towards +x), a positive elevation looks up; image x
//! grows to the right and image y downwards.
//!
//! The pipeline: triangles are sorted along a Morton curve once and grouped into clusters of
//! 64 with bounding spheres and boxes, each cluster's distinct corners stored once. Per view,
//! clusters outside the frustum are skipped and the rest are visited nearest sphere first; a
//! cluster, and then a triangle, is skipped when every 8×8 tile under its screen box already
//! holds something nearer (occlusion culling against lazily refreshed tile minima of `1/z`).
//! A drawn cluster's corners are transformed to the camera frame four at a time; triangles
//! are culled (outside the frustum, and seen from behind when asked for), clipped against the
//! near plane (and a guard band, so fixed-point coordinates stay small), and rasterised with
//! integer edge functions (8 sub-pixel bits, top-left fill rule) into a buffer of `1/z` and
//! triangle ids: small triangles (box ≤ 32 px) four pixels at a time over their box, larger
//! ones by exact row spans; the depth tests are written with explicit 4-lane vectors (`wide`),
//! since the compiler's own vectorisation of them came and went with unrelated edits. Colour,
//! shading, fog and labels are resolved once per pixel afterwards, in branch-free row loops.

use rayon::prelude::*;
use spatialnav_scenes::TriMesh;
use wide::{f32x4, i32x4, u32x4};

use crate::error::{EnvError, Result};

/// Sub-pixel precision of the fixed-point screen coordinates, in bits.
const SUBPIXEL_BITS: u32 = 8;
/// One pixel in fixed-point units.
const SUB: i64 = 1 << SUBPIXEL_BITS;
/// The largest width, in pixels, of the bounding box of a triangle drawn as a
/// [`SmallTriangle`]: any narrow triangle is one, as its box costs no more than its rows.
const SMALL: i64 = 32;
/// The largest height, in pixels, of a [`SmallTriangle`]'s box: its edge values must fit in
/// `i32` (see there).
const TALL: i64 = 256;
/// Triangles per culling cluster.
const CLUSTER: usize = 64;
/// Side of the square screen tiles of the occlusion test, in pixels.
const TILE: usize = 8;
/// The factor on the nearest `1/z` of what the occlusion test asks about: interpolated `1/z`
/// may exceed the corners' by rounding, so a small margin.
const DEPTH_MARGIN: f32 = 1.0001;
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
    /// Skip triangles seen from behind: those that run clockwise as the camera sees them,
    /// where [`TriMesh`] has every triangle counter-clockwise seen from the side it faces.
    /// The picture is the same when every surface faces the space the camera is in, as in the
    /// procedural houses (floors face up, ceilings down, stairwell sides inwards; walls, steps
    /// and objects are closed boxes facing out), and those facing away skip set-up: on the
    /// benchmark house 3.9k of the 7.1k triangles per view that reach it. Off by default: a
    /// mesh of unknown orientation (a scan, a file) is drawn from both sides.
    pub cull_back_faces: bool,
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
            cull_back_faces: false,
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

/// One rendered picture. `Frame::default()` is the empty one that rendering into fills.
#[derive(Debug, Clone, PartialEq, Default)]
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
    /// Its triangles, `start..end`.
    start: u32,
    end: u32,
    /// Its distinct corners in `Rasteriser::vertices`, `first_vertex..last_vertex`.
    first_vertex: u32,
    last_vertex: u32,
    centre: [f32; 3],
    radius: f32,
    /// Half the extent of the axis-aligned bounding box around `centre`.
    half: [f32; 3],
}

/// A cluster to draw in a view; clusters are visited in the order of `order`, nearest first.
#[derive(Debug, Clone, Copy)]
struct Visit {
    /// The smallest camera-frame depth of the cluster's bounding box.
    near: f32,
    /// The distance from the camera to the cluster's bounding sphere: clusters are visited
    /// nearest first by it. (By `near` instead, a large box with one corner close comes before
    /// what it hides less of, and occlusion culls less: 1% more instructions per ring.)
    order: f32,
    cluster: u32,
    partial: bool,
    /// The tiles `[x0, y0, x1, y1]` (inclusive) the box covers on screen, when the box lies
    /// wholly in front of the near plane (else it cannot be tested for occlusion).
    tiles: Option<[u16; 4]>,
}

/// A mesh prepared for rendering: triangles sorted for locality, with their corners, normals,
/// colours and labels. Build it once per mesh and render many views.
#[derive(Debug, Clone)]
pub struct Rasteriser {
    /// The distinct corners of each cluster's triangles, cluster after cluster, so that a
    /// view transforms a shared corner once.
    vertices: [Vec<f32>; 3],
    /// Per triangle, its corners as indices into its cluster's vertices.
    triangles: Vec<[u16; 3]>,
    /// Per triangle, its plane `n·p = d` as `[n₀, n₁, n₂, d]`, `n` the unit normal (zero for a
    /// degenerate triangle).
    planes: Vec<[f32; 4]>,
    /// Colours packed as `r | g << 8 | b << 16`.
    packed_colours: Vec<u32>,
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
    /// Whether every fixed-point screen coordinate inside the guard band (at most
    /// `(1 + GUARD)·max(cx, cy)` pixels from the origin) is in the range where [`round_i32`]
    /// is exact: images up to about 6,500 px.
    fast_rounding: bool,
    /// [`RenderOptions::cull_back_faces`].
    cull_back_faces: bool,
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
            // With 1% to spare for the rounding of the field of view.
            fast_rounding: (1.0 + GUARD as f64) * camera.width.max(camera.height) as f64 / 2.0
                * SUB as f64
                * 1.01
                < ROUND_I32_EXACT,
            cull_back_faces: false,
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

    /// The smallest depth of a camera-frame box and, when the box lies in front of the near
    /// plane, the tiles its projection covers.
    fn box_extent(&self, centre: [f32; 3], half: [f32; 3]) -> (f32, Option<[u16; 4]>) {
        let c = self.to_camera(centre);
        // The camera-frame offsets of the box's corners are ±a ± b ± c of these three.
        let axes = [
            [
                self.right[0] * half[0],
                self.up[0] * half[0],
                self.forward[0] * half[0],
            ],
            [
                self.right[1] * half[1],
                self.up[1] * half[1],
                self.forward[1] * half[1],
            ],
            [
                self.right[2] * half[2],
                self.up[2] * half[2],
                self.forward[2] * half[2],
            ],
        ];
        let reach_z = axes[0][2].abs() + axes[1][2].abs() + axes[2][2].abs();
        let near = c[2] - reach_z;
        if near <= self.near {
            return (near, None);
        }
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for k in 0..8 {
            let sign = |bit: usize| if k & (1 << bit) == 0 { -1.0 } else { 1.0 };
            let p: [f32; 3] = std::array::from_fn(|d| {
                c[d] + sign(0) * axes[0][d] + sign(1) * axes[1][d] + sign(2) * axes[2][d]
            });
            let iz = 1.0 / p[2];
            let sx = self.cx + self.focal * p[0] * iz;
            let sy = self.cy - self.focal * p[1] * iz;
            x0 = x0.min(sx);
            x1 = x1.max(sx);
            y0 = y0.min(sy);
            y1 = y1.max(sy);
        }
        // A pixel is drawn when its centre is covered; one pixel of margin for rounding.
        let tile = |v: f32, side: usize| -> u16 {
            let last = (side - 1) as f32;
            ((v.clamp(0.0, last) as usize) / TILE) as u16
        };
        let tiles = [
            tile(x0 - 1.0, self.width),
            tile(y0 - 1.0, self.height),
            tile(x1 + 1.0, self.width),
            tile(y1 + 1.0, self.height),
        ];
        (near, Some(tiles))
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

    /// The screen position in sub-pixel units, not yet rounded, and `1/z` of a camera-frame
    /// point in front of the near plane.
    #[inline(always)]
    fn screen(&self, [x, y, z]: [f32; 3]) -> (f32, f32, f32) {
        let iz = 1.0 / z;
        let sx = self.cx + self.focal * x * iz;
        let sy = self.cy - self.focal * y * iz;
        (sx * SUB as f32, sy * SUB as f32, iz)
    }

    /// The fixed-point screen position and `1/z` of a camera-frame point in front of the
    /// near plane.
    #[inline(always)]
    fn project(&self, c: [f32; 3]) -> ScreenVertex {
        let (x, y, iz) = self.screen(c);
        ScreenVertex {
            x: round_i64(x),
            y: round_i64(y),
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
    /// Per screen tile of `TILE`² pixels, the smallest `1/z` in it (its farthest surface),
    /// valid where `tile_stale` is false.
    tile_far: Vec<f32>,
    tile_stale: Vec<bool>,
    tiles_x: usize,
    /// The view's height: the buffers' rows (kept, not divided out per tile test).
    height: usize,
    /// The pixels `[x0, y0, x1, y1]` the triangles drawn since the last
    /// [`Target::mark_drawn`] may have changed.
    drawn: [i64; 4],
    /// The clusters to draw in the current view.
    visits: Vec<Visit>,
    /// The current cluster's corners.
    corners: Corners,
    /// Per triangle of the drawn clusters, what the colour pass needs (entries of other
    /// triangles are stale, and no pixel refers to them); a last entry for "no triangle".
    looks: Vec<ViewLook>,
    /// `1 / |ray|` for the viewing ray of each pixel at unit depth, for the view geometry in
    /// `rays_for` (width, height, focal length bits): the same for every view of a ring.
    inv_ray_len: Vec<f32>,
    rays_for: (usize, usize, u32),
}

impl Target {
    /// Clears the buffers for a view.
    fn clear(&mut self, view: &View) {
        let pixels = view.width * view.height;
        self.inv_depth.clear();
        self.inv_depth.resize(pixels, 1.0 / view.far);
        self.ids.clear();
        self.ids.resize(pixels, NONE);
        self.tiles_x = view.width.div_ceil(TILE);
        self.height = view.height;
        let tiles = self.tiles_x * view.height.div_ceil(TILE);
        self.tile_far.clear();
        self.tile_far.resize(tiles, 1.0 / view.far);
        self.tile_stale.clear();
        self.tile_stale.resize(tiles, false);
        self.drawn = [i64::MAX, i64::MAX, i64::MIN, i64::MIN];
    }

    /// Marks the tiles under the pixels drawn since the last call as stale.
    fn mark_drawn(&mut self) {
        let [x0, y0, x1, y1] = self.drawn;
        if x0 > x1 {
            return;
        }
        let t = TILE as i64;
        for ty in y0 / t..=y1 / t {
            let row = ty as usize * self.tiles_x;
            self.tile_stale[row + (x0 / t) as usize..=row + (x1 / t) as usize].fill(true);
        }
        self.drawn = [i64::MAX, i64::MAX, i64::MIN, i64::MIN];
    }

    /// The smallest `1/z` of tile `(tx, ty)`.
    fn farthest_in_tile(&self, tx: usize, ty: usize, width: usize, height: usize) -> f32 {
        let (px, py) = (tx * TILE, ty * TILE);
        let (w, h) = (TILE.min(width - px), TILE.min(height - py));
        let rows = (py..py + h).map(|y| &self.inv_depth[y * width + px..y * width + px + w]);
        if w == TILE {
            // Lane-wise minima over whole rows, which vectorise.
            let mut lanes = [f32::INFINITY; TILE];
            for row in rows {
                for (m, &v) in lanes.iter_mut().zip(row) {
                    *m = if v < *m { v } else { *m };
                }
            }
            lanes.iter().fold(f32::INFINITY, |m, &v| m.min(v))
        } else {
            rows.flatten().fold(f32::INFINITY, |m, &v| m.min(v))
        }
    }

    /// Whether every pixel of the tiles is nearer than `1/z = iz`, so that nothing at depth
    /// `1/iz` or beyond can show in them.
    fn hidden(&mut self, [x0, y0, x1, y1]: [u16; 4], iz: f32, width: usize) -> bool {
        let height = self.height;
        for ty in y0 as usize..=y1 as usize {
            for tx in x0 as usize..=x1 as usize {
                let t = ty * self.tiles_x + tx;
                if self.tile_stale[t] {
                    self.tile_far[t] = self.farthest_in_tile(tx, ty, width, height);
                    self.tile_stale[t] = false;
                }
                if self.tile_far[t] < iz {
                    return false;
                }
            }
        }
        true
    }
}

/// A triangle as one view shades it: the distance of its plane from the camera and its
/// colour.
#[derive(Debug, Clone, Copy, Default)]
struct ViewLook {
    /// `|n·(p - c)|` for the plane's unit normal `n`, a point `p` of it and the camera `c`.
    /// The point the pixel's ray `r` meets at distance `t` then has `|n·r̂|·t = offset`: the
    /// cosine of the shading is `offset / t`, no normal needed per pixel.
    offset: f32,
    /// `r | g << 8 | b << 16`.
    colour: u32,
}

/// A cluster's corners in a view, one vector per quantity so that the transform vectorises.
#[derive(Debug, Default)]
struct Corners {
    /// Camera-frame coordinates.
    cam: [Vec<f32>; 3],
    /// Screen position (fixed point) and `1/z`; meaningless behind the near plane.
    x: Vec<i32>,
    y: Vec<i32>,
    iz: Vec<f32>,
    /// [`View::outcode`] and [`View::clipcode`], for clusters that cross the frustum.
    outcode: Vec<u8>,
    clipcode: Vec<u8>,
}

impl Corners {
    /// The camera-frame corner `i`.
    fn camera(&self, i: usize) -> [f32; 3] {
        [self.cam[0][i], self.cam[1][i], self.cam[2][i]]
    }

    /// The screen corner `i`.
    fn screen(&self, i: usize) -> ScreenVertex {
        ScreenVertex {
            x: i64::from(self.x[i]),
            y: i64::from(self.y[i]),
            iz: self.iz[i],
        }
    }
}

/// Per-row buffers of the colour pass.
#[derive(Default)]
struct ShadeRow {
    /// Per pixel, the colour of its triangle as `r | g << 8 | b << 16`.
    colour: Vec<u32>,
    /// Per pixel, the [`ViewLook::offset`] of its triangle.
    offset: Vec<f32>,
    /// Per pixel, the final colour, packed as `colour`.
    shaded: Vec<u32>,
}

impl ShadeRow {
    fn resize(&mut self, width: usize) {
        self.offset.resize(width, 0.0);
        self.colour.resize(width, 0);
        self.shaded.resize(width, 0);
    }
}

thread_local! {
    /// The colour pass's row buffers of one thread.
    static SHADE: std::cell::RefCell<ShadeRow> = std::cell::RefCell::new(ShadeRow::default());
    /// Buffers reused by the renders of one thread.
    static SCRATCH: std::cell::RefCell<Target> = std::cell::RefCell::new(Target::default());
}

/// The inverse length of each pixel's viewing ray at unit depth, `1 / √(a² + b² + 1)` for the ray
/// `(a, b, 1)` through the pixel's centre in the camera frame, row by row.
fn inverse_ray_lengths(view: &View, out: &mut Vec<f32>) {
    let inv_focal = 1.0 / view.focal;
    let a0 = (0.5 - view.cx) * inv_focal;
    out.clear();
    for y in 0..view.height {
        let b = -((y as f32 + 0.5) - view.cy) * inv_focal;
        let b2 = b * b + 1.0;
        out.extend((0..view.width).map(|x| {
            let a = a0 + x as f32 * inv_focal;
            1.0 / (a * a + b2).sqrt()
        }));
    }
}

/// `v` in `[0, 255]` rounded to the nearest integer (halves to even). Adding 2²³ leaves the
/// rounded value in the low mantissa bits; unlike `as u8` (a saturating conversion) this
/// vectorises.
#[inline(always)]
fn round_to_byte(v: f32) -> u8 {
    (v + 8_388_608.0).to_bits() as u8
}

/// Below this magnitude [`round_i32`] is exact: 2²².
const ROUND_I32_EXACT: f64 = 4_194_304.0;

/// Rounds to the nearest integer (halves up) as [`round_i64`] does, exactly for
/// |v| < [`ROUND_I32_EXACT`] (meaningless beyond), with float operations and bit moves only,
/// so that it vectorises where `as i32` (a saturating conversion) does not.
#[inline(always)]
fn round_i32(v: f32) -> i32 {
    // Adding 1.5·2²³ leaves an integer in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let t = v + 0.5;
    let nearest = (t + MAGIC) - MAGIC;
    let floor = nearest - f32::from(u8::from(nearest > t));
    ((floor + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32)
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
        let planes = order
            .iter()
            .map(|&(_, i)| {
                let n = mesh.normal(i as usize);
                // Through the centroid: the point the triangle's corners round least around.
                let d = dot3(n, centroid(&tris[i as usize]));
                [n[0], n[1], n[2], d]
            })
            .collect();
        let packed_colours = order
            .iter()
            .map(|&(_, i)| {
                let [r, g, b] = mesh.colours[i as usize];
                u32::from_le_bytes([r, g, b, 0])
            })
            .collect();
        let categories = order
            .iter()
            .map(|&(_, i)| mesh.categories[i as usize].index() as u16)
            .collect();
        let instances = order
            .iter()
            .map(|&(_, i)| mesh.instances[i as usize])
            .collect();
        let mut vertices: [Vec<f32>; 3] = Default::default();
        let mut triangles: Vec<[u16; 3]> = Vec::with_capacity(n);
        let clusters = corners
            .chunks(CLUSTER)
            .enumerate()
            .map(|(k, chunk)| {
                let first_vertex = vertices[0].len();
                let mut index = std::collections::HashMap::new();
                for tri in chunk {
                    triangles.push(tri.map(|p| {
                        *index.entry(p.map(f32::to_bits)).or_insert_with(|| {
                            for (coords, v) in vertices.iter_mut().zip(p) {
                                coords.push(v);
                            }
                            (vertices[0].len() - 1 - first_vertex) as u16
                        })
                    }));
                }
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
                    first_vertex: first_vertex as u32,
                    last_vertex: vertices[0].len() as u32,
                    centre,
                    radius,
                    half: std::array::from_fn(|d| (hi[d] - lo[d]) / 2.0 * 1.0001 + 1e-5),
                }
            })
            .collect();
        Ok(Self {
            vertices,
            triangles,
            planes,
            packed_colours,
            categories,
            instances,
            clusters,
        })
    }

    /// The number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether there is no triangle.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Renders one view.
    pub fn render(&self, camera: &Camera, options: &RenderOptions) -> Result<Frame> {
        let mut frame = Frame::default();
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
        let view = View {
            cull_back_faces: options.cull_back_faces,
            ..View::new(camera)
        };
        let pixels = view.width * view.height;
        // The z and id buffers are kept per thread between renders (no page faults per view).
        let mut target = SCRATCH.with(|s| std::mem::take(&mut *s.borrow_mut()));
        target.clear(&view);
        target.looks.resize(self.len() + 1, ViewLook::default());
        let [r, g, b] = options.background;
        target.looks[self.len()] = ViewLook {
            colour: u32::from_le_bytes([r, g, b, 0]),
            ..ViewLook::default()
        };
        // Clusters in the frustum, nearest first, so that hidden ones can be skipped.
        let mut visits = std::mem::take(&mut target.visits);
        visits.clear();
        for (k, cluster) in self.clusters.iter().enumerate() {
            let side = view.classify(cluster.centre, cluster.radius);
            if side == Side::Outside {
                continue;
            }
            let (near, tiles) = view.box_extent(cluster.centre, cluster.half);
            let d: [f32; 3] = std::array::from_fn(|k| cluster.centre[k] - view.origin[k]);
            visits.push(Visit {
                near,
                order: dot3(d, d).sqrt() - cluster.radius,
                cluster: k as u32,
                partial: side == Side::Partial,
                tiles,
            });
        }
        visits.sort_unstable_by(|a, b| a.order.total_cmp(&b.order).then(a.cluster.cmp(&b.cluster)));
        for visit in &visits {
            if let Some(tiles) = visit.tiles {
                if target.hidden(tiles, DEPTH_MARGIN / visit.near, view.width) {
                    continue;
                }
            }
            self.draw_cluster(
                &self.clusters[visit.cluster as usize],
                &view,
                visit.partial,
                &mut target,
            );
            target.mark_drawn();
        }
        target.visits = visits;
        let key = (view.width, view.height, view.focal.to_bits());
        if target.rays_for != key || target.inv_ray_len.len() != pixels {
            inverse_ray_lengths(&view, &mut target.inv_ray_len);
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
        frames.resize_with(count, Frame::default);
        spatialnav_scenes::worker_pool::install(|| {
            frames
                .par_iter_mut()
                .enumerate()
                .try_for_each(|(k, frame)| {
                    let view = Camera {
                        heading: (camera.heading + step * k as f64)
                            .rem_euclid(std::f64::consts::TAU),
                        ..*camera
                    };
                    self.render_into(&view, options, frame)
                })
        })
    }

    /// Transforms a cluster's corners, then culls, clips and rasterises its triangles.
    fn draw_cluster(&self, cluster: &Cluster, view: &View, partial: bool, target: &mut Target) {
        let range = cluster.first_vertex as usize..cluster.last_vertex as usize;
        let n = range.len();
        let [xs, ys, zs] = &self.vertices;
        let (xs, ys, zs) = (&xs[range.clone()], &ys[range.clone()], &zs[range]);
        let mut corners = std::mem::take(&mut target.corners);
        let Corners {
            cam: [cx, cy, cz],
            x: sx,
            y: sy,
            iz: siz,
            outcode,
            clipcode,
        } = &mut corners;
        for v in [&mut *cx, &mut *cy, &mut *cz, &mut *siz] {
            v.resize(n, 0.0);
        }
        sx.resize(n, 0);
        sy.resize(n, 0);
        // Corners behind the near plane get a meaningless screen position: their triangles
        // are culled or clipped before it is read. The fast rounding where the view is small
        // enough for it to be exact, else the exact scalar one (`as i32` keeps the value,
        // which lies within the guard band's bound, or else is never read).
        let xyz = [xs, ys, zs];
        let cam = [cx.as_mut_slice(), cy.as_mut_slice(), cz.as_mut_slice()];
        let screen = [sx.as_mut_slice(), sy.as_mut_slice()];
        if view.fast_rounding {
            transform_corners(view, xyz, cam, screen, siz, round_i32);
        } else {
            transform_corners(view, xyz, cam, screen, siz, |v| round_i64(v) as i32);
        }
        if partial {
            outcode.resize(n, 0);
            clipcode.resize(n, 0);
            // Cut to the corners' count: no bounds checks, so the loop vectorises.
            let (cx, cy, cz) = (&cx[..n], &cy[..n], &cz[..n]);
            let (outcode, clipcode) = (&mut outcode[..n], &mut clipcode[..n]);
            for k in 0..n {
                let c = [cx[k], cy[k], cz[k]];
                outcode[k] = view.outcode(c);
                clipcode[k] = view.clipcode(c);
            }
        }
        // How the view shades the cluster's triangles, for the colour pass: a pixel can only
        // show a triangle of a drawn cluster.
        let span = cluster.start as usize..cluster.end as usize;
        for ((look, &[n0, n1, n2, d]), &colour) in target.looks[span.clone()]
            .iter_mut()
            .zip(&self.planes[span.clone()])
            .zip(&self.packed_colours[span.clone()])
        {
            *look = ViewLook {
                offset: (d - dot3([n0, n1, n2], view.origin)).abs(),
                colour,
            };
        }
        let triangles = &self.triangles[span];
        for (t, tri) in (cluster.start..).zip(triangles) {
            let [a, b, c] = [
                usize::from(tri[0]),
                usize::from(tri[1]),
                usize::from(tri[2]),
            ];
            if partial {
                if corners.outcode[a] & corners.outcode[b] & corners.outcode[c] != 0 {
                    continue;
                }
                let clip = corners.clipcode[a] | corners.clipcode[b] | corners.clipcode[c];
                if clip != 0 {
                    let cam = [a, b, c].map(|i| corners.camera(i));
                    self.draw_clipped(t, cam, clip, view, target);
                    continue;
                }
            }
            let screen = [corners.screen(a), corners.screen(b), corners.screen(c)];
            rasterise(screen, t, view, target);
        }
        target.corners = corners;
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
        // Every byte is written below: keep what is there rather than zero it first.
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
        let flat = !options.shading && fog_start == f32::INFINITY;
        let mut shade = SHADE.with(|s| std::mem::take(&mut *s.borrow_mut()));
        shade.resize(view.width);
        // The view's table, which the drawn clusters just filled: "no triangle" reads the last
        // entry, the background.
        let none = self.len();
        let looks = &target.looks[..=none];
        for y in 0..view.height {
            let start = y * view.width;
            let row = start..start + view.width;
            let ids = &target.ids[row.clone()];
            let out_row = &mut rgb[start * 3..(start + view.width) * 3];
            if flat {
                // No shading and no fog: the triangle's colour as it is.
                for (&id, out) in ids.iter().zip(out_row.chunks_exact_mut(3)) {
                    let c = looks[(id as usize).min(none)].colour;
                    out.copy_from_slice(&c.to_le_bytes()[..3]);
                }
                continue;
            }
            let ShadeRow {
                colour,
                offset,
                shaded,
            } = &mut shade;
            let inv_rays = &target.inv_ray_len[row.clone()];
            let inv = &target.inv_depth[row];
            // Gather, per pixel, the colour of its triangle (packed) and its plane's offset from
            // the view's table (in cache), without a branch ...
            for ((&id, colour), offset) in ids.iter().zip(colour.iter_mut()).zip(offset.iter_mut())
            {
                let look = looks[(id as usize).min(none)];
                *colour = look.colour;
                *offset = look.offset;
            }
            // ... and the arithmetic runs in one loop without branches, which vectorises: every
            // slice is cut to the row's width so the indexing needs no bounds checks. Pixels
            // that see nothing keep the background: factor 1, no fog.
            let n = view.width;
            let (ids, offset, inv_rays, inv) = (&ids[..n], &offset[..n], &inv_rays[..n], &inv[..n]);
            // `0.6 + 0.4·cos` shades, `1 + 0·cos` does not.
            let (base, gain) = if options.shading {
                (0.6, 0.4)
            } else {
                (1.0, 0.0)
            };
            let (colour, shaded) = (&colour[..n], &mut shaded[..n]);
            let [fog_r, fog_g, fog_b] = fog_colour;
            for k in 0..n {
                // All ones where the pixel sees a triangle: a select by bit masks, which the
                // compiler turns into vector ands where an `if` would stay a branch.
                let seen = 0u32.wrapping_sub(u32::from(ids[k] != NONE));
                // The ray meets the triangle at distance `z·|ray| = 1 / (iz / |ray|)`, with
                // `z = 1 / iz` its depth and `|ray|` its length at unit depth.
                let inv_distance = inv[k] * inv_rays[k];
                let cos = (offset[k] * inv_distance).min(1.0);
                let shade = base + gain * cos;
                let shade = f32::from_bits((shade.to_bits() & seen) | (1.0f32.to_bits() & !seen));
                // Nearer than `fog_start` gives a negative weight, clamped to none. Not `clamp`:
                // at `fog_start` of an empty fog range the product is NaN, which must count
                // as full fog, as `min` makes it.
                let distance = 1.0 / inv_distance;
                #[allow(clippy::manual_clamp)]
                let weight = ((distance - fog_start) * fog_scale).min(1.0).max(0.0);
                let weight = f32::from_bits(weight.to_bits() & seen);
                // `c·shade·(1 - fog) + fog_colour·fog`: the two weights sum to at most 1, so
                // every channel stays in [0, 255].
                let factor = shade * (1.0 - weight);
                let channel = |shift: u32, fog_channel: f32| -> u32 {
                    let v = ((colour[k] >> shift) & 0xff) as f32 * factor + fog_channel * weight;
                    u32::from(round_to_byte(v)) << shift
                };
                shaded[k] = channel(0, fog_r) | channel(8, fog_g) | channel(16, fog_b);
            }
            // Four bytes a pixel, the fourth overwritten by the next pixel's red: one store
            // instead of three; the last pixel has no next one.
            let (body, last) = shaded.split_at(n - 1);
            for (k, c) in body.iter().enumerate() {
                out_row[3 * k..3 * k + 4].copy_from_slice(&c.to_le_bytes());
            }
            out_row[3 * (n - 1)..].copy_from_slice(&last[0].to_le_bytes()[..3]);
        }
        SHADE.with(|s| *s.borrow_mut() = shade);
        frame.rgb = rgb;
    }
}

/// Transforms world corners to the camera frame (`cam`) and the screen (fixed point with
/// `round`, and `1/z`). Every slice is cut to the corners' count so that the loop has no
/// bounds checks and vectorises (when `round` does).
#[inline(always)]
fn transform_corners(
    view: &View,
    [xs, ys, zs]: [&[f32]; 3],
    [cx, cy, cz]: [&mut [f32]; 3],
    [sx, sy]: [&mut [i32]; 2],
    siz: &mut [f32],
    round: impl Fn(f32) -> i32,
) {
    let n = xs.len();
    let (ys, zs, cx, cy, cz) = (&ys[..n], &zs[..n], &mut cx[..n], &mut cy[..n], &mut cz[..n]);
    let (sx, sy, siz) = (&mut sx[..n], &mut sy[..n], &mut siz[..n]);
    for k in 0..n {
        let c = view.to_camera([xs[k], ys[k], zs[k]]);
        (cx[k], cy[k], cz[k]) = (c[0], c[1], c[2]);
        let (x, y, iz) = view.screen(c);
        (sx[k], sy[k], siz[k]) = (round(x), round(y), iz);
    }
}

/// Depth-tests a run of pixels whose `1/z` starts at `z` and grows by `dz` a pixel, writing
/// `id` where the run is nearer. Four pixels at a time without branches.
#[inline(always)]
fn depth_test_span(depths: &mut [f32], ids: &mut [u32], z: f32, dz: f32, id: u32) {
    let mut d4 = depths.chunks_exact_mut(4);
    let mut i4 = ids.chunks_exact_mut(4);
    let mut z4 = f32x4::splat(z) + f32x4::from([0.0, 1.0, 2.0, 3.0]) * f32x4::splat(dz);
    let dz4 = f32x4::splat(4.0 * dz);
    let all = u32x4::splat(u32::MAX);
    let id4 = u32x4::splat(id);
    for (d, i) in (&mut d4).zip(&mut i4) {
        depth_test_group(d, i, z4, all, id4);
        z4 += dz4;
    }
    for ((d, i), &z) in d4
        .into_remainder()
        .iter_mut()
        .zip(i4.into_remainder())
        .zip(z4.as_array())
    {
        if z > *d {
            *d = z;
            *i = id;
        }
    }
}

/// Depth-tests a group of four pixels: writes `z` and `id` in the lanes where `covered` is all
/// ones and `z` is nearer. Explicit vector compares and selects: the compiler's own
/// vectorisation of this kernel came and went with unrelated edits.
#[inline(always)]
fn depth_test_group(depths: &mut [f32], ids: &mut [u32], z: f32x4, covered: u32x4, id: u32x4) {
    let depths: &mut [f32; 4] = depths.try_into().expect("a group of four depths");
    let ids: &mut [u32; 4] = ids.try_into().expect("a group of four ids");
    let dv = f32x4::from(*depths);
    let iv = u32x4::from(*ids);
    let nearer: u32x4 = wide::bytemuck::cast(z.simd_gt(dv));
    let m = nearer & covered;
    let mf: f32x4 = wide::bytemuck::cast(m);
    *depths = mf.select(z, dv).to_array();
    *ids = m.select(id, iv).to_array();
}

/// A triangle whose bounding box (before it is cut to the screen) spans at most [`SMALL`]
/// pixels across and [`TALL`] down. Its corners then lie within `W = SMALL + 1` pixels of each
/// other across and `H = TALL + 1` down, and its edge values over the box, the up to 7 pixels
/// beside it that groups of 4 reach and one row below stay under `256²·(H + 1)·(2W + 9)`
/// < 2³¹ in magnitude, so they fit in `i32`. Its pixels are tested four at a time over the
/// on-screen part of the box: no per-row span, no division, and every row's loop runs the
/// same number of times, so its branches are predicted.
struct SmallTriangle {
    /// The three edge values at the box's first pixel, biased by the top-left rule so that
    /// covered means ≥ 0.
    edges: [i32; 3],
    /// Their steps one pixel right and one pixel down.
    step_x: [i32; 3],
    step_y: [i32; 3],
    /// `1/z` at the box's first pixel and its steps.
    z: f64,
    dz_dx: f32,
    dz_dy: f64,
}

impl SmallTriangle {
    /// Depth-tests the box `[x0, y0, x1, y1]` (inclusive) of a `width`-wide target.
    #[inline(always)]
    fn draw(&self, [x0, y0, x1, y1]: [usize; 4], id: u32, width: usize, target: &mut Target) {
        let g0 = x0 & !3;
        // Lane `l` of a group starting at column `g` is pixel `g + l`: the lanes' offsets from
        // the box's first column.
        let offsets = i32x4::from([0, 1, 2, 3]) - i32x4::splat((x0 - g0) as i32);
        let lane_edges = self.step_x.map(|s| offsets * i32x4::splat(s));
        let edge_steps = self.step_x.map(|s| i32x4::splat(4 * s));
        let lane_z = f32x4::from([0.0, 1.0, 2.0, 3.0]) * f32x4::splat(self.dz_dx);
        let dz4 = f32x4::splat(4.0 * self.dz_dx);
        let id4 = u32x4::splat(id);
        // Covered: no edge value negative, i.e. their or is not.
        let covered = |e: &[i32x4; 3]| -> u32x4 {
            wide::bytemuck::cast((e[0] | e[1] | e[2]).simd_gt(i32x4::splat(-1)))
        };
        // The groups that lie wholly in the row run from `g0` to `full` (exclusive); the last
        // one is cut short only when the width is not a multiple of 4.
        let full = (width & !3).min((x1 + 4) & !3);
        let mut row_edges = self.edges;
        let mut z_row = self.z - (x0 - g0) as f64 * self.dz_dx as f64;
        for y in y0..=y1 {
            let line = y * width..(y + 1) * width;
            let depths = &mut target.inv_depth[line.clone()];
            let ids = &mut target.ids[line];
            let mut e: [i32x4; 3] =
                std::array::from_fn(|k| i32x4::splat(row_edges[k]) + lane_edges[k]);
            let mut z4 = f32x4::splat(z_row as f32) + lane_z;
            for (d, i) in depths[g0..full]
                .chunks_exact_mut(4)
                .zip(ids[g0..full].chunks_exact_mut(4))
            {
                depth_test_group(d, i, z4, covered(&e), id4);
                for (lanes, step) in e.iter_mut().zip(&edge_steps) {
                    *lanes += *step;
                }
                z4 += dz4;
            }
            // The row's last group, cut short by a width that is not a multiple of 4.
            let (tail, z4) = (covered(&e), z4.as_array());
            for (l, x) in (full..=x1).enumerate() {
                if tail.as_array()[l] != 0 && z4[l] > depths[x] {
                    depths[x] = z4[l];
                    ids[x] = id;
                }
            }
            for (edge, &step) in row_edges.iter_mut().zip(&self.step_y) {
                *edge += step;
            }
            z_row += self.dz_dy;
        }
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
#[inline(always)]
fn rasterise(s: [ScreenVertex; 3], id: u32, view: &View, target: &mut Target) {
    let [v0, mut v1, mut v2] = s;
    let mut area = edge(v0, v1, v2.x, v2.y);
    // A triangle counter-clockwise as the camera sees it (facing the camera) is clockwise on
    // the screen, whose y grows downwards: its area is negative here.
    if area == 0 || (area > 0 && view.cull_back_faces) {
        return;
    }
    if area < 0 {
        std::mem::swap(&mut v1, &mut v2);
        area = -area;
    }
    // The pixels whose centres (at +½) lie in the bounding box.
    let first = |v: i64| (v - SUB / 2 + SUB - 1) >> SUBPIXEL_BITS;
    let last = |v: i64| (v - SUB / 2) >> SUBPIXEL_BITS;
    let box_x = [
        first(v0.x.min(v1.x).min(v2.x)),
        last(v0.x.max(v1.x).max(v2.x)),
    ];
    let box_y = [
        first(v0.y.min(v1.y).min(v2.y)),
        last(v0.y.max(v1.y).max(v2.y)),
    ];
    let min_x = box_x[0].max(0);
    let max_x = box_x[1].min(view.width as i64 - 1);
    let min_y = box_y[0].max(0);
    let max_y = box_y[1].min(view.height as i64 - 1);
    if min_x > max_x || min_y > max_y {
        return;
    }
    // Skip the triangle when every pixel under its box is nearer than its nearest corner.
    let tiles = [min_x, min_y, max_x, max_y].map(|v| (v as usize / TILE) as u16);
    if target.hidden(
        tiles,
        DEPTH_MARGIN * v0.iz.max(v1.iz).max(v2.iz),
        view.width,
    ) {
        return;
    }
    let drawn = &mut target.drawn;
    drawn[0] = drawn[0].min(min_x);
    drawn[1] = drawn[1].min(min_y);
    drawn[2] = drawn[2].max(max_x);
    drawn[3] = drawn[3].max(max_y);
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
    if box_x[1] - box_x[0] < SMALL && box_y[1] - box_y[0] < TALL {
        let small = SmallTriangle {
            edges: row.map(|v| v as i32),
            step_x: step_x.map(|v| v as i32),
            step_y: step_y.map(|v| v as i32),
            z: z_row,
            dz_dx,
            dz_dy,
        };
        small.draw(
            [
                min_x as usize,
                min_y as usize,
                max_x as usize,
                max_y as usize,
            ],
            id,
            view.width,
            target,
        );
        return;
    }
    // Per edge, the row's covered pixels are `i ≥ -⌊w/m⌋` (rising, `s = m > 0`) or
    // `i ≤ ⌊w/m⌋` (falling, `s = -m`), `w` the edge value at the row's first pixel. `⌊w/m⌋` is
    // walked down the rows with its remainder, so rows need no division.
    let mut quotient = [0i64; 3];
    let mut remainder = [0i64; 3];
    let mut step_q = [0i64; 3];
    let mut step_r = [0i64; 3];
    let mut modulus = [1i64; 3];
    for k in 0..3 {
        let m = step_x[k].abs();
        if m != 0 {
            modulus[k] = m;
            quotient[k] = row[k].div_euclid(m);
            remainder[k] = row[k].rem_euclid(m);
            step_q[k] = step_y[k].div_euclid(m);
            step_r[k] = step_y[k].rem_euclid(m);
        }
    }
    for y in min_y as usize..=max_y as usize {
        // The covered pixels of the row, exactly: where every edge value is ≥ 0.
        let mut lo = 0i64;
        let mut hi = span - 1;
        for k in 0..3 {
            let s = step_x[k];
            if s > 0 {
                lo = lo.max(-quotient[k]);
            } else if s < 0 {
                hi = hi.min(quotient[k]);
            } else if row[k] < 0 {
                hi = -1;
            }
            // The carry without a branch: it is as often taken as not.
            let r = remainder[k] + step_r[k];
            let carry = i64::from(r >= modulus[k]);
            remainder[k] = r - (modulus[k] & -carry);
            quotient[k] += step_q[k] + carry;
        }
        if lo <= hi {
            let z = (z_row + lo as f64 * dz_dx as f64) as f32;
            let base = y * view.width + (min_x + lo) as usize;
            let n = (hi - lo + 1) as usize;
            depth_test_span(
                &mut target.inv_depth[base..base + n],
                &mut target.ids[base..base + n],
                z,
                dz_dx,
                id,
            );
        }
        row[0] += step_y[0];
        row[1] += step_y[1];
        row[2] += step_y[2];
        z_row += dz_dy;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cleared target for a `side`² view.
    fn target(side: u32) -> (View, Target) {
        let view = View::new(&Camera {
            width: side,
            height: side,
            ..Camera::default()
        });
        let mut target = Target::default();
        target.clear(&view);
        (view, target)
    }

    #[test]
    fn tiles_hide_only_what_is_behind_every_pixel_under_them() {
        let (view, mut t) = target(20);
        let w = view.width;
        // Nothing drawn: the far plane hides nothing nearer than it.
        assert!(!t.hidden([0, 0, 2, 2], 1.0 / 10.0, w));
        // Every pixel at 2 m, and one pixel of the last, partial tile at 5 m.
        t.inv_depth.fill(0.5);
        t.inv_depth[19 * w + 19] = 0.2;
        t.drawn = [0, 0, 19, 19];
        t.mark_drawn();
        assert!(t.hidden([0, 0, 1, 1], 1.0 / 3.0, w), "3 m is behind 2 m");
        assert!(!t.hidden([0, 0, 1, 1], 1.0 / 1.5, w), "1.5 m is in front");
        assert!(
            !t.hidden([2, 2, 2, 2], 1.0 / 3.0, w),
            "the 5 m pixel shows 3 m"
        );
        assert!(t.hidden([2, 2, 2, 2], 1.0 / 6.0, w));
        // A change is seen once the tiles under it are marked.
        t.inv_depth[0] = 0.1;
        assert!(t.hidden([0, 0, 0, 0], 1.0 / 3.0, w), "not marked yet");
        t.drawn = [0, 0, 0, 0];
        t.mark_drawn();
        assert!(!t.hidden([0, 0, 0, 0], 1.0 / 3.0, w));
        assert!(
            t.hidden([1, 0, 1, 0], 1.0 / 3.0, w),
            "only the touched tile changed"
        );
    }
}
