//! glTF binary (`.glb`) files: labelled meshes, y-up on disk and z-up in memory.
//!
//! glTF (and so habitat) is y-up; our world frame is z-up. The conversion happens here and
//! nowhere else: a world point `(x, y, z)` is written as `(x, z, −y)` and a glTF point
//! `(x, y, z)` is read as `(x, −z, y)` ([`world_to_gltf`], [`gltf_to_world`]). Both are
//! quarter turns about x, one undoing the other, so triangle winding and handedness are kept.
//!
//! What we write is one mesh with one non-indexed triangle primitive: every triangle has its
//! own three vertices, so that the per-triangle labels of [`TriMesh`] become per-vertex
//! attributes: `POSITION`, flat `NORMAL`, `COLOR_0` (normalised `UNSIGNED_BYTE` RGBA, the
//! triangle's colour with alpha 255), and the application-specific [`CATEGORY_ATTRIBUTE`]
//! (the mpcat40 index) and [`INSTANCE_ATTRIBUTE`], both `FLOAT` scalars because custom
//! attributes must be a type every viewer accepts; a `FLOAT` holds every integer up to
//! 2<sup>24</sup> = 16 777 216 exactly, so larger instance ids are refused rather than
//! rounded. Colours are stored as the sRGB bytes we hold, without a conversion to linear.
//!
//! What we read is any glTF 2.0 asset with triangles, binary (`.glb`) or JSON (`.gltf`, with
//! its buffers as data URIs or, when read from a file, files beside it): the default scene
//! (else every scene, else every root node), node transforms applied, every `TRIANGLES`,
//! `TRIANGLE_STRIP` and `TRIANGLE_FAN` primitive. Colours come from `COLOR_0` times the
//! material's base colour factor, else from the material's factor, else grey; labels from
//! the custom attributes, else [`Category::UNLABELED`] and instance 0. Textures are ignored.
//!
//! No input makes a reader panic: the GLB container is checked here before the `gltf` crate
//! sees it, and every accessor is read with its bounds checked.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use gltf::json;
use gltf::mesh::{Mode, Semantic};
use serde_json::json;

use crate::category::Category;
use crate::error::{Result, SceneError};
use crate::mesh::TriMesh;

/// The custom vertex attribute that holds the mpcat40 index of the vertex's triangle.
pub const CATEGORY_ATTRIBUTE: &str = "_CATEGORY";

/// The custom vertex attribute that holds the instance id of the vertex's triangle.
pub const INSTANCE_ATTRIBUTE: &str = "_INSTANCE";

/// The largest instance id a `FLOAT` attribute stores exactly (2<sup>24</sup>).
pub const MAX_EXACT_INSTANCE: u32 = 1 << 24;

/// The colour of triangles whose file gives none.
const GREY: [u8; 3] = [128, 128, 128];

/// The path used in errors of [`glb_bytes`], which has no file.
const IN_MEMORY: &str = "<in memory>";

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: &[u8; 4] = b"JSON";
const CHUNK_BIN: &[u8; 4] = b"BIN\0";
/// `ARRAY_BUFFER`: the buffer view holds vertex attributes.
const TARGET_ARRAY_BUFFER: u32 = 34962;
const FLOAT: u32 = 5126;
const UNSIGNED_BYTE: u32 = 5121;

/// A world point (z up) in glTF's frame (y up).
pub fn world_to_gltf(p: [f32; 3]) -> [f32; 3] {
    [p[0], p[2], -p[1]]
}

/// A glTF point (y up) in the world frame (z up).
pub fn gltf_to_world(p: [f32; 3]) -> [f32; 3] {
    [p[0], -p[2], p[1]]
}

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

/// Writes a labelled mesh as a `.glb` file (see the module documentation for the layout).
///
/// Fails on an empty mesh, a mesh that does not pass [`TriMesh::validate`], or an instance id
/// above [`MAX_EXACT_INSTANCE`].
pub fn write_glb(path: &Path, mesh: &TriMesh) -> Result<()> {
    let bytes = encode(mesh, path)?;
    std::fs::write(path, bytes).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The bytes of the `.glb` file [`write_glb`] writes; errors name `<in memory>`.
pub fn glb_bytes(mesh: &TriMesh) -> Result<Vec<u8>> {
    encode(mesh, Path::new(IN_MEMORY))
}

fn encode(mesh: &TriMesh, path: &Path) -> Result<Vec<u8>> {
    mesh.validate()
        .map_err(|message| format_error(path, "mesh", message))?;
    if mesh.is_empty() {
        return Err(format_error(
            path,
            "mesh",
            "no triangles; a glTF mesh needs at least one".to_string(),
        ));
    }
    if let Some((i, id)) = mesh
        .instances
        .iter()
        .enumerate()
        .find(|(_, &id)| id > MAX_EXACT_INSTANCE)
    {
        return Err(format_error(
            path,
            &format!("triangle {i}"),
            format!(
                "instance {id} does not fit the FLOAT attribute {INSTANCE_ATTRIBUTE} exactly; \
                 expected at most {MAX_EXACT_INSTANCE}"
            ),
        ));
    }
    let vertices = mesh.len() * 3;
    // Five tightly packed attribute arrays, each in its own buffer view; every element size
    // is a multiple of 4, so every view and accessor starts 4-byte aligned as the spec asks.
    let sizes = [12, 12, 4, 4, 4];
    let bin_len: usize = sizes.iter().map(|s| s * vertices).sum();
    // GLB lengths are 32-bit; leave room for the header and the JSON chunk.
    if bin_len as u64 > u32::MAX as u64 - (1 << 20) {
        return Err(format_error(
            path,
            "mesh",
            format!(
                "{} triangles make a {bin_len}-byte BIN chunk; a GLB file holds at most 4 GiB",
                mesh.len()
            ),
        ));
    }
    let mut positions = Vec::with_capacity(12 * vertices);
    let mut normals = Vec::with_capacity(12 * vertices);
    let mut colours = Vec::with_capacity(4 * vertices);
    let mut categories = Vec::with_capacity(4 * vertices);
    let mut instances = Vec::with_capacity(4 * vertices);
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for i in 0..mesh.len() {
        let corners = mesh.triangle(i).map(world_to_gltf);
        let normal = flat_normal(corners);
        let [r, g, b] = mesh.colours[i];
        let category = mesh.categories[i].index() as f32;
        let instance = mesh.instances[i] as f32;
        for p in corners {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
                positions.extend_from_slice(&p[d].to_le_bytes());
                normals.extend_from_slice(&normal[d].to_le_bytes());
            }
            colours.extend_from_slice(&[r, g, b, 255]);
            categories.extend_from_slice(&category.to_le_bytes());
            instances.extend_from_slice(&instance.to_le_bytes());
        }
    }
    let mut bin = Vec::with_capacity(bin_len);
    let mut views = Vec::new();
    for data in [&positions, &normals, &colours, &categories, &instances] {
        views.push(json!({
            "buffer": 0,
            "byteOffset": bin.len(),
            "byteLength": data.len(),
            "target": TARGET_ARRAY_BUFFER,
        }));
        bin.extend_from_slice(data);
    }
    let accessor = |view: usize, component: u32, kind: &str| {
        json!({"bufferView": view, "byteOffset": 0, "componentType": component,
               "count": vertices, "type": kind})
    };
    let mut position = accessor(0, FLOAT, "VEC3");
    // The spec requires bounds on POSITION; viewers use them to frame the scene.
    position["min"] = json!(lo);
    position["max"] = json!(hi);
    let mut colour = accessor(2, UNSIGNED_BYTE, "VEC4");
    colour["normalized"] = json!(true);
    let mut attributes = serde_json::Map::new();
    attributes.insert("POSITION".into(), json!(0));
    attributes.insert("NORMAL".into(), json!(1));
    attributes.insert("COLOR_0".into(), json!(2));
    attributes.insert(CATEGORY_ATTRIBUTE.into(), json!(3));
    attributes.insert(INSTANCE_ATTRIBUTE.into(), json!(4));
    let document = json!({
        "asset": {
            "version": "2.0",
            "generator": "spatialnav",
            "extras": {
                "frame": "y up, metres (spatialnav's world frame is z up: world (x, y, z) = glTF (x, -z, y))",
                "_CATEGORY": "mpcat40 index of the triangle",
                "_INSTANCE": "instance id of the triangle (0 = none)",
            },
        },
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "spatialnav"}],
        "meshes": [{"primitives": [{"attributes": attributes, "material": 0, "mode": 4}]}],
        "materials": [{
            "name": "vertex colours",
            "pbrMetallicRoughness": {
                "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": 1.0,
            },
        }],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": views,
        "accessors": [
            position,
            accessor(1, FLOAT, "VEC3"),
            colour,
            accessor(3, FLOAT, "SCALAR"),
            accessor(4, FLOAT, "SCALAR"),
        ],
    });
    let json = serde_json::to_vec(&document)
        .map_err(|e| format_error(path, "chunk 0 (JSON)", format!("cannot serialise: {e}")))?;
    Ok(glb_container(&json, &bin))
}

