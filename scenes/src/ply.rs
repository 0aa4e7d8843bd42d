//! PLY files: labelled point clouds and meshes, ASCII and binary.
//!
//! What we write (one layout per kind, so other tools can rely on it):
//!
//! - a point cloud is `element vertex N` with `float x, y, z`, `uchar red, green, blue`,
//!   `uchar label` (the mpcat40 index) and `uint instance`;
//! - a mesh is `element vertex N` with `float x, y, z`, then `element face M` with
//!   `list uchar int vertex_indices`, `uchar red, green, blue`, `uchar label` and
//!   `uint instance`: labels are per face, as [`TriMesh`] keeps them per triangle.
//!
//! What we read is any PLY file that tools such as Blender, MeshLab, Open3D or habitat write:
//! `ascii`, `binary_little_endian` and `binary_big_endian`; every scalar type under its old
//! (`uchar`) or sized (`uint8`) name; properties in any order; `comment` and `obj_info` lines;
//! unknown properties and elements are skipped. What a file lacks gets a default: grey
//! (128, 128, 128) for colour, [`Category::UNLABELED`] for the label and 0 for the instance.
//! Coordinates are taken as they are: PLY has no up axis, so no frame conversion happens here.
//!
//! No input makes a reader panic: a bad file gives a [`SceneError::Format`] naming the header
//! line or the record (`vertex 17`, `face 2`) and what was expected there.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::category::Category;
use crate::error::{Result, SceneError};
use crate::mesh::TriMesh;
use crate::pointcloud::PointCloud;

/// How the body of a PLY file we write is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PlyEncoding {
    /// One record per line of text: readable and diffable. Floats are written in their
    /// shortest round-trip form, so reading them back gives the same bits.
    Ascii,
    /// Little-endian binary: about three times smaller than ASCII and much faster to read.
    #[default]
    BinaryLittleEndian,
}

/// The colour of a point or face whose file gives none.
pub const DEFAULT_COLOUR: [u8; 3] = [128, 128, 128];

/// The path used in errors of the in-memory writers, which have no file.
const IN_MEMORY: &str = "<in memory>";

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

/// Writes a labelled point cloud (see the module documentation for the layout).
pub fn write_point_cloud(path: &Path, cloud: &PointCloud, encoding: PlyEncoding) -> Result<()> {
    let bytes = encode_point_cloud(cloud, encoding, path)?;
    write_file(path, &bytes)
}

/// Writes a labelled mesh (see the module documentation for the layout).
pub fn write_mesh(path: &Path, mesh: &TriMesh, encoding: PlyEncoding) -> Result<()> {
    let bytes = encode_mesh(mesh, encoding, path)?;
    write_file(path, &bytes)
}

/// The bytes of the PLY file [`write_point_cloud`] writes.
///
/// Fails (naming `<in memory>`) when the cloud's attribute lists differ in length or a
/// position is not finite.
pub fn point_cloud_to_bytes(cloud: &PointCloud, encoding: PlyEncoding) -> Result<Vec<u8>> {
    encode_point_cloud(cloud, encoding, Path::new(IN_MEMORY))
}

/// The bytes of the PLY file [`write_mesh`] writes.
///
/// Fails (naming `<in memory>`) when the mesh does not pass [`TriMesh::validate`] or has a
/// vertex index that does not fit PLY's `int`.
pub fn mesh_to_bytes(mesh: &TriMesh, encoding: PlyEncoding) -> Result<Vec<u8>> {
    encode_mesh(mesh, encoding, Path::new(IN_MEMORY))
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn format_line(encoding: PlyEncoding) -> &'static str {
    match encoding {
        PlyEncoding::Ascii => "format ascii 1.0",
        PlyEncoding::BinaryLittleEndian => "format binary_little_endian 1.0",
    }
}

fn encode_point_cloud(cloud: &PointCloud, encoding: PlyEncoding, path: &Path) -> Result<Vec<u8>> {
    cloud
        .validate()
        .map_err(|message| format_error(path, "point cloud", message))?;
    let n = cloud.len();
    let mut header = String::new();
    // Writing into a String cannot fail.
    let _ = write!(
        header,
        "ply\n{}\ncomment written by spatialnav: label is the mpcat40 index, instance 0 = none\n\
         element vertex {n}\n\
         property float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         property uchar label\nproperty uint instance\nend_header\n",
        format_line(encoding)
    );
    let points = cloud
        .positions
        .iter()
        .zip(&cloud.colours)
        .zip(cloud.labels.iter().zip(&cloud.instances));
    match encoding {
        PlyEncoding::BinaryLittleEndian => {
            let mut out = Vec::with_capacity(header.len() + n * 20);
            out.extend_from_slice(header.as_bytes());
            for ((p, c), (l, i)) in points {
                for x in p {
                    out.extend_from_slice(&x.to_le_bytes());
                }
                out.extend_from_slice(c);
                out.push(l.index());
                out.extend_from_slice(&i.to_le_bytes());
            }
            Ok(out)
        }
        PlyEncoding::Ascii => {
            let mut out = header;
            out.reserve(n * 40);
            for ((p, c), (l, i)) in points {
                let _ = writeln!(
                    out,
                    "{} {} {} {} {} {} {} {}",
                    p[0],
                    p[1],
                    p[2],
                    c[0],
                    c[1],
                    c[2],
                    l.index(),
                    i
                );
            }
            Ok(out.into_bytes())
        }
    }
}

