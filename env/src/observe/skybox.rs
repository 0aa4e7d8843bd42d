//! Matterport3D skyboxes: each viewpoint's six cube-map faces, read as MatterSim reads them,
//! sampled into the eight views of a panorama, and written (for the procedural houses) as the
//! Matterport3D download lays them out.
//!
//! Design. The layout and the geometry are MatterSim's (github.com/peteanderson80/
//! Matterport3DSimulator), read in its source:
//! - Files: the download has `v1/scans/<scan>/matterport_skybox_images/<pano>_skybox<k>_sami.jpg`,
//!   k = 0–5, 1024² each; `scripts/downsize_skybox.py` (`downsizeWithMerge`) resizes each face
//!   to 512² (`cv2.INTER_AREA`) and concatenates faces 0–5 left to right into
//!   `<pano>_skybox_small.jpg` in the same folder, the only file the simulator reads. Both are
//!   read here, under `<data>/mp3d/v1/scans/…`; the strip wins when both are there.
//! - Faces: `src/lib/NavGraph.cpp` (`Location::loadCubemapImages`, `loadCubemapTextures`)
//!   uploads strip face 2 to `GL_TEXTURE_CUBE_MAP_POSITIVE_X`, 4 to −X, 0 to +Y, 5 to −Y, 1 to
//!   +Z and 3 to −Z ([`FILE_FACE_OF_TARGET`]), image row 0 first (texture `t = 0`), linear
//!   filtering, clamped at face edges. The web viewer's `cube_urls` (`web/app/*.html`) lists the
//!   same order.
//! - Orientation: `src/lib/MatterSim.cpp` (`Simulator::renderScene`, with the shaders
//!   `src/lib/vertex.sh` and `fragment.sh`) draws a cube whose corners `v` are the texture
//!   lookup directions, placed by `Model = R · scale` (R the rotation of the viewpoint's
//!   camera-to-world `pose`), seen through `View = Rx(−π/2 + elevation) · Rz(π + heading)`,
//!   and reads the frame back with `glReadPixels`, bottom row first, into the image's top row.
//!   Worked through, the pixel that a camera with our conventions (DESIGN.md: heading 0 = +y,
//!   clockwise; row 0 at the top) sees along world direction `d` shows the texel GL looks up
//!   at `v = −Rᵀ d` ([`CubeFrame`]): the heading's π, the read-back's row flip and GL's
//!   left-handed cube-map table cancel into one point reflection. So with Matterport's poses
//!   (camera y down) face 0 is the ceiling, 5 the floor, 3 the camera's front, 1 its back, 4
//!   its right and 2 its left, each a plain (unmirrored) picture. `Rz(π)` and the row flip
//!   alone would not give a right-handed picture: the tests check that a rotated or swapped
//!   face fails to match views rendered from the mesh.
//!
//! Sampling is bilinear and continuous across face edges: each face is stored with a one-texel
//! border taken from its neighbours (each border texel's direction looked up in the face it
//! falls on), so a lookup never clamps as GL does and no seam shows. A viewpoint's eight level
//! views at headings 0°, 45°, … (the rasteriser's pixel model: 90° field of view, pixel centres
//! at half pixels) are sampled once and cached in the observer's one panorama cache
//! ([`super::panorama::PanoramaCache::cached`], within the same memory bound as the mesh's rings); other headings turn the ring
//! as the mesh's rings are turned ([`super::panorama::turn_ring_channels`]). Skyboxes are read
//! only when a viewpoint is first observed.

use std::f64::consts::FRAC_PI_4;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use spatialnav_scenes::NavGraph;

use crate::error::{EnvError, Result};
use crate::render::raster::{Camera, Frame, Rasteriser};

use super::compass::{picture_options, VIEW_COUNT};

/// The faces of a cube map.
pub const FACE_COUNT: usize = 6;