/// The unit normal of a triangle; a degenerate triangle gets +y (up), since the spec wants
/// every normal of unit length.
fn flat_normal(corners: [[f32; 3]; 3]) -> [f32; 3] {
    let n = crate::mesh::triangle_cross(corners);
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if len > 0.0 && len.is_finite() {
        n.map(|x| x / len)
    } else {
        [0.0, 1.0, 0.0]
    }
}

/// A GLB file: the 12-byte header, the JSON chunk padded with spaces and the BIN chunk
/// padded with zeros, each to a multiple of 4 bytes.
fn glb_container(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let padded = |n: usize| n.div_ceil(4) * 4;
    let (json_len, bin_len) = (padded(json.len()), padded(bin.len()));
    let total = 12 + 8 + json_len + 8 + bin_len;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(GLB_MAGIC);
    out.extend_from_slice(&2u32.to_le_bytes());
    // The caller keeps the total under 4 GiB.
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_len as u32).to_le_bytes());
    out.extend_from_slice(CHUNK_JSON);
    out.extend_from_slice(json);
    out.resize(20 + json_len, b' ');
    out.extend_from_slice(&(bin_len as u32).to_le_bytes());
    out.extend_from_slice(CHUNK_BIN);
    out.extend_from_slice(bin);
    out.resize(total, 0);
    out
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

/// Reads the triangles of a `.glb` (or `.gltf`) file into a mesh in the world frame.
///
/// External buffers of a `.gltf` file are looked up beside it.
pub fn read_glb(path: &Path) -> Result<TriMesh> {
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&bytes, path, path.parent())
}

/// Parses the bytes of a `.glb` (or self-contained `.gltf`) file; `source` names the file in
/// errors. Buffers in external files cannot be resolved from bytes alone and are refused.
pub fn mesh_from_glb_bytes(bytes: &[u8], source: &Path) -> Result<TriMesh> {
    parse(bytes, source, None)
}

fn parse(bytes: &[u8], source: &Path, base: Option<&Path>) -> Result<TriMesh> {
    let (json_bytes, bin) = split_container(bytes, source)?;
    let root: json::Root = json::deserialize::from_slice(json_bytes).map_err(|e| {
        format_error(
            source,
            "chunk 0 (JSON)",
            format!("not a glTF JSON document: {e}"),
        )
    })?;
    let mut root = root;
    prepare_for_validation(&mut root, source)?;
    let document = gltf::Document::from_json(root)
        .map_err(|e| format_error(source, "document", gltf_message(&e)))?;
    let buffers = load_buffers(&document, bin, source, base)?;
    let mut reader = Reader {
        source,
        buffers: &buffers,
        mesh: TriMesh::new(),
        triangle_primitives: 0,
        other_primitives: 0,
    };
    for (mesh, transform) in placed_meshes(&document, source)? {
        for primitive in mesh.primitives() {
            reader.primitive(&mesh, &primitive, &transform)?;
        }
    }
    if reader.triangle_primitives == 0 {
        return Err(format_error(
            source,
            "document",
            format!(
                "no triangle primitive in the scene ({} primitives of points or lines, which \
                 are skipped); expected at least one TRIANGLES primitive",
                reader.other_primitives
            ),
        ));
    }
    Ok(reader.mesh)
}