fn encode_mesh(mesh: &TriMesh, encoding: PlyEncoding, path: &Path) -> Result<Vec<u8>> {
    mesh.validate()
        .map_err(|message| format_error(path, "mesh", message))?;
    // The layout promises `int` indices, the type most readers expect.
    if mesh.positions.len() > i32::MAX as usize + 1 {
        return Err(format_error(
            path,
            "mesh",
            format!(
                "{} vertices: PLY `int` vertex indices reach only {}",
                mesh.positions.len(),
                i32::MAX
            ),
        ));
    }
    let (nv, nf) = (mesh.positions.len(), mesh.triangles.len());
    let mut header = String::new();
    let _ = write!(
        header,
        "ply\n{}\ncomment written by spatialnav: per-face label is the mpcat40 index, instance 0 = none\n\
         element vertex {nv}\n\
         property float x\nproperty float y\nproperty float z\n\
         element face {nf}\n\
         property list uchar int vertex_indices\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         property uchar label\nproperty uint instance\nend_header\n",
        format_line(encoding)
    );
    let faces = mesh
        .triangles
        .iter()
        .zip(&mesh.colours)
        .zip(mesh.categories.iter().zip(&mesh.instances));
    match encoding {
        PlyEncoding::BinaryLittleEndian => {
            let mut out = Vec::with_capacity(header.len() + nv * 12 + nf * 21);
            out.extend_from_slice(header.as_bytes());
            for p in &mesh.positions {
                for x in p {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
            for ((t, c), (l, i)) in faces {
                out.push(3);
                for k in t {
                    // In range: checked against i32::MAX above.
                    out.extend_from_slice(&(*k as i32).to_le_bytes());
                }
                out.extend_from_slice(c);
                out.push(l.index());
                out.extend_from_slice(&i.to_le_bytes());
            }
            Ok(out)
        }
        PlyEncoding::Ascii => {
            let mut out = header;
            out.reserve(nv * 30 + nf * 30);
            for p in &mesh.positions {
                let _ = writeln!(out, "{} {} {}", p[0], p[1], p[2]);
            }
            for ((t, c), (l, i)) in faces {
                let _ = writeln!(
                    out,
                    "3 {} {} {} {} {} {} {} {}",
                    t[0],
                    t[1],
                    t[2],
                    c[0],
                    c[1],
                    c[2],
                    l.index(),
                    i
                );
            }
            Ok(out.into_bytes())
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Reading: public entry points
// ---------------------------------------------------------------------------------------------

/// Reads a point cloud from the `vertex` element of a PLY file (faces, if any, are ignored).
pub fn read_point_cloud(path: &Path) -> Result<PointCloud> {
    point_cloud_from_bytes(&read_file(path)?, path)
}

/// Reads a mesh from the `vertex` and `face` elements of a PLY file.
///
/// Faces with more than three vertices are split into a fan of triangles that all carry the
/// face's labels. A face without colour takes the average colour of its vertices when the
/// vertices have one.
pub fn read_mesh(path: &Path) -> Result<TriMesh> {
    mesh_from_bytes(&read_file(path)?, path)
}

fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses a point cloud from the bytes of a PLY file; `source` names the file in errors.
pub fn point_cloud_from_bytes(bytes: &[u8], source: &Path) -> Result<PointCloud> {
    let header = Header::parse(bytes, source)?;
    let vertex = header.element("vertex").ok_or_else(|| {
        format_error(
            source,
            "header",
            "no `element vertex`: a point cloud needs one".to_string(),
        )
    })?;
    let wants = Wanted::vertex(&header.elements[vertex], source)?;
    let mut body = Body::new(bytes, &header, source)?;
    let mut cloud = PointCloud::with_capacity(body.capacity_hint(&header.elements[vertex]));
    for element in &header.elements[..vertex] {
        body.skip(element)?;
    }
    // Nothing after the vertices matters to a point cloud.
    body.decode(&header.elements[vertex], &wants.slots, None, |slots, _| {
        cloud.positions.push(wants.position(slots)?);
        let colour = wants.colour(slots)?.unwrap_or(DEFAULT_COLOUR);
        cloud.colours.push(colour);
        let label = wants.label(slots)?.unwrap_or(Category::UNLABELED);
        cloud.labels.push(label);
        cloud.instances.push(wants.instance(slots)?.unwrap_or(0));
        Ok(())
    })?;
    Ok(cloud)
}

/// Parses a mesh from the bytes of a PLY file; `source` names the file in errors.
pub fn mesh_from_bytes(bytes: &[u8], source: &Path) -> Result<TriMesh> {
    let header = Header::parse(bytes, source)?;
    let vertex = header.element("vertex").ok_or_else(|| {
        format_error(
            source,
            "header",
            "no `element vertex`: a mesh needs vertices and faces".to_string(),
        )
    })?;
    let vertex_count = header.elements[vertex].count;
    let face = match header.element("face") {
        Some(f) if header.elements[f].count > 0 => f,
        _ if vertex_count == 0 => return Ok(TriMesh::new()),
        _ => {
            return Err(format_error(
                source,
                "header",
                format!(
                    "{vertex_count} vertices but no faces (no `element face` with a count \
                     above 0): this is a point cloud, not a mesh; read it as a point cloud"
                ),
            ))
        }
    };
    let vertex_wants = Wanted::vertex(&header.elements[vertex], source)?;
    let face_wants = Wanted::new(
        &header.elements[face],
        &[RED, GREEN, BLUE, LABEL, INSTANCE],
        source,
    )?;
    let list = face_list(&header.elements[face], source)?;
    // A face without colour takes its vertices' average, which needs the polygons kept until
    // both elements are read (the face element may come first).
    let average_vertex_colours = face_wants.colour.is_none() && vertex_wants.colour.is_some();

    let mut body = Body::new(bytes, &header, source)?;
    let mut mesh = TriMesh::new();
    let mut vertex_colours: Vec<[u8; 3]> = Vec::new();
    let mut polygons: Vec<u32> = Vec::new();
    let mut polygon_starts: Vec<usize> = Vec::new();
    let mut triangle_polygon: Vec<u32> = Vec::new();
    let last = vertex.max(face);
    for (index, element) in header.elements.iter().enumerate() {
        if index == vertex {
            mesh.positions
                .reserve(body.capacity_hint(&header.elements[vertex]));
            let conv = &vertex_wants;
            body.decode(element, &vertex_wants.slots, None, |slots, _| {
                mesh.positions.push(conv.position(slots)?);
                if let Some(c) = conv.colour(slots)? {
                    vertex_colours.push(c);
                }
                Ok(())
            })?;
        } else if index == face {
            let conv = &face_wants;
            let mut face_index = 0u32;
            let mut corners: Vec<u32> = Vec::new();
            body.decode(element, &face_wants.slots, Some(list), |slots, list| {
                if list.len() < 3 {
                    return Err(format!(
                        "{} vertex indices; a face needs at least 3",
                        list.len()
                    ));
                }
                let first = polygons.len();
                corners.clear();
                for &v in list {
                    corners.push(vertex_index(v, vertex_count)?);
                }
                let colour = conv.colour(slots)?.unwrap_or(DEFAULT_COLOUR);
                let category = conv.label(slots)?.unwrap_or(Category::UNLABELED);
                let instance = conv.instance(slots)?.unwrap_or(0);
                // Fan triangulation: right for the convex polygons PLY writers emit.
                for k in 1..corners.len() - 1 {
                    mesh.triangles
                        .push([corners[0], corners[k], corners[k + 1]]);
                    mesh.colours.push(colour);
                    mesh.categories.push(category);
                    mesh.instances.push(instance);
                    if average_vertex_colours {
                        triangle_polygon.push(face_index);
                    }
                }
                if average_vertex_colours {
                    polygon_starts.push(first);
                    polygons.extend_from_slice(&corners);
                }
                face_index = face_index.wrapping_add(1);
                Ok(())
            })?;
        } else {
            body.skip(element)?;
        }
        if index == last {
            break;
        }
    }
    if average_vertex_colours {
        polygon_starts.push(polygons.len());
        let face_colours: Vec<[u8; 3]> = polygon_starts
            .windows(2)
            .map(|w| average_colour(&polygons[w[0]..w[1]], &vertex_colours))
            .collect();
        for (colour, polygon) in mesh.colours.iter_mut().zip(&triangle_polygon) {
            *colour = face_colours[*polygon as usize];
        }
    }
    Ok(mesh)
}

fn vertex_index(v: f64, vertex_count: usize) -> Result<u32, String> {
    if v.fract() != 0.0 || v < 0.0 || v >= vertex_count as f64 || v > u32::MAX as f64 {
        return Err(format!(
            "vertex index {v} is out of range; the file has {vertex_count} vertices"
        ));
    }
    Ok(v as u32)
}

fn average_colour(polygon: &[u32], colours: &[[u8; 3]]) -> [u8; 3] {
    let mut sum = [0u64; 3];
    let mut n = 0u64;
    for &v in polygon {
        if let Some(c) = colours.get(v as usize) {
            for d in 0..3 {
                sum[d] += c[d] as u64;
            }
            n += 1;
        }
    }
    if n == 0 {
        return DEFAULT_COLOUR;
    }
    sum.map(|s| ((s + n / 2) / n) as u8)
}

// ---------------------------------------------------------------------------------------------
// Reading: what the readers take from the vertex and face elements
// ---------------------------------------------------------------------------------------------

/// Slot numbers in a record's decoded values.
const X: usize = 0;
const Y: usize = 1;
const Z: usize = 2;
const RED: usize = 3;
const GREEN: usize = 4;
const BLUE: usize = 5;
const LABEL: usize = 6;
const INSTANCE: usize = 7;
const SLOTS: usize = 8;

/// The names under which tools store each slot's property.
const NAMES: [&[&str]; SLOTS] = [
    &["x"],
    &["y"],
    &["z"],
    &["red", "r", "diffuse_red"],
    &["green", "g", "diffuse_green"],
    &["blue", "b", "diffuse_blue"],
    &["label"],
    &["instance"],
];

/// For each property of an element: which slot its value goes to (`None`: skipped).
type SlotMap = Vec<Option<usize>>;

/// Where the wanted properties of an element are and of which type.
fn find_slots(
    element: &Element,
    slots: &[usize],
    source: &Path,
) -> Result<(SlotMap, [Option<Scalar>; SLOTS])> {
    let mut map = vec![None; element.properties.len()];
    let mut types = [None; SLOTS];
    for &slot in slots {
        let found = element
            .properties
            .iter()
            .position(|p| NAMES[slot].contains(&p.name.as_str()));
        if let Some(i) = found {
            match element.properties[i].kind {
                Kind::Scalar(ty) => {
                    map[i] = Some(slot);
                    types[slot] = Some(ty);
                }
                Kind::List { .. } => {
                    return Err(format_error(
                        source,
                        &format!("header line {}", element.properties[i].line),
                        format!(
                            "property {} of element {} is a list; expected a scalar",
                            element.properties[i].name, element.name
                        ),
                    ))
                }
            }
        }
    }
    Ok((map, types))
}

/// Which colour channels an element has, all three or none.
fn colour_types(
    types: &[Option<Scalar>; SLOTS],
    element: &Element,
    source: &Path,
) -> Result<Option<[Scalar; 3]>> {
    match (types[RED], types[GREEN], types[BLUE]) {
        (Some(r), Some(g), Some(b)) => Ok(Some([r, g, b])),
        (None, None, None) => Ok(None),
        _ => Err(format_error(
            source,
            "header",
            format!(
                "element {} has only some of the colour properties red, green, blue; \
                 expected all three or none",
                element.name
            ),
        )),
    }
}

/// What a reader takes from one element: where each wanted property's value goes and which
/// of the optional attributes the element has.
struct Wanted {
    slots: SlotMap,
    colour: Option<[Scalar; 3]>,
    label: bool,
    instance: bool,
}

impl Wanted {
    fn new(element: &Element, slots: &[usize], source: &Path) -> Result<Self> {
        let (slots, types) = find_slots(element, slots, source)?;
        Ok(Self {
            slots,
            colour: colour_types(&types, element, source)?,
            label: types[LABEL].is_some(),
            instance: types[INSTANCE].is_some(),
        })
    }

    /// What the readers take from the vertex element, which must have x, y and z.
    fn vertex(element: &Element, source: &Path) -> Result<Self> {
        let all = [X, Y, Z, RED, GREEN, BLUE, LABEL, INSTANCE];
        let (_, types) = find_slots(element, &all, source)?;
        for (slot, axis) in [(X, "x"), (Y, "y"), (Z, "z")] {
            if types[slot].is_none() {
                return Err(format_error(
                    source,
                    "header",
                    format!("element vertex has no property {axis}; expected x, y and z"),
                ));
            }
        }
        Self::new(element, &all, source)
    }

    fn position(&self, s: &[f64; SLOTS]) -> Result<[f32; 3], String> {
        let p = [s[X] as f32, s[Y] as f32, s[Z] as f32];
        for (x, axis) in p.iter().zip(["x", "y", "z"]) {
            if !x.is_finite() {
                return Err(format!("{axis} is {x}; expected a finite coordinate"));
            }
        }
        Ok(p)
    }

    fn colour(&self, s: &[f64; SLOTS]) -> Result<Option<[u8; 3]>, String> {
        colour_of(self.colour, s)
    }

    fn label(&self, s: &[f64; SLOTS]) -> Result<Option<Category>, String> {
        self.label.then(|| label_of(s[LABEL])).transpose()
    }

    fn instance(&self, s: &[f64; SLOTS]) -> Result<Option<u32>, String> {
        self.instance.then(|| instance_of(s[INSTANCE])).transpose()
    }
}

/// The index of the face element's list of vertex indices.
fn face_list(element: &Element, source: &Path) -> Result<usize> {
    let list = element
        .properties
        .iter()
        .position(|p| p.name == "vertex_indices" || p.name == "vertex_index")
        .ok_or_else(|| {
            format_error(
                source,
                "header",
                "element face has no property vertex_indices; expected \
                 `property list uchar int vertex_indices`"
                    .to_string(),
            )
        })?;
    if let Kind::Scalar(_) = element.properties[list].kind {
        return Err(format_error(
            source,
            &format!("header line {}", element.properties[list].line),
            format!(
                "property {} of element face is a scalar; expected a list",
                element.properties[list].name
            ),
        ));
    }
    Ok(list)
}

fn colour_of(types: Option<[Scalar; 3]>, s: &[f64; SLOTS]) -> Result<Option<[u8; 3]>, String> {
    let Some(types) = types else {
        return Ok(None);
    };
    let mut c = [0u8; 3];
    for (k, (slot, name)) in [(RED, "red"), (GREEN, "green"), (BLUE, "blue")]
        .into_iter()
        .enumerate()
    {
        c[k] = channel(s[slot], types[k]).map_err(|m| format!("{name} {m}"))?;
    }
    Ok(Some(c))
}

/// One colour channel as 0–255: floats are taken as 0–1 (Open3D writes them so), 16-bit
/// integers as 0–65535, other integers as 0–255.
fn channel(v: f64, ty: Scalar) -> Result<u8, String> {
    if v.is_nan() {
        return Err("is NaN; expected a colour value".to_string());
    }
    let scaled = match ty {
        Scalar::F32 | Scalar::F64 => (v * 255.0).round().clamp(0.0, 255.0),
        Scalar::U16 | Scalar::I16 => (v / 257.0).round(),
        _ => v,
    };
    if !(0.0..=255.0).contains(&scaled) {
        return Err(format!("{v} is out of range; expected 0 to 255"));
    }
    Ok(scaled as u8)
}

fn label_of(v: f64) -> Result<Category, String> {
    if v.fract() == 0.0 && (0.0..=255.0).contains(&v) {
        if let Some(c) = Category::from_index(v as u8) {
            return Ok(c);
        }
    }
    Err(format!(
        "label {v} is not an mpcat40 index; expected an integer from 0 to 41"
    ))
}

fn instance_of(v: f64) -> Result<u32, String> {
    if v.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&v) {
        Ok(v as u32)
    } else {
        Err(format!(
            "instance {v} is not an instance id; expected an integer from 0 to {}",
            u32::MAX
        ))
    }
}

// ---------------------------------------------------------------------------------------------
// Reading: the header
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::I8 => "char",
            Self::U8 => "uchar",
            Self::I16 => "short",
            Self::U16 => "ushort",
            Self::I32 => "int",
            Self::U32 => "uint",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Self::F32 | Self::F64)
    }

    /// The integer range of the type, for checking ASCII values.
    fn range(self) -> (i64, i64) {
        match self {
            Self::I8 => (i8::MIN as i64, i8::MAX as i64),
            Self::U8 => (0, u8::MAX as i64),
            Self::I16 => (i16::MIN as i64, i16::MAX as i64),
            Self::U16 => (0, u16::MAX as i64),
            Self::I32 => (i32::MIN as i64, i32::MAX as i64),
            Self::U32 | Self::F32 | Self::F64 => (0, u32::MAX as i64),
        }
    }

    /// Reads a value from the start of `b`, which holds at least [`Scalar::size`] bytes.
    #[inline(always)]
    fn read(self, b: &[u8], big_endian: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:literal) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big_endian {
                    <$t>::from_be_bytes(a) as f64
                } else {
                    <$t>::from_le_bytes(a) as f64
                }
            }};
        }
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => get!(i16, 2),
            Self::U16 => get!(u16, 2),
            Self::I32 => get!(i32, 4),
            Self::U32 => get!(u32, 4),
            Self::F32 => get!(f32, 4),
            Self::F64 => get!(f64, 8),
        }
    }

    /// Parses an ASCII token as a value of this type.
    fn parse_token(self, token: &str) -> Result<f64, String> {
        match self {
            // Parsed as f32 directly: going through f64 could round twice.
            Self::F32 => token.parse::<f32>().map(f64::from),
            Self::F64 => token.parse::<f64>(),
            _ => {
                let v: i64 = token.parse().map_err(|_| {
                    format!("{token:?} is not an integer; expected a {}", self.name())
                })?;
                let (lo, hi) = self.range();
                if v < lo || v > hi {
                    return Err(format!("{v} does not fit a {} ({lo} to {hi})", self.name()));
                }
                return Ok(v as f64);
            }
        }
        .map_err(|_| format!("{token:?} is not a number; expected a {}", self.name()))
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: Kind,
    /// The header line that declares it, for errors.
    line: usize,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

impl Element {
    /// The record size when every property is a scalar.
    fn fixed_stride(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(ty) => Some(ty.size()),
                Kind::List { .. } => None,
            })
            .sum()
    }

    /// The fewest bytes one binary record can take (a list takes at least its count).
    fn min_record_size(&self) -> usize {
        self.properties
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(ty) => ty.size(),
                Kind::List { count, .. } => count.size(),
            })
            .sum()
    }
}

struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Where the body starts.
    body_start: usize,
    /// How many lines the header has (ASCII body lines are numbered after them).
    lines: usize,
}

impl Header {
    fn element(&self, name: &str) -> Option<usize> {
        self.elements.iter().position(|e| e.name == name)
    }

    fn parse(bytes: &[u8], source: &Path) -> Result<Self> {
        let magic_ok = bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n");
        if !magic_ok {
            let shown = &bytes[..bytes.len().min(16)];
            return Err(format_error(
                source,
                "header line 1",
                if bytes.is_empty() {
                    "the file is empty; expected a PLY file starting with \"ply\"".to_string()
                } else {
                    format!(
                        "starts with {:?}; expected a PLY file starting with the line \"ply\"",
                        String::from_utf8_lossy(shown)
                    )
                },
            ));
        }
        let mut format = None;
        let mut elements: Vec<Element> = Vec::new();
        let mut pos = 0;
        let mut number = 0;
        loop {
            let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
                return Err(format_error(
                    source,
                    "header",
                    "no `end_header` line: the header never ends (truncated file?)".to_string(),
                ));
            };
            let raw = &bytes[pos..pos + len];
            pos += len + 1;
            number += 1;
            let at = || format!("header line {number}");
            let line = std::str::from_utf8(raw)
                .map_err(|_| {
                    format_error(
                        source,
                        &at(),
                        "is not text; expected a header line".to_string(),
                    )
                })?
                .trim();
            let mut words = line.split_ascii_whitespace();
            let keyword = words.next().unwrap_or("");
            match keyword {
                "" => {}
                "ply" if number == 1 => {}
                "comment" | "obj_info" => {}
                "format" => {
                    let name = words.next().unwrap_or("");
                    format = Some(match name {
                        "ascii" => Format::Ascii,
                        "binary_little_endian" => Format::BinaryLittleEndian,
                        "binary_big_endian" => Format::BinaryBigEndian,
                        _ => {
                            return Err(format_error(
                                source,
                                &at(),
                                format!(
                                    "unknown format {name:?}; expected ascii, \
                                     binary_little_endian or binary_big_endian"
                                ),
                            ))
                        }
                    });
                }
                "element" => {
                    let (Some(name), Some(count)) = (words.next(), words.next()) else {
                        return Err(format_error(
                            source,
                            &at(),
                            format!("{line:?}; expected `element NAME COUNT`"),
                        ));
                    };
                    let count = count.parse::<usize>().map_err(|_| {
                        format_error(
                            source,
                            &at(),
                            format!("element {name} has count {count:?}; expected a whole number"),
                        )
                    })?;
                    elements.push(Element {
                        name: name.to_string(),
                        count,
                        properties: Vec::new(),
                    });
                }
                "property" => {
                    let Some(element) = elements.last_mut() else {
                        return Err(format_error(
                            source,
                            &at(),
                            "a property before any element; expected `element NAME COUNT` first"
                                .to_string(),
                        ));
                    };
                    let words: Vec<&str> = words.collect();
                    let scalar = |name: &str| {
                        Scalar::parse(name).ok_or_else(|| {
                            format_error(
                                source,
                                &at(),
                                format!(
                                    "unknown type {name:?}; expected char, uchar, short, ushort, \
                                     int, uint, float, double or int8 … float64"
                                ),
                            )
                        })
                    };
                    let (kind, name) = match words.as_slice() {
                        ["list", count, item, name] => {
                            let count = scalar(count)?;
                            if count.is_float() {
                                return Err(format_error(
                                    source,
                                    &at(),
                                    format!(
                                        "list {name} has count type {}; expected an integer type",
                                        count.name()
                                    ),
                                ));
                            }
                            (
                                Kind::List {
                                    count,
                                    item: scalar(item)?,
                                },
                                *name,
                            )
                        }
                        [ty, name] if *ty != "list" => (Kind::Scalar(scalar(ty)?), *name),
                        _ => {
                            return Err(format_error(
                                source,
                                &at(),
                                format!(
                                    "{line:?}; expected `property TYPE NAME` or \
                                     `property list COUNT_TYPE ITEM_TYPE NAME`"
                                ),
                            ))
                        }
                    };
                    if element.properties.iter().any(|p| p.name == name) {
                        return Err(format_error(
                            source,
                            &at(),
                            format!("element {} declares property {name} twice", element.name),
                        ));
                    }
                    element.properties.push(Property {
                        name: name.to_string(),
                        kind,
                        line: number,
                    });
                }
                "end_header" => break,
                _ => {
                    return Err(format_error(
                        source,
                        &at(),
                        format!(
                            "unknown keyword {keyword:?}; expected format, element, property, \
                             comment, obj_info or end_header"
                        ),
                    ))
                }
            }
        }
        let format = format.ok_or_else(|| {
            format_error(
                source,
                "header",
                "no `format` line; expected e.g. `format binary_little_endian 1.0`".to_string(),
            )
        })?;
        Ok(Self {
            format,
            elements,
            body_start: pos,
            lines: number,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Reading: the body
// ---------------------------------------------------------------------------------------------

/// A cursor over the body, binary or text.
struct Body<'a> {
    source: &'a Path,
    kind: BodyKind<'a>,
}

enum BodyKind<'a> {
    Binary {
        data: &'a [u8],
        pos: usize,
        big_endian: bool,
    },
    Ascii {
        /// The text not yet read.
        rest: &'a str,
        /// The file line number of the last line taken.
        line: usize,
    },
}

impl<'a> Body<'a> {
    fn new(bytes: &'a [u8], header: &Header, source: &'a Path) -> Result<Self> {
        let data = &bytes[header.body_start..];
        let kind = match header.format {
            Format::Ascii => {
                let text = std::str::from_utf8(data).map_err(|e| {
                    let line = header.lines
                        + 1
                        + data[..e.valid_up_to()]
                            .iter()
                            .filter(|&&b| b == b'\n')
                            .count();
                    format_error(
                        source,
                        &format!("line {line}"),
                        "is not text; expected ASCII numbers (is the format line wrong?)"
                            .to_string(),
                    )
                })?;
                BodyKind::Ascii {
                    rest: text,
                    line: header.lines,
                }
            }
            Format::BinaryLittleEndian | Format::BinaryBigEndian => BodyKind::Binary {
                data,
                pos: 0,
                big_endian: header.format == Format::BinaryBigEndian,
            },
        };
        Ok(Self { source, kind })
    }