/// For each GL cube-map target (+X, −X, +Y, −Y, +Z, −Z), the skybox face (`k` of
/// `_skybox<k>_sami.jpg`, the `k`-th square of the strip) MatterSim uploads there.
pub const FILE_FACE_OF_TARGET: [usize; FACE_COUNT] = [2, 4, 0, 5, 1, 3];

/// The side of the faces Matterport3D distributes.
pub const DOWNLOAD_SIDE: u32 = 1024;

/// The side of the faces in MatterSim's `_skybox_small.jpg` strip.
pub const STRIP_SIDE: u32 = 512;

/// The face side `spatialnav generate --skyboxes` writes: the strip's 512, which the views
/// sample at 2 texels a pixel (the default 768² compass's views are 256² over 90°; 1.5 for a
/// 1024² compass's 342²). Against views rendered from the mesh, 342² views give 35.5–52 dB
/// (`env/tests/skybox.rs`; 1024² faces: 36.5–53 dB, for four times the rendering, encoding and
/// disk; 342² faces: from 33.5 dB, 256²: from 32.7 dB).
pub const GENERATED_SKYBOX_SIDE: u32 = STRIP_SIDE;

/// A scan's skybox folder in a data directory:
/// `<data>/mp3d/v1/scans/<scan>/matterport_skybox_images/`.
pub fn scan_folder(data_dir: &Path, scan: &str) -> PathBuf {
    data_dir
        .join("mp3d/v1/scans")
        .join(scan)
        .join("matterport_skybox_images")
}

/// The relative form of [`scan_folder`], as messages name it.
pub fn scan_folder_name(scan: &str) -> String {
    format!("mp3d/v1/scans/{scan}/matterport_skybox_images/")
}

/// Face `k` of viewpoint `pano` as downloaded: `<folder>/<pano>_skybox<k>_sami.jpg`.
pub fn face_file(folder: &Path, pano: &str, k: usize) -> PathBuf {
    folder.join(format!("{pano}_skybox{k}_sami.jpg"))
}

/// The strip of viewpoint `pano` that `downsize_skybox.py` writes:
/// `<folder>/<pano>_skybox_small.jpg`.
pub fn strip_file(folder: &Path, pano: &str) -> PathBuf {
    folder.join(format!("{pano}_skybox_small.jpg"))
}

/// How world directions and a viewpoint's cube-map lookup directions relate (see the module
/// documentation): `v = −Rᵀ d`, `R` the rotation of the viewpoint's camera-to-world pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubeFrame {
    /// `R`, row-major.
    rotation: [f64; 9],
}

impl CubeFrame {
    /// The frame of a pose rotation (row-major, as [`NavGraph::camera_rotation`] gives it).
    pub fn new(rotation: [f64; 9]) -> Self {
        Self { rotation }
    }

    /// The lookup direction of world direction `d`.
    pub fn to_cube(&self, d: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| -(r[i] * d[0] + r[3 + i] * d[1] + r[6 + i] * d[2]))
    }

    /// The world direction of lookup direction `v`.
    pub fn to_world(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| -(r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2]))
    }
}

/// The camera rotation (row-major camera-to-world) a generated viewpoint's skybox is written
/// with: Matterport3D's camera axes (x right, y down, z forward), level, facing `heading`
/// (0 = +y, clockwise), so face 0 is the ceiling as in the real scans.
pub fn level_camera_rotation(heading: f64) -> [f64; 9] {
    let (s, c) = heading.sin_cos();
    // Columns: camera x = (cos, −sin, 0), y = (0, 0, −1), z = (sin, cos, 0).
    [c, 0.0, s, -s, 0.0, c, 0.0, -1.0, 0.0]
}