/// The JSON text and the BIN chunk of a GLB file, or the whole text of a `.gltf` file.
///
/// Checked here rather than by the `gltf` crate, whose GLB parser can panic on a header whose
/// length is below 12.
fn split_container<'a>(bytes: &'a [u8], source: &Path) -> Result<(&'a [u8], Option<&'a [u8]>)> {
    if bytes.is_empty() {
        return Err(format_error(
            source,
            "header",
            "the file is empty; expected a GLB file (magic \"glTF\") or glTF JSON".to_string(),
        ));
    }
    if !bytes.starts_with(GLB_MAGIC) {
        if bytes.trim_ascii_start().starts_with(b"{") {
            return Ok((bytes, None));
        }
        return Err(format_error(
            source,
            "header",
            format!(
                "starts with {:?}; expected the GLB magic \"glTF\" or a glTF JSON document",
                String::from_utf8_lossy(&bytes[..bytes.len().min(12)])
            ),
        ));
    }
    if bytes.len() < 12 {
        return Err(format_error(
            source,
            "header",
            format!(
                "the file is {} bytes; a GLB header takes 12 bytes (truncated file?)",
                bytes.len()
            ),
        ));
    }
    let word =
        |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let version = word(4);
    if version != 2 {
        return Err(format_error(
            source,
            "header",
            format!("GLB version {version}; expected 2 (glTF 2.0)"),
        ));
    }
    let length = word(8) as usize;
    if length > bytes.len() {
        return Err(format_error(
            source,
            "header",
            format!(
                "the header gives a length of {length} bytes but the file has {} (truncated file?)",
                bytes.len()
            ),
        ));
    }
    if length < 12 {
        return Err(format_error(
            source,
            "header",
            format!("the header gives a length of {length} bytes; expected at least 12"),
        ));
    }
    let bytes = &bytes[..length];
    let mut json = None;
    let mut bin = None;
    let mut pos = 12;
    let mut chunk = 0;
    while pos < bytes.len() {
        let at = format!("chunk {chunk}");
        if bytes.len() - pos < 8 {
            return Err(format_error(
                source,
                &at,
                format!(
                    "{} bytes left, too few for a chunk header (8 bytes) (truncated file?)",
                    bytes.len() - pos
                ),
            ));
        }
        let len = word(pos) as usize;
        let kind = &bytes[pos + 4..pos + 8];
        let start = pos + 8;
        if len > bytes.len() - start {
            return Err(format_error(
                source,
                &at,
                format!(
                    "a {:?} chunk of {len} bytes, but only {} bytes are left (truncated file?)",
                    String::from_utf8_lossy(kind),
                    bytes.len() - start
                ),
            ));
        }
        let data = &bytes[start..start + len];
        match (chunk, kind) {
            (0, k) if k == CHUNK_JSON => json = Some(data),
            (0, k) => {
                return Err(format_error(
                    source,
                    &at,
                    format!(
                        "type {:?}; the first chunk of a GLB file must be \"JSON\"",
                        String::from_utf8_lossy(k)
                    ),
                ))
            }
            (1, k) if k == CHUNK_BIN => bin = Some(data),
            // Unknown chunks are to be skipped, says the spec.
            _ => {}
        }
        // Chunks are 4-byte aligned; tolerate writers that do not pad the last one.
        pos = (start + len).div_ceil(4) * 4;
        chunk += 1;
    }
    let json = json.ok_or_else(|| {
        format_error(
            source,
            "chunk 0",
            "missing: the file ends after the GLB header; expected a JSON chunk (truncated file?)"
                .to_string(),
        )
    })?;
    // Some writers pad the JSON chunk with zeros instead of spaces.
    let end = json.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
    let json = &json[..end];
    Ok((json, bin))
}

/// Readies a document for the `gltf` crate's validation: refuses primitives whose accessor
/// indices are out of range (the validation would index with them and panic), and gives
/// POSITION accessors that lack bounds placeholder ones. The spec requires the bounds, but
/// exporters omit them and we compute our own, so their absence should not lose a scene.
fn prepare_for_validation(root: &mut json::Root, source: &Path) -> Result<()> {
    let n = root.accessors.len();
    let mut positions = Vec::new();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let attributes = primitive.attributes.iter().map(|(semantic, index)| {
                let name = match semantic {
                    json::validation::Checked::Valid(s) => s.to_string(),
                    json::validation::Checked::Invalid => "an unknown attribute".to_string(),
                };
                (name, index.value())
            });
            let indices = primitive
                .indices
                .iter()
                .map(|index| ("indices".to_string(), index.value()));
            let position = json::validation::Checked::Valid(Semantic::Positions);
            positions.extend(primitive.attributes.get(&position).map(|i| i.value()));
            for (name, index) in attributes.chain(indices) {
                if index >= n {
                    return Err(format_error(
                        source,
                        &format!("mesh {m} primitive {p}"),
                        format!("{name} refers to accessor {index} but there are {n} accessors"),
                    ));
                }
            }
        }
    }
    let is_bound = |v: &Option<json::Value>| {
        v.as_ref()
            .and_then(|v| v.as_array())
            .is_some_and(|a| a.len() == 3 && a.iter().all(|x| x.is_number()))
    };
    for index in positions {
        let accessor = &mut root.accessors[index];
        if !is_bound(&accessor.min) || !is_bound(&accessor.max) {
            accessor.min = Some(json!([0.0, 0.0, 0.0]));
            accessor.max = Some(json!([0.0, 0.0, 0.0]));
        }
    }
    Ok(())
}

/// A readable message for an error of the `gltf` crate.
fn gltf_message(error: &gltf::Error) -> String {
    match error {
        gltf::Error::Validation(errors) => {
            let list: Vec<String> = errors
                .iter()
                .take(5)
                .map(|(path, e)| format!("{path}: {}", e.to_string().to_lowercase()))
                .collect();
            let more = errors.len().saturating_sub(list.len());
            let more = if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            };
            format!("invalid glTF: {}{more}", list.join("; "))
        }
        other => other.to_string(),
    }
}

fn load_buffers<'a>(
    document: &gltf::Document,
    mut bin: Option<&'a [u8]>,
    source: &Path,
    base: Option<&Path>,
) -> Result<Vec<Cow<'a, [u8]>>> {
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let at = format!("buffer {}", buffer.index());
        let data: Cow<[u8]> = match buffer.source() {
            gltf::buffer::Source::Bin => Cow::Borrowed(bin.take().ok_or_else(|| {
                format_error(
                    source,
                    &at,
                    "refers to the GLB BIN chunk, but the file has none (or a second buffer \
                     refers to it too)"
                        .to_string(),
                )
            })?),
            gltf::buffer::Source::Uri(uri) => {
                if base.is_none() && !uri.starts_with("data:") {
                    return Err(format_error(
                        source,
                        &at,
                        format!(
                            "refers to the external file {uri:?}, which bytes alone cannot \
                             resolve; read the file from disk instead"
                        ),
                    ));
                }
                let data = gltf::buffer::Data::from_source(buffer.source(), base).map_err(|e| {
                    format_error(source, &at, format!("cannot load {}: {e}", shorten(uri)))
                })?;
                Cow::Owned(data.0)
            }
        };
        if data.len() < buffer.length() {
            return Err(format_error(
                source,
                &at,
                format!(
                    "{} bytes, but the document gives a byteLength of {} (truncated file?)",
                    data.len(),
                    buffer.length()
                ),
            ));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// A URI as errors show it: data URIs cut short.
fn shorten(uri: &str) -> String {
    if uri.len() > 60 {
        format!("{:?}…", uri.chars().take(40).collect::<String>())
    } else {
        format!("{uri:?}")
    }
}

/// A column-major 4×4 matrix, as glTF stores them.
type Matrix = [[f64; 4]; 4];

const IDENTITY: Matrix = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

fn multiply(a: &Matrix, b: &Matrix) -> Matrix {
    let mut m = [[0.0; 4]; 4];
    for (col, out) in m.iter_mut().enumerate() {
        for (row, value) in out.iter_mut().enumerate() {
            *value = (0..4).map(|k| a[k][row] * b[col][k]).sum();
        }
    }
    m
}

fn transform_point(m: &Matrix, p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|row| m[0][row] * p[0] + m[1][row] * p[1] + m[2][row] * p[2] + m[3][row])
}