    /// How many records to reserve room for: the header's count, but no more than the bytes
    /// left could hold, so that a lying header cannot make us allocate without bound.
    fn capacity_hint(&self, element: &Element) -> usize {
        let left = match &self.kind {
            BodyKind::Binary { data, pos, .. } => {
                (data.len() - pos) / element.min_record_size().max(1)
            }
            // Every ASCII record takes at least two bytes.
            BodyKind::Ascii { rest, .. } => rest.len() / 2,
        };
        element.count.min(left)
    }

    fn skip(&mut self, element: &Element) -> Result<()> {
        let none = vec![None; element.properties.len()];
        self.decode(element, &none, None, |_, _| Ok(()))
    }

    /// Decodes every record of `element`, giving `on_record` the values of the properties
    /// that `slots` maps and the items of the list property `list`.
    fn decode<F>(
        &mut self,
        element: &Element,
        slots: &[Option<usize>],
        list: Option<usize>,
        mut on_record: F,
    ) -> Result<()>
    where
        F: FnMut(&[f64; SLOTS], &[f64]) -> Result<(), String>,
    {
        // Records without properties take no room, and no reader wants them (vertices need
        // x, y, z; faces need their list): skip them without counting to their count.
        if element.properties.is_empty() {
            return Ok(());
        }
        let source = self.source;
        let name = &element.name;
        let mut values = [0.0f64; SLOTS];
        let mut items: Vec<f64> = Vec::new();
        match &mut self.kind {
            BodyKind::Binary {
                data,
                pos,
                big_endian,
            } => {
                let big = *big_endian;
                let left = data.len() - *pos;
                let truncated = |record: usize, have: usize| {
                    format_error(
                        source,
                        &format!("{name} {record}"),
                        format!(
                            "the file ends inside this record ({have} bytes left); the header \
                             promises {} {name} records (truncated file?)",
                            element.count
                        ),
                    )
                };
                if let Some(stride) = element.fixed_stride() {
                    // Fixed-stride fast path: every record has the same size, so the whole
                    // element is one slice cut into records.
                    let total = element.count.checked_mul(stride).filter(|&t| t <= left);
                    let Some(total) = total else {
                        let whole = left.checked_div(stride).unwrap_or(0);
                        return Err(truncated(whole, left - whole * stride));
                    };
                    let wanted: Vec<(usize, Scalar, usize)> = element
                        .properties
                        .iter()
                        .zip(slots)
                        .scan(0, |offset, (p, slot)| {
                            let here = *offset;
                            let Kind::Scalar(ty) = p.kind else {
                                return None;
                            };
                            *offset += ty.size();
                            Some(slot.map(|s| (here, ty, s)))
                        })
                        .flatten()
                        .collect();
                    let records = &data[*pos..*pos + total];
                    for (i, record) in records.chunks_exact(stride).enumerate() {
                        for &(offset, ty, slot) in &wanted {
                            values[slot] = ty.read(&record[offset..], big);
                        }
                        on_record(&values, &items).map_err(|message| {
                            format_error(source, &format!("{name} {i}"), message)
                        })?;
                    }
                    *pos += total;
                    return Ok(());
                }
                // General path: records with lists differ in size.
                let min = element.min_record_size();
                if element.count.checked_mul(min).is_none_or(|t| t > left) {
                    let whole = left / min.max(1);
                    return Err(truncated(whole.min(element.count), left - whole * min));
                }
                for i in 0..element.count {
                    let start = *pos;
                    let record = BinaryRecord {
                        element,
                        slots,
                        list,
                        big_endian: big,
                    };
                    match record.read(data, pos, &mut values, &mut items) {
                        Ok(()) => {}
                        Err(None) => return Err(truncated(i, data.len() - start)),
                        Err(Some(message)) => {
                            return Err(format_error(source, &format!("{name} {i}"), message))
                        }
                    }
                    on_record(&values, &items)
                        .map_err(|message| format_error(source, &format!("{name} {i}"), message))?;
                }
                Ok(())
            }
            BodyKind::Ascii { rest, line } => {
                for i in 0..element.count {
                    let text = loop {
                        if rest.is_empty() {
                            return Err(format_error(
                                source,
                                &format!("{name} {i}"),
                                format!(
                                    "the file ends before this record; the header promises {} \
                                     {name} records (truncated file?)",
                                    element.count
                                ),
                            ));
                        }
                        let (text, after) = rest.split_once('\n').unwrap_or((rest, ""));
                        *rest = after;
                        *line += 1;
                        if !text.trim().is_empty() {
                            break text;
                        }
                    };
                    // The record name is built only on error: this loop runs per point.
                    let line = *line;
                    let at = |m| format_error(source, &format!("{name} {i} (line {line})"), m);
                    parse_ascii_record(text, element, slots, list, &mut values, &mut items)
                        .map_err(at)?;
                    on_record(&values, &items).map_err(at)?;
                }
                Ok(())
            }
        }
    }
}

/// How to read one binary record of an element whose records differ in size.
struct BinaryRecord<'a> {
    element: &'a Element,
    slots: &'a [Option<usize>],
    list: Option<usize>,
    big_endian: bool,
}