/// The GL cube-map target (0–5: +X, −X, +Y, −Y, +Z, −Z) a lookup direction falls on, and its
/// texture coordinates `(s, t)` in `[0, 1]` (`s` along the image's columns, `t` down its rows),
/// by the OpenGL specification's table of cube-map face selection.
pub fn cube_lookup(v: [f64; 3]) -> (usize, f64, f64) {
    let [x, y, z] = v;
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    let (target, sc, tc, ma) = if ax >= ay && ax >= az {
        if x >= 0.0 {
            (0, -z, -y, ax)
        } else {
            (1, z, -y, ax)
        }
    } else if ay >= az {
        if y >= 0.0 {
            (2, x, z, ay)
        } else {
            (3, x, -z, ay)
        }
    } else if z >= 0.0 {
        (4, x, -y, az)
    } else {
        (5, -x, -y, az)
    };
    let ma = if ma > 0.0 { ma } else { 1.0 };
    (target, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0)
}

/// The lookup direction (not unit) of texture coordinates `(s, t)` on `target`: the inverse of
/// [`cube_lookup`]; coordinates outside `[0, 1]` run on past the face's edge.
pub fn cube_direction(target: usize, s: f64, t: f64) -> [f64; 3] {
    let (sc, tc) = (2.0 * s - 1.0, 2.0 * t - 1.0);
    match target {
        0 => [1.0, -tc, -sc],
        1 => [-1.0, -tc, sc],
        2 => [sc, 1.0, tc],
        3 => [sc, -1.0, -tc],
        4 => [sc, -tc, 1.0],
        _ => [-sc, -tc, -1.0],
    }
}

/// A viewpoint's six faces, decoded, by GL target, each with a one-texel border from its
/// neighbours (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct CubeMap {
    side: usize,
    /// Per target, `(side + 2)²` RGB texels, row-major, border included.
    texels: Vec<Vec<u8>>,
}

impl CubeMap {
    /// The cube map of six `side`×`side` RGB faces in MatterSim's file order (face `k` is
    /// `_skybox<k>_sami.jpg`); `None` unless there are six faces of `side² · 3` bytes.
    pub fn from_file_faces(side: usize, faces: &[Vec<u8>]) -> Option<Self> {
        if side == 0
            || faces.len() != FACE_COUNT
            || faces.iter().any(|f| f.len() != side * side * 3)
        {
            return None;
        }
        let by_target: Vec<&[u8]> = FILE_FACE_OF_TARGET.iter().map(|&k| &faces[k][..]).collect();
        let padded = side + 2;
        let texels = (0..FACE_COUNT)
            .map(|target| {
                let mut out = vec![0u8; padded * padded * 3];
                for pj in 0..padded {
                    for pi in 0..padded {
                        let (i, j) = (pi as i64 - 1, pj as i64 - 1);
                        let inside = (0..side as i64).contains(&i) && (0..side as i64).contains(&j);
                        let (face, x, y) = if inside {
                            (target, i as usize, j as usize)
                        } else {
                            // The border texel's centre, looked up in the face it falls on.
                            let s = (i as f64 + 0.5) / side as f64;
                            let t = (j as f64 + 0.5) / side as f64;
                            let (f, s, t) = cube_lookup(cube_direction(target, s, t));
                            let texel = |c: f64| ((c * side as f64) as usize).min(side - 1);
                            (f, texel(s), texel(t))
                        };
                        let src = (y * side + x) * 3;
                        let dst = (pj * padded + pi) * 3;
                        out[dst..dst + 3].copy_from_slice(&by_target[face][src..src + 3]);
                    }
                }
                out
            })
            .collect();
        Some(Self { side, texels })
    }

    /// The side of a face in texels.
    pub fn side(&self) -> usize {
        self.side
    }