/// The determinant of the upper 3×3 part: negative when the transform mirrors, which flips
/// triangle winding.
fn determinant(m: &Matrix) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2])
        - m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2])
        + m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2])
}

/// Every mesh to draw with its world transform, from the nodes of the default scene, else of
/// every scene, else every root node; a document without nodes gives each mesh once,
/// untransformed.
fn placed_meshes<'a>(
    document: &'a gltf::Document,
    source: &Path,
) -> Result<Vec<(gltf::Mesh<'a>, Matrix)>> {
    let node_count = document.nodes().len();
    if node_count == 0 {
        return Ok(document.meshes().map(|m| (m, IDENTITY)).collect());
    }
    let mut parents = vec![0usize; node_count];
    for node in document.nodes() {
        for child in node.children() {
            parents[child.index()] += 1;
            if parents[child.index()] > 1 {
                return Err(format_error(
                    source,
                    &format!("node {}", child.index()),
                    "is the child of more than one node; glTF nodes must form trees".to_string(),
                ));
            }
        }
    }
    let roots: Vec<gltf::Node> = if let Some(scene) = document.default_scene() {
        scene.nodes().collect()
    } else if document.scenes().len() > 0 {
        document.scenes().flat_map(|s| s.nodes()).collect()
    } else {
        document
            .nodes()
            .filter(|n| parents[n.index()] == 0)
            .collect()
    };
    let mut placed = Vec::new();
    let mut stack: Vec<(gltf::Node, Matrix, usize)> =
        roots.into_iter().map(|n| (n, IDENTITY, 0)).collect();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > node_count {
            return Err(format_error(
                source,
                &format!("node {}", node.index()),
                "is its own ancestor; glTF nodes must form trees without cycles".to_string(),
            ));
        }
        let local = node.transform().matrix().map(|col| col.map(f64::from));
        let world = multiply(&parent, &local);
        for child in node.children() {
            stack.push((child, world, depth + 1));
        }
        if let Some(mesh) = node.mesh() {
            placed.push((mesh, world));
        }
    }
    Ok(placed)
}

/// Reads primitives into one mesh.
struct Reader<'a> {
    source: &'a Path,
    buffers: &'a [Cow<'a, [u8]>],
    mesh: TriMesh,
    triangle_primitives: usize,
    other_primitives: usize,
}