impl BinaryRecord<'_> {
    /// Reads the record at `*pos` into the wanted slots and list items and moves `*pos` past
    /// it. Fails with `None` when the data ends inside the record, else with a message.
    fn read(
        &self,
        data: &[u8],
        pos: &mut usize,
        values: &mut [f64; SLOTS],
        items: &mut Vec<f64>,
    ) -> Result<(), Option<String>> {
        let big = self.big_endian;
        let properties = self.element.properties.iter().zip(self.slots);
        for (index, (p, slot)) in properties.enumerate() {
            match p.kind {
                Kind::Scalar(ty) => {
                    let bytes = data.get(*pos..*pos + ty.size()).ok_or(None)?;
                    if let Some(s) = slot {
                        values[*s] = ty.read(bytes, big);
                    }
                    *pos += ty.size();
                }
                Kind::List { count, item } => {
                    let bytes = data.get(*pos..*pos + count.size()).ok_or(None)?;
                    let n = count.read(bytes, big);
                    *pos += count.size();
                    if n < 0.0 {
                        return Err(Some(format!(
                            "list {} has {n} items; expected a count of 0 or more",
                            p.name
                        )));
                    }
                    let len = (n as usize).checked_mul(item.size()).ok_or(None)?;
                    let end = pos.checked_add(len).ok_or(None)?;
                    let bytes = data.get(*pos..end).ok_or(None)?;
                    if self.list == Some(index) {
                        items.clear();
                        items.extend(bytes.chunks_exact(item.size()).map(|b| item.read(b, big)));
                    }
                    *pos += len;
                }
            }
        }
        Ok(())
    }
}