    /// The colour seen along lookup direction `v`, filtered bilinearly.
    pub fn sample(&self, v: [f64; 3]) -> [f32; 3] {
        let (target, s, t) = cube_lookup(v);
        let padded = self.side + 2;
        // Texel `p` of the padded face has its centre at `p`: `s · side − ½ + 1`.
        let at = |c: f64| {
            let p = (c * self.side as f64 + 0.5).clamp(0.0, self.side as f64 + 1.0);
            let p0 = (p.floor() as usize).min(self.side);
            (p0, (p - p0 as f64) as f32)
        };
        let ((x0, fx), (y0, fy)) = (at(s), at(t));
        let texels = &self.texels[target];
        let texel = |x: usize, y: usize, c: usize| f32::from(texels[(y * padded + x) * 3 + c]);
        std::array::from_fn(|c| {
            let top = texel(x0, y0, c) * (1.0 - fx) + texel(x0 + 1, y0, c) * fx;
            let bottom = texel(x0, y0 + 1, c) * (1.0 - fx) + texel(x0 + 1, y0 + 1, c) * fx;
            top * (1.0 - fy) + bottom * fy
        })
    }

    /// The bytes the faces take.
    pub fn bytes(&self) -> usize {
        self.texels.iter().map(Vec::len).sum()
    }
}

/// The record an error about viewpoint `pano`'s face `k` names.
fn face_record(pano: &str, k: Option<usize>) -> String {
    match k {
        Some(k) => format!("viewpoint {pano}, skybox face {k}"),
        None => format!("viewpoint {pano}, skybox strip (faces 0-5 left to right)"),
    }
}