impl Reader<'_> {
    fn primitive(
        &mut self,
        mesh: &gltf::Mesh,
        primitive: &gltf::Primitive,
        transform: &Matrix,
    ) -> Result<()> {
        let at = format!("mesh {} primitive {}", mesh.index(), primitive.index());
        let mode = primitive.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.other_primitives += 1;
            return Ok(());
        }
        self.triangle_primitives += 1;
        let position = primitive.get(&Semantic::Positions).ok_or_else(|| {
            format_error(self.source, &at, "has no POSITION attribute".to_string())
        })?;
        let positions = self.read(&position, &[3], "POSITION")?;
        let vertex_count = positions.len() / 3;
        let indices: Vec<u32> = match primitive.indices() {
            Some(accessor) => {
                let values = self.read(&accessor, &[1], "indices")?;
                let mut indices = Vec::with_capacity(values.len());
                for (k, v) in values.into_iter().enumerate() {
                    if v.fract() != 0.0 || v < 0.0 || v >= vertex_count as f64 {
                        return Err(format_error(
                            self.source,
                            &format!("accessor {}", accessor.index()),
                            format!(
                                "index {k} is {v}, out of range for the {vertex_count} vertices \
                                 of {at}"
                            ),
                        ));
                    }
                    indices.push(v as u32);
                }
                indices
            }
            None => (0..vertex_count as u32).collect(),
        };
        let corners = triangles(mode, &indices);
        if corners.is_empty() {
            return Ok(());
        }

        // Colour per vertex, as 0–1 floats, times the material's factor.
        let material = primitive.material();
        let factor = material.pbr_metallic_roughness().base_color_factor();
        let vertex_colours = match primitive.get(&Semantic::Colors(0)) {
            Some(accessor) => Some(self.read(&accessor, &[3, 4], "COLOR_0")?).map(|values| {
                let dims = accessor.dimensions().multiplicity();
                values
                    .chunks_exact(dims)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect::<Vec<_>>()
            }),
            None => None,
        };
        let flat = if material.index().is_some() {
            to_bytes([factor[0] as f64, factor[1] as f64, factor[2] as f64])
        } else {
            GREY
        };
        let label = |name: &str| -> Result<Option<(Vec<f64>, usize)>> {
            match primitive.get(&Semantic::Extras(name[1..].to_string())) {
                Some(accessor) => Ok(Some((self.read(&accessor, &[1], name)?, accessor.index()))),
                None => Ok(None),
            }
        };
        let categories = label(CATEGORY_ATTRIBUTE)?;
        let instances = label(INSTANCE_ATTRIBUTE)?;
        for (name, values) in [
            ("COLOR_0", vertex_colours.as_ref().map(Vec::len)),
            (CATEGORY_ATTRIBUTE, categories.as_ref().map(|c| c.0.len())),
            (INSTANCE_ATTRIBUTE, instances.as_ref().map(|c| c.0.len())),
        ] {
            if let Some(len) = values {
                if len != vertex_count {
                    return Err(format_error(
                        self.source,
                        &at,
                        format!("{name} has {len} values but POSITION has {vertex_count}; expected one per vertex"),
                    ));
                }
            }
        }

        let base = self.mesh.positions.len();
        if base + vertex_count > u32::MAX as usize {
            return Err(format_error(
                self.source,
                &at,
                "the scene has more than 2^32 vertices".to_string(),
            ));
        }
        for (k, p) in positions.chunks_exact(3).enumerate() {
            let q = transform_point(transform, [p[0], p[1], p[2]]);
            let world = gltf_to_world([q[0] as f32, q[1] as f32, q[2] as f32]);
            if world.iter().any(|x| !x.is_finite()) {
                return Err(format_error(
                    self.source,
                    &format!("accessor {}", position.index()),
                    format!("vertex {k} of {at} is {world:?} after its node's transform; expected finite coordinates"),
                ));
            }
            self.mesh.positions.push(world);
        }
        let mirrored = determinant(transform) < 0.0;
        for [a, b, c] in corners {
            // A mirroring transform turns counter-clockwise triangles clockwise; swap back.
            let (b, c) = if mirrored { (c, b) } else { (b, c) };
            self.mesh
                .triangles
                .push([a, b, c].map(|v| (base + v as usize) as u32));
            let colour = match &vertex_colours {
                Some(colours) => {
                    let mean: [f64; 3] = std::array::from_fn(|d| {
                        (colours[a as usize][d] + colours[b as usize][d] + colours[c as usize][d])
                            / 3.0
                            * factor[d] as f64
                    });
                    to_bytes(mean)
                }
                None => flat,
            };
            self.mesh.colours.push(colour);
            let category = match &categories {
                Some((values, accessor)) => {
                    let v = values[a as usize];
                    category_of(v).ok_or_else(|| {
                        format_error(
                            self.source,
                            &format!("accessor {accessor}"),
                            format!("{CATEGORY_ATTRIBUTE} of vertex {a} is {v}; expected an mpcat40 index from 0 to 41"),
                        )
                    })?
                }
                None => Category::UNLABELED,
            };
            self.mesh.categories.push(category);
            let instance = match &instances {
                Some((values, accessor)) => {
                    let v = values[a as usize];
                    if v.fract() != 0.0 || !(0.0..=u32::MAX as f64).contains(&v) {
                        return Err(format_error(
                            self.source,
                            &format!("accessor {accessor}"),
                            format!("{INSTANCE_ATTRIBUTE} of vertex {a} is {v}; expected a whole number from 0"),
                        ));
                    }
                    v as u32
                }
                None => 0,
            };
            self.mesh.instances.push(instance);
        }
        Ok(())
    }

    /// The components of an accessor as `f64` (normalised integers mapped to 0–1 or −1–1),
    /// after checking that it has one of the `dims` element sizes and lies in its buffer.
    fn read(&self, accessor: &gltf::Accessor, dims: &[usize], what: &str) -> Result<Vec<f64>> {
        let at = format!("accessor {}", accessor.index());
        let fail = |message: String| format_error(self.source, &at, message);
        let n = accessor.dimensions().multiplicity();
        let is_matrix = matches!(
            accessor.dimensions(),
            gltf::accessor::Dimensions::Mat2
                | gltf::accessor::Dimensions::Mat3
                | gltf::accessor::Dimensions::Mat4
        );
        if is_matrix || !dims.contains(&n) {
            let expected: Vec<String> = dims
                .iter()
                .map(|d| {
                    if *d == 1 {
                        "SCALAR".to_string()
                    } else {
                        format!("VEC{d}")
                    }
                })
                .collect();
            return Err(fail(format!(
                "{what} is {}; expected {}",
                dimensions_name(accessor.dimensions()),
                expected.join(" or ")
            )));
        }
        let component = accessor.data_type();
        let size = component.size();
        let element = n * size;
        let count = accessor.count();
        let normalized = accessor.normalized();
        let total = count
            .checked_mul(n)
            .ok_or_else(|| fail(format!("count {count} is too large")))?;
        let mut out;
        if let Some(view) = accessor.view() {
            let buffer = &self.buffers[view.buffer().index()];
            let (start, length) = (view.offset(), view.length());
            let data = start
                .checked_add(length)
                .and_then(|end| buffer.get(start..end))
                .ok_or_else(|| {
                    format_error(
                        self.source,
                        &format!("bufferView {}", view.index()),
                        format!(
                            "bytes {start}..{} lie outside buffer {} ({} bytes)",
                            start.saturating_add(length),
                            view.buffer().index(),
                            buffer.len()
                        ),
                    )
                })?;
            let stride = view.stride().unwrap_or(element);
            if stride < element {
                return Err(fail(format!(
                    "bufferView {} has byteStride {stride}, less than the {element} bytes of a {what} element",
                    view.index()
                )));
            }
            if count > 0 {
                let needed = (count - 1)
                    .checked_mul(stride)
                    .and_then(|x| x.checked_add(element))
                    .and_then(|x| x.checked_add(accessor.offset()));
                if needed.is_none_or(|needed| needed > data.len()) {
                    return Err(fail(format!(
                        "{count} elements of {what} from byte {} with stride {stride} run past the \
                         end of bufferView {} ({} bytes)",
                        accessor.offset(),
                        view.index(),
                        data.len()
                    )));
                }
            }
            out = Vec::with_capacity(total);
            let data = &data[accessor.offset()..];
            for e in 0..count {
                let record = &data[e * stride..];
                for c in 0..n {
                    out.push(read_component(component, &record[c * size..], normalized));
                }
            }
        } else {
            // No view: zeros, to be overwritten by sparse values. Bounded so a huge count in
            // a tiny file cannot allocate without limit.
            if total > 1 << 26 {
                return Err(fail(format!(
                    "{count} elements without a bufferView; expected a bufferView for so many"
                )));
            }
            out = vec![0.0; total];
        }
        if let Some(sparse) = accessor.sparse() {
            let k = sparse.count();
            let indices = sparse.indices();
            let index_size = match indices.index_type() {
                gltf::accessor::sparse::IndexType::U8 => 1,
                gltf::accessor::sparse::IndexType::U16 => 2,
                gltf::accessor::sparse::IndexType::U32 => 4,
            };
            let index_component = match index_size {
                1 => gltf::accessor::DataType::U8,
                2 => gltf::accessor::DataType::U16,
                _ => gltf::accessor::DataType::U32,
            };
            let index_bytes =
                self.sparse_slice(&indices.view(), indices.offset(), k, index_size, &at)?;
            let values = sparse.values();
            let value_bytes =
                self.sparse_slice(&values.view(), values.offset(), k, element, &at)?;
            for j in 0..k {
                let target = read_component(index_component, &index_bytes[j * index_size..], false);
                let target = target as usize;
                if target >= count {
                    return Err(fail(format!(
                        "sparse index {j} is {target}, out of range for {count} elements"
                    )));
                }
                for c in 0..n {
                    out[target * n + c] = read_component(
                        component,
                        &value_bytes[j * element + c * size..],
                        normalized,
                    );
                }
            }
        }
        Ok(out)
    }

    /// The bytes of `count` sparse items of `size` bytes at `offset` in `view`.
    fn sparse_slice(
        &self,
        view: &gltf::buffer::View,
        offset: usize,
        count: usize,
        size: usize,
        at: &str,
    ) -> Result<&[u8]> {
        let buffer = &self.buffers[view.buffer().index()];
        let bytes = count.checked_mul(size);
        view.offset()
            .checked_add(offset)
            .and_then(|start| Some((start, start.checked_add(bytes?)?)))
            .filter(|&(_, end)| end <= view.offset().saturating_add(view.length()))
            .and_then(|(start, end)| buffer.get(start..end))
            .ok_or_else(|| {
                format_error(
                    self.source,
                    at,
                    format!(
                        "{count} sparse items of {size} bytes at byte {offset} run past the end of bufferView {}",
                        view.index()
                    ),
                )
            })
    }
}