/// Parses one ASCII record (one line) into the wanted slots and list items.
fn parse_ascii_record(
    text: &str,
    element: &Element,
    slots: &[Option<usize>],
    list: Option<usize>,
    values: &mut [f64; SLOTS],
    items: &mut Vec<f64>,
) -> Result<(), String> {
    let mut tokens = text.split_ascii_whitespace();
    let mut taken = 0usize;
    let mut next = |what: &str| {
        taken += 1;
        tokens.next().ok_or_else(|| {
            format!(
                "too few values: the line ends before value {taken} ({what}); the header \
                 declares {}",
                describe(element)
            )
        })
    };
    for (index, (p, slot)) in element.properties.iter().zip(slots).enumerate() {
        match p.kind {
            Kind::Scalar(ty) => {
                let v = ty
                    .parse_token(next(&p.name)?)
                    .map_err(|m| format!("property {}: {m}", p.name))?;
                if let Some(s) = slot {
                    values[*s] = v;
                }
            }
            Kind::List { count, item } => {
                let n = count
                    .parse_token(next(&p.name)?)
                    .map_err(|m| format!("list {} count: {m}", p.name))?;
                if n < 0.0 {
                    return Err(format!(
                        "list {} has {n} items; expected a count of 0 or more",
                        p.name
                    ));
                }
                let keep = list == Some(index);
                if keep {
                    items.clear();
                }
                for _ in 0..n as usize {
                    let v = item
                        .parse_token(next(&p.name)?)
                        .map_err(|m| format!("list {}: {m}", p.name))?;
                    if keep {
                        items.push(v);
                    }
                }
            }
        }
    }
    if let Some(extra) = tokens.next() {
        return Err(format!(
            "too many values: {extra:?} after the last property; the header declares {}",
            describe(element)
        ));
    }
    Ok(())
}