/// Decodes a JPEG file to RGB: `(width, height, bytes)`, or an error naming the file.
fn decode_jpeg(path: &Path, record: &str) -> Result<(u32, u32, Vec<u8>)> {
    let bytes = std::fs::read(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    // The decoder fills a truncated file's missing rows with grey instead of failing: a whole
    // file ends with the end-of-image marker (possibly followed by a little padding).
    let tail = &bytes[bytes.len().saturating_sub(64)..];
    if bytes.starts_with(&[0xff, 0xd8]) && !tail.windows(2).any(|w| w == [0xff, 0xd9]) {
        return Err(EnvError::Format {
            path: path.to_path_buf(),
            record: record.to_string(),
            message: format!(
                "not a readable JPEG: truncated ({} bytes, no end-of-image marker)",
                bytes.len()
            ),
        });
    }
    let picture = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
        .map_err(|e| EnvError::Format {
            path: path.to_path_buf(),
            record: record.to_string(),
            message: format!("not a readable JPEG: {e}"),
        })?
        .to_rgb8();
    Ok((picture.width(), picture.height(), picture.into_raw()))
}

/// Reads viewpoint `pano`'s skybox from `folder`: the strip `<pano>_skybox_small.jpg` when it is
/// there, else the six faces `<pano>_skybox<k>_sami.jpg`. A missing face, a file that is not a
/// JPEG, or faces that are not squares of one size are errors naming the file.
pub fn read_cube_map(folder: &Path, pano: &str) -> Result<CubeMap> {
    let strip = strip_file(folder, pano);
    if strip.is_file() {
        let record = face_record(pano, None);
        let (w, h, rgb) = decode_jpeg(&strip, &record)?;
        if w != 6 * h || h == 0 {
            return Err(EnvError::Format {
                path: strip,
                record,
                message: format!(
                    "{w}×{h} pixels: expected six square faces side by side (width = 6 × height)"
                ),
            });
        }
        let side = h as usize;
        let faces: Vec<Vec<u8>> = (0..FACE_COUNT)
            .map(|k| {
                (0..side)
                    .flat_map(|row| {
                        let start = (row * w as usize + k * side) * 3;
                        rgb[start..start + side * 3].iter().copied()
                    })
                    .collect()
            })
            .collect();
        return Ok(CubeMap::from_file_faces(side, &faces).expect("six faces of side² texels"));
    }
    let mut faces = Vec::with_capacity(FACE_COUNT);
    let mut side = None;
    for k in 0..FACE_COUNT {
        let path = face_file(folder, pano, k);
        let record = face_record(pano, Some(k));
        if !path.is_file() {
            return Err(EnvError::Format {
                path,
                record,
                message: format!(
                    "missing: a skybox is the six faces {pano}_skybox0_sami.jpg … {pano}_skybox5_sami.jpg or the strip {}",
                    strip.display()
                ),
            });
        }
        let (w, h, rgb) = decode_jpeg(&path, &record)?;
        let expected = side.unwrap_or(w);
        if w != h || w != expected || w == 0 {
            return Err(EnvError::Format {
                path,
                record,
                message: format!(
                    "{w}×{h} pixels: expected a square face of {expected}×{expected} like face 0"
                ),
            });
        }
        side = Some(w);
        faces.push(rgb);
    }
    let side = side.expect("six faces were read") as usize;
    Ok(CubeMap::from_file_faces(side, &faces).expect("six faces of side² texels"))
}

/// The eight level views of a viewpoint at headings 0°, 45°, … (`side`×`side`, 90° field of
/// view, the rasteriser's pixel model), colour only, sampled from its cube map.
pub fn ring_from_cube(cube: &CubeMap, frame: &CubeFrame, side: u32) -> Vec<Frame> {
    let n = side as usize;
    // 90° field of view: the focal length is half the side.
    let focal = n as f64 / 2.0;
    (0..VIEW_COUNT)
        .into_par_iter()
        .map(|k| {
            let [right, up, forward] = Camera::new([0.0; 3], k as f64 * FRAC_PI_4, 0.0).axes();
            let mut rgb = vec![0u8; n * n * 3];
            for (y, row) in rgb.chunks_exact_mut(n * 3).enumerate() {
                let b = (n as f64 / 2.0 - y as f64 - 0.5) / focal;
                for (x, px) in row.chunks_exact_mut(3).enumerate() {
                    let a = (x as f64 + 0.5 - n as f64 / 2.0) / focal;
                    let d = std::array::from_fn(|i| right[i] * a + up[i] * b + forward[i]);
                    let c = cube.sample(frame.to_cube(d));
                    for (dst, v) in px.iter_mut().zip(c) {
                        *dst = (v + 0.5).clamp(0.0, 255.0) as u8;
                    }
                }
            }
            Frame {
                width: side,
                height: side,
                rgb,
                depth: None,
                semantic: None,
                instance: None,
            }
        })
        .collect()
}

/// A scan's skyboxes: their folder and each viewpoint's id and camera rotation.
#[derive(Debug, Clone)]
pub struct ScanSkyboxes {
    scan: String,
    folder: PathBuf,
    viewpoints: Vec<(String, [f64; 9])>,
}

impl ScanSkyboxes {
    /// The skyboxes of `graph`'s scan in `data_dir`, when its skybox folder is there (the files
    /// themselves are read when a viewpoint is observed).
    pub fn find(data_dir: &Path, graph: &NavGraph) -> Option<Self> {
        let folder = scan_folder(data_dir, graph.scan());
        folder.is_dir().then(|| Self {
            scan: graph.scan().to_string(),
            viewpoints: (0..graph.len())
                .map(|i| (graph.viewpoint(i).id.clone(), graph.camera_rotation(i)))
                .collect(),
            folder,
        })
    }

    /// The skybox folder.
    pub fn folder(&self) -> &Path {
        &self.folder
    }

    /// Viewpoint `index`'s eight views (see [`ring_from_cube`]), read from its files.
    pub fn ring(&self, index: usize, side: u32) -> Result<Vec<Frame>> {
        let (id, rotation) = self.viewpoints.get(index).ok_or_else(|| {
            EnvError::Config(format!(
                "scan {}: no viewpoint {index} (the graph has {})",
                self.scan,
                self.viewpoints.len()
            ))
        })?;
        let cube = read_cube_map(&self.folder, id)?;
        Ok(ring_from_cube(&cube, &CubeFrame::new(*rotation), side))
    }
}

/// The bytes of a ring of `side`-pixel colour views.
pub fn ring_bytes(side: u32) -> usize {
    VIEW_COUNT * (side as usize).pow(2) * 3
}

/// The camera that renders the face on GL `target` of a cube map in `frame` from `position`,
/// `side`×`side` pixels; an error when the face would need a camera roll (a pose that is not
/// level), which the rasteriser's camera cannot take.
fn face_camera(frame: &CubeFrame, target: usize, position: [f64; 3], side: u32) -> Result<Camera> {
    let unit = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / n)
    };
    let centre = cube_direction(target, 0.5, 0.5);
    let forward = unit(frame.to_world(centre));
    let along = |s: f64, t: f64| {
        let d = cube_direction(target, s, t);
        unit(frame.to_world(std::array::from_fn(|i| d[i] - centre[i])))
    };
    let right = along(1.0, 0.5);
    let down = along(0.5, 1.0);
    let heading = (-right[1]).atan2(right[0]);
    let elevation = forward[2].clamp(-1.0, 1.0).asin();
    let camera = Camera {
        position,
        heading,
        elevation,
        width: side,
        height: side,
        ..Camera::default()
    };
    let [r, u, f] = camera.axes();
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-6);
    if !(close(r, right) && close(u, down.map(|c| -c)) && close(f, forward)) {
        return Err(EnvError::Config(format!(
            "skybox face on cube target {target}: the pose is not level (camera axes {right:?}, {down:?}, {forward:?}), which the rasteriser cannot render"
        )));
    }
    Ok(camera)
}