/// The triangles (as vertex numbers) of a primitive's index list.
fn triangles(mode: Mode, indices: &[u32]) -> Vec<[u32; 3]> {
    let n = indices.len();
    match mode {
        // A trailing incomplete triangle is dropped, as renderers do.
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect(),
        // Every other strip triangle is reversed so all keep the strip's winding.
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i], indices[i + 1], indices[i + 2]]
                } else {
                    [indices[i + 1], indices[i], indices[i + 2]]
                }
            })
            .collect(),
        Mode::TriangleFan => (1..n.saturating_sub(1))
            .map(|i| [indices[0], indices[i], indices[i + 1]])
            .collect(),
        _ => Vec::new(),
    }
}

/// An accessor type as glTF spells it.
fn dimensions_name(dimensions: gltf::accessor::Dimensions) -> &'static str {
    use gltf::accessor::Dimensions;
    match dimensions {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    }
}

/// One component at the start of `b` (which holds at least its size) as `f64`.
fn read_component(component: gltf::accessor::DataType, b: &[u8], normalized: bool) -> f64 {
    use gltf::accessor::DataType;
    let two = || [b[0], b[1]];
    let four = || [b[0], b[1], b[2], b[3]];
    match (component, normalized) {
        (DataType::I8, false) => b[0] as i8 as f64,
        (DataType::I8, true) => (b[0] as i8 as f64 / 127.0).max(-1.0),
        (DataType::U8, false) => b[0] as f64,
        (DataType::U8, true) => b[0] as f64 / 255.0,
        (DataType::I16, false) => i16::from_le_bytes(two()) as f64,
        (DataType::I16, true) => (i16::from_le_bytes(two()) as f64 / 32767.0).max(-1.0),
        (DataType::U16, false) => u16::from_le_bytes(two()) as f64,
        (DataType::U16, true) => u16::from_le_bytes(two()) as f64 / 65535.0,
        (DataType::U32, _) => u32::from_le_bytes(four()) as f64,
        (DataType::F32, _) => f32::from_le_bytes(four()) as f64,
    }
}

/// A 0–1 colour as bytes.
fn to_bytes(c: [f64; 3]) -> [u8; 3] {
    c.map(|x| {
        if x.is_nan() {
            0
        } else {
            (x * 255.0).round().clamp(0.0, 255.0) as u8
        }
    })
}

fn category_of(v: f64) -> Option<Category> {
    if v.fract() == 0.0 && (0.0..=255.0).contains(&v) {
        Category::from_index(v as u8)
    } else {
        None
    }
}