/// The properties of an element, for errors about records that do not match them.
fn describe(element: &Element) -> String {
    let names: Vec<String> = element
        .properties
        .iter()
        .map(|p| match p.kind {
            Kind::Scalar(ty) => format!("{} {}", ty.name(), p.name),
            Kind::List { .. } => format!("list {}", p.name),
        })
        .collect();
    format!(
        "{} per {} ({})",
        names.len(),
        element.name,
        names.join(", ")
    )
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

    fn src() -> &'static Path {
        Path::new("test.ply")
    }

    fn cat(i: u8) -> Category {
        Category::from_index(i).unwrap()
    }

    fn sample_cloud() -> PointCloud {
        let mut c = PointCloud::new();
        // Values whose decimal forms are long, tiny, huge or signed zero: all must survive.
        let odd = [
            0.1f32,
            -0.0,
            1e-30,
            f32::MIN_POSITIVE / 8.0,
            f32::MAX,
            -123456.79,
            std::f32::consts::PI,
        ];
        for (k, &x) in odd.iter().enumerate() {
            let k8 = k as u8;
            c.push(
                [x, -x * 0.5, k as f32 + 0.3],
                [k8 * 30, 255 - k8, 7],
                cat(k8 * 6),
                k as u32 * 1_000_003,
            );
        }
        c.push([1.0, 2.0, 3.0], [0, 0, 0], Category::UNLABELED, u32::MAX);
        c
    }

    fn sample_mesh() -> TriMesh {
        TriMesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.1],
                [0.0, 1.0, -2.5e-7],
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            categories: vec![Category::FLOOR, cat(5)],
            instances: vec![0, 42],
            colours: vec![[10, 20, 30], [200, 100, 0]],
        }
    }

    fn bits(c: &PointCloud) -> Vec<[u32; 3]> {
        c.positions.iter().map(|p| p.map(f32::to_bits)).collect()
    }

    fn err(result: Result<impl std::fmt::Debug>) -> String {
        match result {
            Ok(v) => panic!("expected an error, got {v:?}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn point_clouds_round_trip_bit_exactly_in_both_encodings() {
        let cloud = sample_cloud();
        for encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
            let bytes = point_cloud_to_bytes(&cloud, encoding).unwrap();
            let back = point_cloud_from_bytes(&bytes, src()).unwrap();
            assert_eq!(bits(&back), bits(&cloud), "{encoding:?}");
            assert_eq!(back.colours, cloud.colours);
            assert_eq!(back.labels, cloud.labels);
            assert_eq!(back.instances, cloud.instances);
        }
        // Binary records are exactly the documented 20 bytes.
        let bytes = point_cloud_to_bytes(&cloud, PlyEncoding::BinaryLittleEndian).unwrap();
        let header_end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        assert_eq!(bytes.len() - header_end, cloud.len() * 20);
    }

    #[test]
    fn meshes_round_trip_in_both_encodings() {
        let mesh = sample_mesh();
        for encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
            let bytes = mesh_to_bytes(&mesh, encoding).unwrap();
            let back = mesh_from_bytes(&bytes, src()).unwrap();
            assert_eq!(back, mesh, "{encoding:?}");
        }
    }

    #[test]
    fn files_are_written_and_read_back() {
        let dir = std::env::temp_dir().join(format!("spatialnav-ply-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cloud_path = dir.join("cloud.ply");
        write_point_cloud(&cloud_path, &sample_cloud(), PlyEncoding::Ascii).unwrap();
        assert_eq!(
            read_point_cloud(&cloud_path).unwrap().len(),
            sample_cloud().len()
        );
        let mesh_path = dir.join("mesh.ply");
        write_mesh(&mesh_path, &sample_mesh(), PlyEncoding::BinaryLittleEndian).unwrap();
        assert_eq!(read_mesh(&mesh_path).unwrap(), sample_mesh());
        // A mesh file read as a point cloud gives its vertices.
        assert_eq!(read_point_cloud(&mesh_path).unwrap().len(), 4);
        std::fs::remove_dir_all(&dir).unwrap();
        let missing = err(read_mesh(&dir.join("nope.ply")));
        assert!(
            missing.contains("nope.ply") && missing.contains("cannot read"),
            "{missing}"
        );
    }

    #[test]
    fn writers_refuse_inconsistent_data() {
        let mut cloud = sample_cloud();
        cloud.labels.pop();
        assert!(err(point_cloud_to_bytes(&cloud, PlyEncoding::Ascii)).contains("labels"));
        let mut mesh = sample_mesh();
        mesh.triangles[1][2] = 9;
        assert!(err(mesh_to_bytes(&mesh, PlyEncoding::Ascii)).contains("vertex"));
    }

    /// A big-endian file in the style of other tools: sized type names, properties out of
    /// order, extra properties, an unknown element with a list before the vertices, comments.
    fn foreign_big_endian() -> Vec<u8> {
        let mut b = b"ply\r\nformat binary_big_endian 1.0\ncomment made by hand\nobj_info test\n\
            element camera 2\nproperty list uint8 float32 params\nproperty int16 id\n\
            element vertex 3\nproperty uint16 instance\nproperty float64 z\nproperty float32 x\n\
            property float32 nx\nproperty float32 y\nproperty uint8 label\n\
            element face 1\nproperty int8 flags\nproperty list uint32 uint16 vertex_index\n\
            property float red\nproperty float green\nproperty float blue\n\
            end_header\n"
            .to_vec();
        // camera: a 2-item list and a 3-item list.
        b.push(2);
        b.extend(1.5f32.to_be_bytes());
        b.extend(2.5f32.to_be_bytes());
        b.extend(7i16.to_be_bytes());
        b.push(3);
        for _ in 0..3 {
            b.extend(9f32.to_be_bytes());
        }
        b.extend((-1i16).to_be_bytes());
        for (k, (x, y, z)) in [(0.0f32, 0.0f32, 1.0f64), (1.0, 0.0, 1.0), (1.0, 1.0, 1.0)]
            .into_iter()
            .enumerate()
        {
            b.extend((k as u16 * 300).to_be_bytes());
            b.extend(z.to_be_bytes());
            b.extend(x.to_be_bytes());
            b.extend(0.5f32.to_be_bytes());
            b.extend(y.to_be_bytes());
            b.push(k as u8 + 1);
        }
        // One face: flags, 3 indices, float colour.
        b.push(0xff);
        b.extend(3u32.to_be_bytes());
        for k in [2u16, 1, 0] {
            b.extend(k.to_be_bytes());
        }
        for c in [1.0f32, 0.5, 0.0] {
            b.extend(c.to_be_bytes());
        }
        b
    }

    #[test]
    fn foreign_big_endian_files_are_read() {
        let bytes = foreign_big_endian();
        let cloud = point_cloud_from_bytes(&bytes, src()).unwrap();
        assert_eq!(
            cloud.positions,
            vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0]]
        );
        assert_eq!(cloud.instances, vec![0, 300, 600]);
        assert_eq!(cloud.labels, vec![cat(1), cat(2), cat(3)]);
        assert_eq!(cloud.colours, vec![DEFAULT_COLOUR; 3]);
        let mesh = mesh_from_bytes(&bytes, src()).unwrap();
        assert_eq!(mesh.triangles, vec![[2, 1, 0]]);
        assert_eq!(mesh.colours, vec![[255, 128, 0]]);
        assert_eq!(mesh.categories, vec![Category::UNLABELED]);
        assert_eq!(mesh.instances, vec![0]);
    }

    #[test]
    fn polygons_are_fanned_and_take_vertex_colours() {
        let text = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n\
            property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
            element face 1\nproperty list uchar uint vertex_indices\nproperty uchar label\n\
            property uint instance\nend_header\n\
            0 0 0 0 0 0\n1 0 0 10 10 10\n\n2 1 0 20 20 20\r\n1 2 0 30 30 30\n0 1 0 40 40 41\n\
            5 0 1 2 3 4 5 77\n";
        let mesh = mesh_from_bytes(text.as_bytes(), src()).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
        assert_eq!(mesh.categories, vec![cat(5); 3]);
        assert_eq!(mesh.instances, vec![77; 3]);
        // (0 + 10 + 20 + 30 + 40) / 5 = 20, and (0 + 10 + 20 + 30 + 41) / 5 = 20.2 → 20.
        assert_eq!(mesh.colours, vec![[20, 20, 20]; 3]);
        mesh.validate().unwrap();
    }

    #[test]
    fn faces_may_come_before_their_vertices() {
        let text =
            "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n\
            element vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
            property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n\
            3 0 1 2\n0 0 0 90 0 0\n1 0 0 0 90 0\n0 1 0 0 0 90\n";
        let mesh = mesh_from_bytes(text.as_bytes(), src()).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
        assert_eq!(mesh.colours, vec![[30, 30, 30]]);
        assert_eq!(mesh.positions[2], [0.0, 1.0, 0.0]);
    }

    #[test]
    fn missing_attributes_get_defaults() {
        let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\n\
            property double y\nproperty double z\nend_header\n1 2 3\n";
        let cloud = point_cloud_from_bytes(text.as_bytes(), src()).unwrap();
        assert_eq!(cloud.positions, vec![[1.0, 2.0, 3.0]]);
        assert_eq!(cloud.colours, vec![DEFAULT_COLOUR]);
        assert_eq!(cloud.labels, vec![Category::UNLABELED]);
        assert_eq!(cloud.instances, vec![0]);
        // An empty file of no vertices is an empty cloud and an empty mesh.
        let empty = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n\
            property float y\nproperty float z\nend_header\n";
        assert!(point_cloud_from_bytes(empty.as_bytes(), src())
            .unwrap()
            .is_empty());
        assert!(mesh_from_bytes(empty.as_bytes(), src()).unwrap().is_empty());
    }

    fn cloud_text(body: &str) -> String {
        format!(
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
             property float z\nproperty uchar label\nend_header\n{body}\n"
        )
    }

    #[test]
    fn malformed_files_are_refused_with_a_reason() {
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (b"".to_vec(), "empty"),
            (b"solid cube\nfacet normal".to_vec(), "expected a PLY file"),
            (
                b"ply\nformat binary_middle_endian 1.0\nend_header\n".to_vec(),
                "unknown format \"binary_middle_endian\"",
            ),
            (b"ply\nformat ascii 1.0\nelement vertex 1\n".to_vec(), "end_header"),
            (
                b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n"
                    .to_vec(),
                "unknown type \"float128\"",
            ),
            (
                b"ply\nformat ascii 1.0\nproperty float x\nend_header\n".to_vec(),
                "before any element",
            ),
            (
                b"ply\nelement vertex 0\nproperty float x\nend_header\n".to_vec(),
                "no `format` line",
            ),
            (
                b"ply\nformat ascii 1.0\nelement vertex many\nend_header\n".to_vec(),
                "count \"many\"",
            ),
            (
                b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n"
                    .to_vec(),
                "no property z",
            ),
            (cloud_text("1 2").into_bytes(), "too few values"),
            (cloud_text("1 2 3 4 5").into_bytes(), "too many values"),
            (cloud_text("1 two 3 4").into_bytes(), "\"two\" is not a number"),
            (cloud_text("1 2 3 4.5").into_bytes(), "\"4.5\" is not an integer"),
            (cloud_text("1 2 3 300").into_bytes(), "300 does not fit a uchar"),
            (cloud_text("1 2 3 42").into_bytes(), "label 42 is not an mpcat40 index"),
            (cloud_text("1 nan 3 4").into_bytes(), "y is NaN"),
            (cloud_text("").into_bytes(), "ends before this record"),
        ];
        for (bytes, expected) in cases {
            let message = err(point_cloud_from_bytes(&bytes, src()));
            eprintln!("{message}");
            assert!(
                message.contains(expected) && message.contains("test.ply"),
                "{:?}: {message}",
                String::from_utf8_lossy(&bytes)
            );
        }
        // Errors name the record.
        let message = err(point_cloud_from_bytes(
            cloud_text("1 2 3 99").as_bytes(),
            src(),
        ));
        assert!(message.contains("vertex 0 (line 9)"), "{message}");
    }

    #[test]
    fn malformed_meshes_are_refused_with_a_reason() {
        let mesh = sample_mesh();
        let ascii = String::from_utf8(mesh_to_bytes(&mesh, PlyEncoding::Ascii).unwrap()).unwrap();
        let out_of_range = ascii.replace("3 0 2 3 ", "3 0 2 4 ");
        let message = err(mesh_from_bytes(out_of_range.as_bytes(), src()));
        assert!(
            message.contains("face 1") && message.contains("vertex index 4 is out of range"),
            "{message}"
        );
        let two = ascii.replace("3 0 2 3 200", "2 0 2 200");
        let message = err(mesh_from_bytes(two.as_bytes(), src()));
        assert!(message.contains("a face needs at least 3"), "{message}");
        let bad_label = ascii.replace("200 100 0 5 42", "200 100 0 250 42");
        let message = err(mesh_from_bytes(bad_label.as_bytes(), src()));
        assert!(
            message.contains("face 1") && message.contains("label 250"),
            "{message}"
        );

        let points =
            "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
            property float z\nend_header\n0 0 0\n1 1 1\n";
        let message = err(mesh_from_bytes(points.as_bytes(), src()));
        assert!(message.contains("2 vertices but no faces"), "{message}");

        let binary = mesh_to_bytes(&mesh, PlyEncoding::BinaryLittleEndian).unwrap();
        let message = err(mesh_from_bytes(&binary[..binary.len() - 3], src()));
        assert!(
            message.contains("face 1") && message.contains("truncated"),
            "{message}"
        );
        let message = err(mesh_from_bytes(&binary[..binary.len() - 50], src()));
        assert!(message.contains("truncated"), "{message}");
    }

    #[test]
    fn empty_elements_of_any_count_are_skipped() {
        for format in ["ascii", "binary_little_endian"] {
            let text = format!(
                "ply\nformat {format} 1.0\nelement nothing 18446744073709551615\n\
                 element vertex 0\nproperty float x\nproperty float y\nproperty float z\n\
                 end_header\n"
            );
            assert!(point_cloud_from_bytes(text.as_bytes(), src())
                .unwrap()
                .is_empty());
        }
    }

    #[test]
    fn a_lying_header_does_not_allocate_its_count() {
        let text = "ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\n\
            property float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
        let message = err(point_cloud_from_bytes(text.as_bytes(), src()));
        assert!(
            message.contains("vertex 0") && message.contains("truncated"),
            "{message}"
        );
        let text = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n\
            property float x\nproperty float y\nproperty float z\n\
            element face 4000000000\nproperty list uint uint vertex_indices\nend_header\n";
        let mut bytes = text.as_bytes().to_vec();
        bytes.extend([0u8; 36]);
        bytes.extend(u32::MAX.to_le_bytes());
        let message = err(mesh_from_bytes(&bytes, src()));
        assert!(message.contains("truncated"), "{message}");
    }

    #[test]
    fn no_truncation_or_corruption_panics() {
        let files = [
            point_cloud_to_bytes(&sample_cloud(), PlyEncoding::Ascii).unwrap(),
            point_cloud_to_bytes(&sample_cloud(), PlyEncoding::BinaryLittleEndian).unwrap(),
            mesh_to_bytes(&sample_mesh(), PlyEncoding::Ascii).unwrap(),
            mesh_to_bytes(&sample_mesh(), PlyEncoding::BinaryLittleEndian).unwrap(),
            foreign_big_endian(),
        ];
        for file in &files {
            for len in 0..file.len() {
                let _ = point_cloud_from_bytes(&file[..len], src());
                let _ = mesh_from_bytes(&file[..len], src());
            }
            // Every byte set to a few values, in turn.
            for i in 0..file.len() {
                for v in [0u8, 0xff, b'9', b' ', b'\n'] {
                    let mut f = file.clone();
                    f[i] = v;
                    let _ = point_cloud_from_bytes(&f, src());
                    let _ = mesh_from_bytes(&f, src());
                }
            }
        }
    }
}