/// The six faces of a skybox rendered from `rasteriser` at `position` (a viewpoint's camera),
/// in MatterSim's file order, `side`×`side` each, for a viewpoint whose pose has `rotation`
/// (row-major camera-to-world; level, as [`level_camera_rotation`] gives).
pub fn render_faces(
    rasteriser: &Rasteriser,
    position: [f64; 3],
    rotation: [f64; 9],
    side: u32,
) -> Result<Vec<Frame>> {
    let frame = CubeFrame::new(rotation);
    (0..FACE_COUNT)
        .map(|k| {
            let target = FILE_FACE_OF_TARGET
                .iter()
                .position(|&f| f == k)
                .expect("every face has a target");
            rasteriser.render(
                &face_camera(&frame, target, position, side)?,
                &picture_options(),
            )
        })
        .collect()
}

/// The JPEG quality of written faces: high enough that the compression costs less than the
/// resampling (above 40 dB on the procedural houses).
pub const JPEG_QUALITY: u8 = 95;

/// Writes faces in file order as `<folder>/<pano>_skybox<k>_sami.jpg` (JPEG, [`JPEG_QUALITY`]);
/// returns the paths.
pub fn write_faces(folder: &Path, pano: &str, faces: &[Frame]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(folder).map_err(|source| EnvError::Io {
        path: folder.to_path_buf(),
        source,
    })?;
    faces
        .iter()
        .enumerate()
        .map(|(k, face)| {
            let path = face_file(folder, pano, k);
            let mut bytes = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY)
                .encode(
                    &face.rgb,
                    face.width,
                    face.height,
                    image::ExtendedColorType::Rgb8,
                )
                .map_err(|e| EnvError::Format {
                    path: path.clone(),
                    record: face_record(pano, Some(k)),
                    message: format!("cannot encode JPEG: {e}"),
                })?;
            std::fs::write(&path, bytes).map_err(|source| EnvError::Io {
                path: path.clone(),
                source,
            })?;
            Ok(path)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MatterSim's `renderScene` written out literally: the direction, in its world frame
    /// (`Model · v = R · v` for the lookup direction `v`), of the ray through pixel `(x, y)` of
    /// its saved `n`×`n` image (row 0 at the top) at `heading` and `elevation`, 90° fields of
    /// view.
    fn mattersim_model_direction(heading: f64, elevation: f64, x: f64, y: f64, n: f64) -> [f64; 3] {
        // glReadPixels puts the framebuffer's bottom row into the image's row 0.
        let ndc_x = -1.0 + 2.0 * x / n;
        let ndc_y = -1.0 + 2.0 * y / n;
        // Eye ray of a camera looking down −z (tan 45° = 1).
        let eye = [ndc_x, ndc_y, -1.0];
        // View = Rx(−π/2 + elevation) · Rz(π + heading); the ray in the model's frame is
        // View⁻¹ · eye = Rz(−π − heading) · Rx(π/2 − elevation) · eye.
        let rx = |a: f64, p: [f64; 3]| {
            let (s, c) = a.sin_cos();
            [p[0], c * p[1] - s * p[2], s * p[1] + c * p[2]]
        };
        let rz = |a: f64, p: [f64; 3]| {
            let (s, c) = a.sin_cos();
            [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]]
        };
        rz(
            -std::f64::consts::PI - heading,
            rx(std::f64::consts::FRAC_PI_2 - elevation, eye),
        )
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < 1e-9)
    }

    fn unit(v: [f64; 3]) -> [f64; 3] {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / n)
    }

    #[test]
    fn the_lookup_is_mattersims_pipeline() {
        // A real pose of scan 2azQ1b91cZZ (camera y down, tilted a little).
        let pose = [
            -0.999, -0.02, -0.032, 0.032, -0.016, -0.999, 0.019, -1.0, 0.017,
        ];
        let frame = CubeFrame::new(pose);
        let n = 64.0;
        for (heading, elevation) in [(0.0, 0.0), (0.7, 0.3), (-2.0, -0.5), (3.1, 0.0)] {
            let camera = Camera::new([0.0; 3], heading, elevation);
            let [right, up, forward] = camera.axes();
            for (x, y) in [(0.5, 0.5), (10.5, 50.5), (63.5, 20.5), (32.0, 32.0)] {
                // Our pixel (x, y), row 0 at the top, sees world direction d.
                let a = (x - n / 2.0) / (n / 2.0);
                let b = (n / 2.0 - y) / (n / 2.0);
                let d = unit(std::array::from_fn(|i| {
                    right[i] * a + up[i] * b + forward[i]
                }));
                // MatterSim's ray through its saved pixel (x, y), in the cube's frame: R · v.
                let m = unit(mattersim_model_direction(heading, elevation, x, y, n));
                let v_mattersim: [f64; 3] = {
                    let r = &pose;
                    std::array::from_fn(|i| r[i] * m[0] + r[3 + i] * m[1] + r[6 + i] * m[2])
                };
                let ours = unit(frame.to_cube(d));
                assert!(
                    close(ours, unit(v_mattersim)),
                    "heading {heading} elevation {elevation} pixel ({x}, {y}): {ours:?} vs {v_mattersim:?}"
                );
            }
        }
    }

    #[test]
    fn matterport_poses_put_the_ceiling_on_face_0() {
        for heading in [0.0, 1.0, -2.5] {
            let frame = CubeFrame::new(level_camera_rotation(heading));
            let face_of = |d: [f64; 3]| FILE_FACE_OF_TARGET[cube_lookup(frame.to_cube(d)).0];
            assert_eq!(face_of([0.0, 0.0, 1.0]), 0, "up");
            assert_eq!(face_of([0.0, 0.0, -1.0]), 5, "down");
            let (s, c) = f64::sin_cos(heading);
            assert_eq!(face_of([s, c, 0.0]), 3, "the camera's front");
            assert_eq!(face_of([-s, -c, 0.0]), 1, "its back");
            assert_eq!(face_of([c, -s, 0.0]), 4, "its right");
            assert_eq!(face_of([-c, s, 0.0]), 2, "its left");
        }
    }

    #[test]
    fn lookup_and_direction_are_inverse() {
        for target in 0..FACE_COUNT {
            for (s, t) in [(0.5, 0.5), (0.1, 0.8), (0.99, 0.01)] {
                let (back, s2, t2) = cube_lookup(cube_direction(target, s, t));
                assert_eq!(back, target);
                assert!((s - s2).abs() < 1e-12 && (t - t2).abs() < 1e-12);
            }
        }
        let frame = CubeFrame::new(level_camera_rotation(0.4));
        let d = [0.3, -0.2, 0.9];
        assert!(close(frame.to_world(frame.to_cube(d)), d));
    }

    /// Faces whose texel colour is a smooth function of its direction: sampling anywhere, also
    /// across an edge, must give about that function.
    fn smooth_cube(side: usize) -> CubeMap {
        let colour = |v: [f64; 3]| {
            let u = unit(v);
            u.map(|c| ((c + 1.0) * 127.5) as u8)
        };
        let faces: Vec<Vec<u8>> = (0..FACE_COUNT)
            .map(|k| {
                let target = FILE_FACE_OF_TARGET.iter().position(|&f| f == k).unwrap();
                (0..side * side)
                    .flat_map(|p| {
                        let (x, y) = (p % side, p / side);
                        let s = (x as f64 + 0.5) / side as f64;
                        let t = (y as f64 + 0.5) / side as f64;
                        colour(cube_direction(target, s, t))
                    })
                    .collect()
            })
            .collect();
        CubeMap::from_file_faces(side, &faces).unwrap()
    }

    #[test]
    fn bilinear_sampling_is_continuous_across_face_edges() {
        let cube = smooth_cube(32);
        let expect = |v: [f64; 3]| unit(v).map(|c| ((c + 1.0) * 127.5) as f32);
        // Points on and next to edges and corners, and in the middle of faces.
        for v in [
            [1.0, 0.3, 1.0],
            [1.0, 1.0, 1.0],
            [-1.0, 0.999, 0.2],
            [0.5, -1.0, -1.001],
            [0.0, 0.0, 1.0],
            [0.7, 1.0, 0.2],
        ] {
            let got = cube.sample(v);
            let want = expect(v);
            for c in 0..3 {
                // A texel spans about 3.5 grey levels here; a clamped edge would be off by
                // half a texel's change at most too, but a wrong neighbour by far more.
                assert!((got[c] - want[c]).abs() < 4.0, "{v:?}: {got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn a_face_of_the_wrong_size_is_refused() {
        let face = vec![0u8; 4 * 4 * 3];
        assert!(CubeMap::from_file_faces(4, &vec![face.clone(); 5]).is_none());
        let mut faces = vec![face; 6];
        faces[3].pop();
        assert!(CubeMap::from_file_faces(4, &faces).is_none());
    }

    #[test]
    fn missing_and_malformed_faces_name_the_file() {
        let dir = std::env::temp_dir().join(format!("skybox-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = read_cube_map(&dir, "pano").unwrap_err().to_string();
        assert!(
            err.contains("pano_skybox0_sami.jpg") && err.contains("missing"),
            "{err}"
        );
        std::fs::write(face_file(&dir, "pano", 0), b"not a jpeg").unwrap();
        let err = read_cube_map(&dir, "pano").unwrap_err().to_string();
        assert!(
            err.contains("pano_skybox0_sami.jpg") && err.contains("not a readable JPEG"),
            "{err}"
        );
        // Six whole faces read; the first third of one is refused, not decoded grey.
        let face = Frame {
            width: 16,
            height: 16,
            rgb: (0..16 * 16 * 3).map(|i| (i % 251) as u8).collect(),
            ..Frame::default()
        };
        write_faces(&dir, "pano", &vec![face; FACE_COUNT]).unwrap();
        assert_eq!(read_cube_map(&dir, "pano").unwrap().side(), 16);
        let path = face_file(&dir, "pano", 4);
        let whole = std::fs::read(&path).unwrap();
        std::fs::write(&path, &whole[..whole.len() / 3]).unwrap();
        let err = read_cube_map(&dir, "pano").unwrap_err().to_string();
        assert!(
            err.contains("pano_skybox4_sami.jpg") && err.contains("truncated"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