fn format_error(path: &Path, record: &str, message: String) -> SceneError {
    SceneError::Format {
        path: PathBuf::from(path),
        record: record.to_string(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Obb;
    use crate::mesh::Surface;

    fn src() -> &'static Path {
        Path::new("test.glb")
    }

    fn err(result: Result<impl std::fmt::Debug>) -> String {
        match result {
            Ok(v) => panic!("expected an error, got {v:?}"),
            Err(e) => e.to_string(),
        }
    }

    fn boxes() -> TriMesh {
        let mut mesh = TriMesh::new();
        let surfaces = [
            (Category::FLOOR, 0, [10, 20, 30]),
            (Category::from_index(5).unwrap(), 7, [255, 0, 128]),
            (Category::UNLABELED, MAX_EXACT_INSTANCE, [1, 2, 3]),
        ];
        for (k, (category, instance, colour)) in surfaces.into_iter().enumerate() {
            let lo = [k as f64 * 1.5 - 0.3, -2.0 + k as f64, 0.0];
            let hi = [lo[0] + 1.0, lo[1] + 0.25, 2.0 + k as f64 * 0.1];
            let surface = Surface {
                category,
                instance,
                colour,
            };
            mesh.push_box(&Obb::from_corners(lo, hi), surface);
        }
        mesh
    }

    /// The JSON document of a GLB file.
    fn document_of(glb: &[u8]) -> serde_json::Value {
        let (json, _) = split_container(glb, src()).unwrap();
        serde_json::from_slice(json).unwrap()
    }

    #[test]
    fn meshes_round_trip_through_glb() {
        let mesh = boxes();
        let glb = glb_bytes(&mesh).unwrap();
        let back = mesh_from_glb_bytes(&glb, src()).unwrap();
        back.validate().unwrap();
        assert_eq!(back.len(), mesh.len());
        for i in 0..mesh.len() {
            let (a, b) = (mesh.triangle(i), back.triangle(i));
            for (p, q) in a.iter().zip(&b) {
                for d in 0..3 {
                    assert!((p[d] - q[d]).abs() <= 1e-6, "triangle {i}: {a:?} vs {b:?}");
                }
            }
            // Winding survives the rotation: the normals agree.
            let (n, m) = (mesh.normal(i), back.normal(i));
            assert!(
                n[0] * m[0] + n[1] * m[1] + n[2] * m[2] > 0.999,
                "triangle {i}"
            );
        }
        assert_eq!(back.categories, mesh.categories);
        assert_eq!(back.instances, mesh.instances);
        assert_eq!(back.colours, mesh.colours);
    }

    #[test]
    fn world_z_is_gltf_y() {
        let p = [1.0, 3.0, 2.0];
        assert_eq!(world_to_gltf(p), [1.0, 2.0, -3.0]);
        assert_eq!(gltf_to_world(world_to_gltf(p)), p);
        let mut mesh = TriMesh::new();
        let surface = Surface {
            category: Category::WALL,
            instance: 0,
            colour: [0; 3],
        };
        mesh.push_triangle([[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.0]], surface);
        let glb = glb_bytes(&mesh).unwrap();
        let doc = document_of(&glb);
        let position = &doc["accessors"][0];
        assert_eq!(position["min"], json!([0.0, 2.0, -1.0]));
        assert_eq!(position["max"], json!([1.0, 2.0, 0.0]));
        // The raw POSITION floats of the first vertex: glTF y is world z.
        let (_, bin) = split_container(&glb, src()).unwrap();
        let bin = bin.unwrap();
        let y = f32::from_le_bytes([bin[4], bin[5], bin[6], bin[7]]);
        assert_eq!(y, 2.0);
        // The upward-facing triangle's normal is glTF +y.
        let normal: Vec<f32> = bin[36..48]
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(normal, vec![0.0, 1.0, 0.0]);
    }

    #[test]
    fn written_files_follow_the_glb_layout_and_validate() {
        let glb = glb_bytes(&boxes()).unwrap();
        assert_eq!(&glb[..4], b"glTF");
        assert_eq!(u32::from_le_bytes(glb[4..8].try_into().unwrap()), 2);
        assert_eq!(
            u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize,
            glb.len()
        );
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        assert_eq!(&glb[16..20], b"JSON");
        assert_eq!(json_len % 4, 0);
        let bin_at = 20 + json_len;
        assert_eq!(&glb[bin_at + 4..bin_at + 8], b"BIN\0");
        let bin_len = u32::from_le_bytes(glb[bin_at..bin_at + 4].try_into().unwrap()) as usize;
        assert_eq!(bin_len % 4, 0);
        assert_eq!(bin_at + 8 + bin_len, glb.len());

        let doc = document_of(&glb);
        assert_eq!(doc["asset"]["version"], "2.0");
        assert_eq!(doc["asset"]["generator"], "spatialnav");
        assert_eq!(
            doc["buffers"][0]["byteLength"].as_u64().unwrap() as usize,
            bin_len
        );
        for view in doc["bufferViews"].as_array().unwrap() {
            assert_eq!(view["target"], TARGET_ARRAY_BUFFER);
            assert_eq!(view["byteOffset"].as_u64().unwrap() % 4, 0);
            assert!(view.get("byteStride").is_none());
        }
        let primitive = &doc["meshes"][0]["primitives"][0];
        assert_eq!(primitive["mode"], 4);
        for name in ["POSITION", "NORMAL", "COLOR_0", "_CATEGORY", "_INSTANCE"] {
            assert!(primitive["attributes"].get(name).is_some(), "{name}");
        }
        let material = &doc["materials"][0]["pbrMetallicRoughness"];
        assert_eq!(material["baseColorFactor"], json!([1.0, 1.0, 1.0, 1.0]));
        assert_eq!(material["metallicFactor"], json!(0.0));
        // The gltf crate's own parser and validator accept the file.
        let gltf = gltf::Gltf::from_slice(&glb).unwrap();
        assert_eq!(gltf.meshes().len(), 1);
        let (document, buffers, _) = gltf::import_slice(&glb).unwrap();
        let primitive = document
            .meshes()
            .next()
            .unwrap()
            .primitives()
            .next()
            .unwrap();
        let reader = primitive.reader(|b| Some(&buffers[b.index()]));
        assert_eq!(reader.read_positions().unwrap().count(), 36 * 3);
        for n in reader.read_normals().unwrap() {
            assert!(((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn unwritable_meshes_are_refused() {
        assert!(err(glb_bytes(&TriMesh::new())).contains("no triangles"));
        let mut mesh = boxes();
        mesh.instances[3] = MAX_EXACT_INSTANCE + 1;
        let message = err(glb_bytes(&mesh));
        assert!(
            message.contains("triangle 3") && message.contains("16777217"),
            "{message}"
        );
        let mut mesh = boxes();
        mesh.colours.pop();
        assert!(err(glb_bytes(&mesh)).contains("colours"));
        let dir = std::env::temp_dir().join(format!("spatialnav-gltf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("boxes.glb");
        write_glb(&path, &boxes()).unwrap();
        assert_eq!(read_glb(&path).unwrap().len(), boxes().len());
        assert!(err(write_glb(&path, &TriMesh::new())).contains("boxes.glb"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A glTF asset made by hand: a JSON document and its BIN chunk.
    fn glb(document: serde_json::Value, bin: &[u8]) -> Vec<u8> {
        glb_container(&serde_json::to_vec(&document).unwrap(), bin)
    }

    fn le(values: &[f32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// A quad of four vertices and u16 indices, placed by a parent node (translation) and a
    /// child node (scale), with a material colour; plus a POINTS primitive to skip.
    fn indexed_quad(extra_primitive: serde_json::Value) -> Vec<u8> {
        let mut bin = le(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, -1.0]);
        for i in [0u16, 1, 2, 0, 2, 3] {
            bin.extend(i.to_le_bytes());
        }
        let document = json!({
            "asset": {"version": "2.0"},
            "scene": 0,
            "scenes": [{"nodes": [0]}],
            "nodes": [
                {"children": [1], "translation": [10.0, 1.0, 0.0]},
                {"mesh": 0, "scale": [2.0, 2.0, 2.0]},
            ],
            "meshes": [{"primitives": [
                {"attributes": {"POSITION": 0}, "indices": 1, "material": 0},
                extra_primitive,
            ]}],
            "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [1.0, 0.5, 0.0, 1.0]}}],
            "buffers": [{"byteLength": bin.len()}],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": 48},
                {"buffer": 0, "byteOffset": 48, "byteLength": 12},
            ],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                 "min": [0.0, 0.0, -1.0], "max": [1.0, 0.0, 0.0]},
                {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"},
            ],
        });
        glb(document, &bin)
    }

    #[test]
    fn foreign_files_are_placed_coloured_and_converted() {
        let file = indexed_quad(json!({"attributes": {"POSITION": 0}, "mode": 0}));
        let mesh = mesh_from_glb_bytes(&file, src()).unwrap();
        mesh.validate().unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        // glTF (1, 0, -1) scaled by 2 and moved by (10, 1, 0) is (12, 1, -2): world (12, 2, 1).
        assert_eq!(mesh.positions[2], [12.0, 2.0, 1.0]);
        assert_eq!(mesh.colours, vec![[255, 128, 0]; 2]);
        assert_eq!(mesh.categories, vec![Category::UNLABELED; 2]);
        assert_eq!(mesh.instances, vec![0; 2]);
        // The quad faces glTF +y, which is world +z.
        assert!(mesh.normal(0)[2] > 0.99);
    }

    #[test]
    fn strips_colours_and_data_uris_are_read() {
        // A strip of 4 vertices (2 triangles) with float RGB vertex colours and no material,
        // in a .gltf JSON document with its buffer as a data URI.
        let mut bin = le(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, -1.0]);
        bin.extend(le(&[
            1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0,
        ]));
        bin.extend(le(&[3.0, 3.0, 9.0, 4.0]));
        let document = json!({
            "asset": {"version": "2.0"},
            "nodes": [{"mesh": 0, "matrix": [-1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                                              0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 1, "_CATEGORY": 2},
                                         "mode": 5}]}],
            "buffers": [{"byteLength": bin.len(),
                         "uri": format!("data:application/octet-stream;base64,{}", base64(&bin))}],
            "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": bin.len()}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                 "min": [0.0, 0.0, -1.0], "max": [1.0, 0.0, 0.0]},
                {"bufferView": 0, "byteOffset": 48, "componentType": 5126, "count": 4, "type": "VEC3"},
                {"bufferView": 0, "byteOffset": 96, "componentType": 5126, "count": 4, "type": "SCALAR"},
            ],
        });
        let text = serde_json::to_vec_pretty(&document).unwrap();
        let mesh = mesh_from_glb_bytes(&text, Path::new("test.gltf")).unwrap();
        mesh.validate().unwrap();
        // The mirroring matrix reverses the strip's winding back.
        assert_eq!(mesh.triangles, vec![[0, 2, 1], [2, 3, 1]]);
        for i in 0..2 {
            assert!(mesh.normal(i)[2] > 0.99, "triangle {i} faces up");
        }
        // Colours average the corners: (1, 0, 1/3) and (1/3, 0, 2/3).
        assert_eq!(mesh.colours, vec![[170, 0, 85], [85, 0, 170]]);
        // Labels come from each triangle's first vertex: 0 (3.0) and 2 (9.0).
        let cats = [3, 9].map(|i| Category::from_index(i).unwrap());
        assert_eq!(mesh.categories, cats.to_vec());
        assert_eq!(mesh.positions[1], [-1.0, 0.0, 0.0]);
    }

    fn base64(bytes: &[u8]) -> String {
        const ABC: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut out = String::new();
        for chunk in bytes.chunks(3) {
            let b = [
                chunk[0],
                *chunk.get(1).unwrap_or(&0),
                *chunk.get(2).unwrap_or(&0),
            ];
            let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
            for k in 0..4 {
                if k <= chunk.len() {
                    out.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
                } else {
                    out.push('=');
                }
            }
        }
        out
    }

    #[test]
    fn corrupt_files_are_refused_with_a_reason() {
        let good = glb_bytes(&boxes()).unwrap();
        let json_len = u32::from_le_bytes(good[12..16].try_into().unwrap()) as usize;
        let mut garbage_json = good.clone();
        for b in &mut garbage_json[20..20 + json_len.min(40)] {
            *b = b'#';
        }
        let mut short_header = good.clone();
        short_header[8..12].copy_from_slice(&5u32.to_le_bytes());
        let mut version = good.clone();
        version[4] = 1;
        let mut first_chunk = good.clone();
        first_chunk[16..20].copy_from_slice(b"BIN\0");
        let cases: Vec<(Vec<u8>, &str, &str)> = vec![
            (Vec::new(), "header", "the file is empty"),
            (
                b"PK\x03\x04 not a glb".to_vec(),
                "header",
                "expected the GLB magic",
            ),
            (good[..12].to_vec(), "header", "truncated"),
            (good[..5].to_vec(), "header", "12"),
            (short_header, "header", "at least 12"),
            (version, "header", "version 1"),
            (first_chunk, "chunk 0", "must be \"JSON\""),
            (good[..30].to_vec(), "header", "truncated"),
            (garbage_json, "chunk 0 (JSON)", "not a glTF JSON document"),
        ];
        for (bytes, record, expected) in cases {
            let message = err(mesh_from_glb_bytes(&bytes, src()));
            eprintln!("{message}");
            assert!(
                message.contains("test.glb")
                    && message.contains(record)
                    && message.contains(expected),
                "{} bytes: {message}",
                bytes.len()
            );
        }
        // A header whose length matches a file cut after its header.
        let mut cut = good[..12].to_vec();
        cut[8..12].copy_from_slice(&12u32.to_le_bytes());
        let message = err(mesh_from_glb_bytes(&cut, src()));
        assert!(message.contains("chunk 0") && message.contains("ends after the GLB header"));
        // A chunk longer than what is left.
        let mut long_chunk = good.clone();
        long_chunk[12..16].copy_from_slice(&(good.len() as u32).to_le_bytes());
        assert!(err(mesh_from_glb_bytes(&long_chunk, src())).contains("chunk 0"));
    }

    #[test]
    fn inconsistent_documents_are_refused_with_a_reason() {
        let base = |f: &dyn Fn(&mut serde_json::Value)| {
            let glb = indexed_quad(json!({"attributes": {"POSITION": 0}, "mode": 1}));
            let mut doc = document_of(&glb);
            f(&mut doc);
            let (_, bin) = split_container(&glb, src()).unwrap();
            let bin = bin.unwrap().to_vec();
            glb_container(&serde_json::to_vec(&doc).unwrap(), &bin)
        };
        let cases: Vec<(Vec<u8>, &str)> = vec![
            // The gltf crate's validation would panic on this one.
            (
                base(&|d| d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(9)),
                "POSITION refers to accessor 9 but there are 2 accessors",
            ),
            (
                base(&|d| d["accessors"][1]["count"] = json!(60)),
                "run past the end of bufferView 1",
            ),
            (
                base(&|d| d["bufferViews"][0]["byteLength"] = json!(4000)),
                "bufferView 0",
            ),
            (
                base(&|d| d["buffers"][0]["byteLength"] = json!(4000)),
                "buffer 0",
            ),
            (
                base(&|d| d["accessors"][0]["type"] = json!("VEC2")),
                "POSITION is VEC2; expected VEC3",
            ),
            (base(&|d| d["nodes"][1]["children"] = json!([0])), "node"),
            (
                base(&|d| d["meshes"][0]["primitives"][0]["mode"] = json!(0)),
                "no triangle primitive",
            ),
            (base(&|d| d["scene"] = json!(3)), "invalid glTF: scene"),
            (
                base(&|d| d["extensionsRequired"] = json!(["KHR_draco_mesh_compression"])),
                "unsupported extension",
            ),
            (
                base(&|d| d["buffers"][0]["uri"] = json!("scene.bin")),
                "external file",
            ),
        ];
        for (bytes, expected) in cases {
            let message = err(mesh_from_glb_bytes(&bytes, src()));
            eprintln!("{message}");
            assert!(
                message.contains(expected),
                "expected {expected:?} in: {message}"
            );
        }
        // POSITION without the bounds the spec requires still reads.
        let no_bounds = base(&|d| {
            let accessor = d["accessors"][0].as_object_mut().unwrap();
            accessor.remove("min");
            accessor.remove("max");
        });
        assert_eq!(mesh_from_glb_bytes(&no_bounds, src()).unwrap().len(), 2);
        // Indices out of range.
        let mut file = indexed_quad(json!({"attributes": {"POSITION": 0}, "mode": 1}));
        let (json_len, at) = (
            u32::from_le_bytes(file[12..16].try_into().unwrap()) as usize,
            0,
        );
        let index_at = 20 + json_len + 8 + 48 + at;
        file[index_at..index_at + 2].copy_from_slice(&7u16.to_le_bytes());
        let message = err(mesh_from_glb_bytes(&file, src()));
        assert!(
            message.contains("accessor 1") && message.contains("index 0 is 7"),
            "{message}"
        );
    }

    #[test]
    fn no_truncation_or_corruption_panics() {
        let files = [
            glb_bytes(&boxes()).unwrap(),
            indexed_quad(json!({"attributes": {"POSITION": 0}, "mode": 0})),
        ];
        for file in &files {
            for len in 0..file.len() {
                let _ = mesh_from_glb_bytes(&file[..len], src());
            }
            for i in (0..file.len()).step_by(3) {
                for v in [0u8, 0xff, b'9', b'"'] {
                    let mut f = file.clone();
                    f[i] = v;
                    let _ = mesh_from_glb_bytes(&f, src());
                }
            }
        }
    }
}
