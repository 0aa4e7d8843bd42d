//! Matterport3D's own `.house` files (`house_segmentations/<scan>.house`), read as
//! Matterport3D's `data_organization.md` describes them, and turned into [`GroundTruth`].
//!
//! A `.house` file is ASCII: a first line `ASCII 1.1`, then one record per line, fields
//! separated by blanks, the first field a letter naming the record type:
//!
//! ```text
//! H name label #images #panoramas #vertices #surfaces #segments #objects #categories #regions #portals #levels  0 0 0 0 0  xlo ylo zlo xhi yhi zhi  0 0 0 0 0
//! L level_index #regions label  px py pz  xlo ylo zlo xhi yhi zhi  0 0 0 0 0
//! R region_index level_index 0 0 label  px py pz  xlo ylo zlo xhi yhi zhi  height 0 0 0 0
//! P portal_index region0_index region1_index label  xlo ylo zlo xhi yhi zhi  0 0 0 0
//! S surface_index region_index 0 label  px py pz  nx ny nz  xlo ylo zlo xhi yhi zhi  0 0 0 0 0
//! V vertex_index surface_index label  px py pz  nx ny nz  0 0 0
//! P name panorama_index region_index 0  px py pz  0 0 0 0 0
//! I image_index panorama_index name camera_index yaw_index e00 … e33  i00 … i22  width height  px py pz  0 0 0 0 0
//! C category_index category_mapping_index category_mapping_name mpcat40_index mpcat40_name 0 0 0 0 0
//! O object_index region_index category_index  px py pz  a0x a0y a0z  a1x a1y a1z  r0 r1 r2  0 0 0 0 0 0 0 0
//! E segment_index object_index id area  px py pz  xlo ylo zlo xhi yhi zhi  0 0 0 0 0
//! ```
//!
//! `data_organization.md` lists five ignorable zeros after an R line's box; the files (and
//! habitat-sim's reader) put the region's `height` in the first of them, so that is read. A
//! region's extent is the prism of that height over the counter-clockwise polygon of its
//! surfaces' vertices. Portals and panoramas share the letter `P`; a P line with 14 fields is
//! a portal and one with 12 a panorama (for any other count the first field decides: a portal
//! index is an integer, a panorama name is a 32-digit hexadecimal id). Raw category names
//! write blanks as `#`; they are read with blanks. I (image) and E (segment) lines are checked
//! for their field count and otherwise skipped: ground truth needs neither cameras nor mesh
//! segments.
//!
//! [`House::read`] checks the syntax (every field, and the counts the H line declares);
//! [`House::ground_truth`] checks the references between records. Either way an error is a
//! [`SceneError::Format`] naming the file, the line (`line 12 (O)`) and the field.
//!
//! How records become ground truth:
//! - floors are the levels ordered by height: `z_min` is the bottom of the level's box,
//!   `z_max` the next floor's `z_min` (the top of the box for the highest), `ceiling` the
//!   median height of the level's regions (the box's height when it has none);
//! - rooms are the regions ordered by region index and numbered densely from 0
//!   ([`Mp3dGroundTruth::region_rooms`] holds the mapping); a room's polygon is the
//!   largest of its surfaces' polygons, made counter-clockwise, or the region's box when it
//!   has no surface with an area; its type is its one-letter label;
//! - doors are the portals between two regions, as [`DoorKind::Door`]: the segment joins the
//!   x-y corners of the portal's box, `z` is its bottom and `height` its height; a portal with
//!   region `-1` on a side joins no two rooms and is skipped;
//! - objects keep their box; their id is `object_index + 1` (0 means "no object" in a
//!   labelled mesh), their name the category's raw name and their category its mpcat40
//!   name; category `-1` (no category) is [`Category::UNLABELED`] named `"unlabeled"`.
//!   Structural categories (walls, floors, doors, …) are kept, as the file has them. An
//!   object of region `-1` goes to the room whose region box holds its centre (the smallest
//!   such), and is dropped, and listed in [`Mp3dGroundTruth::dropped_objects`], when none
//!   does;
//! - panoramas give the viewpoint → room map, region `-1` placed by the same containment rule
//!   (and left out when no box holds it).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::category::{Category, RoomType};
use crate::error::{Result, SceneError};
use crate::geometry::{polygon_area, Obb};
use crate::scene::{Door, DoorKind, Floor, GroundTruth, Room, SceneObject, GROUND_TRUTH_SCHEMA};

/// The first line of every `.house` file.
pub const HEADER: &str = "ASCII 1.1";

// Each record type's fields after its letter, as `data_organization.md` lists them.
const H: &str = "name label #images #panoramas #vertices #surfaces #segments #objects #categories #regions #portals #levels 0 0 0 0 0 xlo ylo zlo xhi yhi zhi 0 0 0 0 0";
const L: &str = "level_index #regions label px py pz xlo ylo zlo xhi yhi zhi 0 0 0 0 0";
const R: &str =
    "region_index level_index 0 0 label px py pz xlo ylo zlo xhi yhi zhi height 0 0 0 0";
const PORTAL: &str =
    "portal_index region0_index region1_index label xlo ylo zlo xhi yhi zhi 0 0 0 0";
const S: &str =
    "surface_index region_index 0 label px py pz nx ny nz xlo ylo zlo xhi yhi zhi 0 0 0 0 0";
const V: &str = "vertex_index surface_index label px py pz nx ny nz 0 0 0";
const PANORAMA: &str = "name panorama_index region_index 0 px py pz 0 0 0 0 0";
const I: &str = "image_index panorama_index name camera_index yaw_index e00 e01 e02 e03 e10 e11 e12 e13 e20 e21 e22 e23 e30 e31 e32 e33 i00 i01 i02 i10 i11 i12 i20 i21 i22 width height px py pz 0 0 0 0 0";
const C: &str = "category_index category_mapping_index category_mapping_name mpcat40_index mpcat40_name 0 0 0 0 0";
const O: &str = "object_index region_index category_index px py pz a0x a0y a0z a1x a1y a1z r0 r1 r2 0 0 0 0 0 0 0 0";
const E: &str = "segment_index object_index id area px py pz xlo ylo zlo xhi yhi zhi 0 0 0 0 0";

/// An L line: one level (storey).
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Where the record was read, as errors name it (`line 3 (L)`).
    pub record: String,
    /// The level index.
    pub index: usize,
    /// The level's label.
    pub label: String,
    /// A representative position.
    pub position: [f64; 3],
    /// The low corner of the level's box.
    pub lo: [f64; 3],
    /// The high corner of the level's box.
    pub hi: [f64; 3],
}

/// An R line: one region (room-like space).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Where the record was read, as errors name it.
    pub record: String,
    /// The region index.
    pub index: usize,
    /// The level it is on (`-1`: none).
    pub level: i64,
    /// The one-letter region label (see [`RoomType::from_label`]).
    pub label: String,
    /// A representative position.
    pub position: [f64; 3],
    /// The low corner of the region's box.
    pub lo: [f64; 3],
    /// The high corner of the region's box.
    pub hi: [f64; 3],
    /// The height of the region's prism above its floor.
    pub height: f64,
}

/// A P line with 14 fields: a portal (doorway) between two regions.
#[derive(Debug, Clone, PartialEq)]
pub struct Portal {
    /// Where the record was read, as errors name it.
    pub record: String,
    /// The portal index.
    pub index: usize,
    /// The two regions it joins (`-1`: none).
    pub regions: [i64; 2],
    /// The portal's label.
    pub label: String,
    /// The low corner of the portal's box.
    pub lo: [f64; 3],
    /// The high corner of the portal's box.
    pub hi: [f64; 3],
}

/// An S line: one floor surface of a region, outlined by its V lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Where the record was read, as errors name it.
    pub record: String,
    /// The surface index.
    pub index: usize,
    /// The region it belongs to (`-1`: none).
    pub region: i64,
    /// The surface's label.
    pub label: String,
    /// A representative position.
    pub position: [f64; 3],
    /// The surface normal.
    pub normal: [f64; 3],
    /// The low corner of the surface's box.
    pub lo: [f64; 3],
    /// The high corner of the surface's box.
    pub hi: [f64; 3],
}

/// A V line: one vertex of a surface's polygon.
#[derive(Debug, Clone, PartialEq)]
pub struct Vertex {
    /// Where the record was read, as errors name it.
    pub record: String,
    /// The vertex index.
    pub index: usize,
    /// The surface it belongs to (`-1`: none).
    pub surface: i64,
    /// The vertex's label.
    pub label: String,
    /// Its position.
    pub position: [f64; 3],
    /// The normal there.
    pub normal: [f64; 3],
}

/// A P line with 12 fields: a panorama, that is a viewpoint of the navigation graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Panorama {
    /// Where the record was read, as errors name it.
    pub record: String,
    /// The panorama's name: the viewpoint id of the Matterport3D navigation graphs.
    pub name: String,
    /// The panorama index.
    pub index: usize,
    /// The region it stands in (`-1`: none).
    pub region: i64,
    /// Its position.
    pub position: [f64; 3],
}

/// A C line: one object category, its raw name and its mpcat40 category.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectCategory {
    /// Where the record was read, as errors name it.
    pub record: String,
    /// The category index that O lines refer to.
    pub index: usize,
    /// The row of Matterport3D's `category_mapping.tsv`.
    pub mapping_index: i64,
    /// The raw category name, blanks restored (`kitchen cabinet`).
    pub mapping_name: String,
    /// The mpcat40 index.
    pub mpcat40_index: i64,
    /// The mpcat40 name (`cabinet`).
    pub mpcat40_name: String,
}

/// An O line: one object, an oriented box.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Where the record was read, as errors name it.
    pub record: String,
    /// The object index.
    pub index: usize,
    /// The region it stands in (`-1`: none).
    pub region: i64,
    /// Its category index (`-1`: none).
    pub category: i64,
    /// Its box.
    pub obb: Obb,
}

/// A `.house` file's records (I and E lines are not kept; see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct House {
    /// The file, named in errors.
    pub path: PathBuf,
    /// The scene id: the file's stem (`<scan>.house`).
    pub scene: String,
    /// The H line's name.
    pub name: String,
    /// The H line's label.
    pub label: String,
    /// The L lines.
    pub levels: Vec<Level>,
    /// The R lines.
    pub regions: Vec<Region>,
    /// The P lines that are portals.
    pub portals: Vec<Portal>,
    /// The S lines.
    pub surfaces: Vec<Surface>,
    /// The V lines.
    pub vertices: Vec<Vertex>,
    /// The P lines that are panoramas.
    pub panoramas: Vec<Panorama>,
    /// The C lines.
    pub categories: Vec<ObjectCategory>,
    /// The O lines.
    pub objects: Vec<Object>,
}

/// Ground truth made from Matterport3D records, with what the conversion decided.
#[derive(Debug, Clone, PartialEq)]
pub struct Mp3dGroundTruth {
    /// The ground truth.
    pub ground_truth: GroundTruth,
    /// Region index → room id (rooms are numbered densely in region-index order).
    pub region_rooms: BTreeMap<usize, usize>,
    /// Viewpoint (panorama) id → the room it stands in.
    pub viewpoint_rooms: BTreeMap<String, usize>,
    /// The indices of objects without a region that no region box holds: left out of the
    /// ground truth.
    pub dropped_objects: Vec<usize>,
}

/// One line split into fields, checked against its layout.
struct Line<'a> {
    path: &'a Path,
    record: String,
    names: Vec<&'static str>,
    fields: Vec<&'a str>,
}

impl<'a> Line<'a> {
    fn new(
        path: &'a Path,
        record: String,
        layout: &'static str,
        fields: Vec<&'a str>,
    ) -> Result<Self> {
        let line = Self {
            path,
            record,
            names: layout.split(' ').collect(),
            fields,
        };
        let (n, expected) = (line.fields.len(), line.names.len());
        if n < expected {
            return Err(line.error(format!(
                "truncated: {n} fields, expected {expected} ({layout}); {} is missing",
                line.field(n)
            )));
        }
        if n > expected {
            return Err(line.error(format!("{n} fields, expected {expected} ({layout})")));
        }
        Ok(line)
    }

    fn error(&self, message: String) -> SceneError {
        format_error(self.path, &self.record, message)
    }

    /// How errors name field `i` (0-based, after the letter).
    fn field(&self, i: usize) -> String {
        format!("field {} `{}`", i + 1, self.names[i])
    }

    fn text(&self, i: usize) -> String {
        self.fields[i].to_string()
    }

    fn int(&self, i: usize) -> Result<i64> {
        self.fields[i].parse().map_err(|_| {
            self.error(format!(
                "{}: expected an integer, found {:?}",
                self.field(i),
                self.fields[i]
            ))
        })
    }

    fn index(&self, i: usize) -> Result<usize> {
        let v = self.int(i)?;
        usize::try_from(v).map_err(|_| {
            self.error(format!(
                "{}: expected an index ≥ 0, found {v}",
                self.field(i)
            ))
        })
    }

    fn num(&self, i: usize) -> Result<f64> {
        match self.fields[i].parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(format!(
                "{}: expected a finite number, found {:?}",
                self.field(i),
                self.fields[i]
            ))),
        }
    }

    fn vec3(&self, i: usize) -> Result<[f64; 3]> {
        Ok([self.num(i)?, self.num(i + 1)?, self.num(i + 2)?])
    }
}

fn format_error(path: &Path, record: &str, message: String) -> SceneError {
    SceneError::Format {
        path: path.to_path_buf(),
        record: record.to_string(),
        message,
    }
}

impl House {
    /// Reads a `.house` file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a `.house` file; `path` names it in errors and gives the scene id.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, first)) if first.trim() == HEADER => {}
            first => {
                return Err(format_error(
                    path,
                    "line 1",
                    format!(
                        "expected the header {HEADER:?}, found {:?}",
                        first.map_or("", |(_, l)| l)
                    ),
                ))
            }
        }
        let mut house = House {
            path: path.to_path_buf(),
            scene: path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            name: String::new(),
            label: String::new(),
            levels: Vec::new(),
            regions: Vec::new(),
            portals: Vec::new(),
            surfaces: Vec::new(),
            vertices: Vec::new(),
            panoramas: Vec::new(),
            categories: Vec::new(),
            objects: Vec::new(),
        };
        // The H line's declared counts, checked once every line is read.
        let mut declared: Option<(String, [usize; 10])> = None;
        let (mut images, mut segments) = (0, 0);
        for (i, text) in lines {
            let mut fields = text.split_whitespace();
            let Some(kind) = fields.next() else { continue };
            let fields: Vec<&str> = fields.collect();
            let record = format!("line {} ({kind})", i + 1);
            let layout = match kind {
                "H" => H,
                "L" => L,
                "R" => R,
                "P" => match fields.len() {
                    14 => PORTAL,
                    12 => PANORAMA,
                    _ if fields.first().is_some_and(|f| f.parse::<i64>().is_ok()) => PORTAL,
                    _ => PANORAMA,
                },
                "S" => S,
                "V" => V,
                "I" => I,
                "C" => C,
                "O" => O,
                "E" => E,
                _ => {
                    return Err(format_error(
                        path,
                        &format!("line {}", i + 1),
                        format!(
                            "unknown record type {kind:?} (expected one of H L R P S V I C O E)"
                        ),
                    ))
                }
            };
            let l = Line::new(path, record, layout, fields)?;
            match kind {
                "H" => {
                    if declared.is_some() {
                        return Err(l.error("a second H line (a file describes one house)".into()));
                    }
                    house.name = l.text(0);
                    house.label = l.text(1);
                    let mut counts = [0; 10];
                    for (k, c) in counts.iter_mut().enumerate() {
                        *c = l.index(2 + k)?;
                    }
                    declared = Some((l.record.clone(), counts));
                }
                "L" => house.levels.push(Level {
                    index: l.index(0)?,
                    label: l.text(2),
                    position: l.vec3(3)?,
                    lo: l.vec3(6)?,
                    hi: l.vec3(9)?,
                    record: l.record,
                }),
                "R" => house.regions.push(Region {
                    index: l.index(0)?,
                    level: l.int(1)?,
                    label: l.text(4),
                    position: l.vec3(5)?,
                    lo: l.vec3(8)?,
                    hi: l.vec3(11)?,
                    height: l.num(14)?,
                    record: l.record,
                }),
                "P" if layout == PORTAL => house.portals.push(Portal {
                    index: l.index(0)?,
                    regions: [l.int(1)?, l.int(2)?],
                    label: l.text(3),
                    lo: l.vec3(4)?,
                    hi: l.vec3(7)?,
                    record: l.record,
                }),
                "P" => house.panoramas.push(Panorama {
                    name: l.text(0),
                    index: l.index(1)?,
                    region: l.int(2)?,
                    position: l.vec3(4)?,
                    record: l.record,
                }),
                "S" => house.surfaces.push(Surface {
                    index: l.index(0)?,
                    region: l.int(1)?,
                    label: l.text(3),
                    position: l.vec3(4)?,
                    normal: l.vec3(7)?,
                    lo: l.vec3(10)?,
                    hi: l.vec3(13)?,
                    record: l.record,
                }),
                "V" => house.vertices.push(Vertex {
                    index: l.index(0)?,
                    surface: l.int(1)?,
                    label: l.text(2),
                    position: l.vec3(3)?,
                    normal: l.vec3(6)?,
                    record: l.record,
                }),
                "C" => house.categories.push(ObjectCategory {
                    index: l.index(0)?,
                    mapping_index: l.int(1)?,
                    mapping_name: l.fields[2].replace('#', " "),
                    mpcat40_index: l.int(3)?,
                    mpcat40_name: l.text(4),
                    record: l.record,
                }),
                "O" => house.objects.push(Object {
                    index: l.index(0)?,
                    region: l.int(1)?,
                    category: l.int(2)?,
                    obb: Obb {
                        center: l.vec3(3)?,
                        axis0: l.vec3(6)?,
                        axis1: l.vec3(9)?,
                        radii: l.vec3(12)?,
                    },
                    record: l.record,
                }),
                "I" => images += 1,
                _ => segments += 1,
            }
        }
        let Some((record, counts)) = declared else {
            return Err(format_error(
                path,
                "H line",
                "missing (the file has no H record)".into(),
            ));
        };
        let found = [
            ("images", "I", images),
            ("panoramas", "P (panorama)", house.panoramas.len()),
            ("vertices", "V", house.vertices.len()),
            ("surfaces", "S", house.surfaces.len()),
            ("segments", "E", segments),
            ("objects", "O", house.objects.len()),
            ("categories", "C", house.categories.len()),
            ("regions", "R", house.regions.len()),
            ("portals", "P (portal)", house.portals.len()),
            ("levels", "L", house.levels.len()),
        ];
        for (&want, (what, letter, got)) in counts.iter().zip(found) {
            if want != got {
                return Err(format_error(
                    path,
                    &record,
                    format!("declares {want} {what} but the file has {got} {letter} lines"),
                ));
            }
        }
        Ok(house)
    }

    /// The ground truth of the house (see the module documentation for the rules), checking
    /// every reference between records.
    pub fn ground_truth(&self) -> Result<Mp3dGroundTruth> {
        let err = |record: &str, message: String| format_error(&self.path, record, message);

        // Levels → floors, lowest first.
        let levels = unique(
            &self.path,
            &self.levels,
            |l| (l.index, &l.record),
            "level_index",
        )?;
        let mut heights: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
        let regions = unique(
            &self.path,
            &self.regions,
            |r| (r.index, &r.record),
            "region_index",
        )?;
        for r in regions.values() {
            let level = usize::try_from(r.level)
                .ok()
                .filter(|l| levels.contains_key(l))
                .ok_or_else(|| {
                    err(
                        &r.record,
                        format!(
                            "`level_index` {} is not a level of this file (levels: {})",
                            r.level,
                            list(levels.keys())
                        ),
                    )
                })?;
            heights.entry(level).or_default().push(r.height);
        }
        let mut order: Vec<&Level> = levels.values().copied().collect();
        order.sort_by(|a, b| a.lo[2].total_cmp(&b.lo[2]).then(a.index.cmp(&b.index)));
        let floor_of: BTreeMap<usize, usize> = order
            .iter()
            .enumerate()
            .map(|(f, l)| (l.index, f))
            .collect();
        let floors = order
            .iter()
            .enumerate()
            .map(|(f, l)| Floor {
                index: f,
                z_min: l.lo[2],
                z_max: order.get(f + 1).map_or(l.hi[2], |next| next.lo[2]),
                ceiling: heights
                    .get_mut(&l.index)
                    .and_then(|h| median(h))
                    .unwrap_or(l.hi[2] - l.lo[2]),
            })
            .collect();

        // Regions → rooms, with the polygons of their surfaces.
        let region_rooms: BTreeMap<usize, usize> = regions
            .keys()
            .enumerate()
            .map(|(room, &r)| (r, room))
            .collect();
        let surfaces = unique(
            &self.path,
            &self.surfaces,
            |s| (s.index, &s.record),
            "surface_index",
        )?;
        let mut outlines: BTreeMap<usize, Vec<&Vertex>> = BTreeMap::new();
        for v in &self.vertices {
            let s = usize::try_from(v.surface)
                .ok()
                .filter(|s| surfaces.contains_key(s));
            let s = s.ok_or_else(|| {
                err(
                    &v.record,
                    format!(
                        "`surface_index` {} is not a surface of this file",
                        v.surface
                    ),
                )
            })?;
            outlines.entry(s).or_default().push(v);
        }
        let mut polygons: BTreeMap<usize, Vec<[f64; 2]>> = BTreeMap::new();
        for s in surfaces.values() {
            let region = self.region_ref(&region_rooms, s.region, &s.record, "region_index")?;
            let Some(region) = region else { continue };
            let mut vertices = outlines.remove(&s.index).unwrap_or_default();
            vertices.sort_by_key(|v| v.index);
            let polygon = ccw(vertices
                .iter()
                .map(|v| [v.position[0], v.position[1]])
                .collect());
            let best = polygons.entry(region).or_default();
            if polygon_area(&polygon) > polygon_area(best) {
                *best = polygon;
            }
        }
        let rooms = regions
            .values()
            .map(|r| {
                let room_type = label_type(&r.label).ok_or_else(|| {
                    err(
                        &r.record,
                        format!(
                            "`label` {:?} is not a Matterport3D region label (a letter such as `b` for bedroom, or `-`)",
                            r.label
                        ),
                    )
                })?;
                let id = region_rooms[&r.index];
                Ok(Room {
                    id,
                    floor: floor_of[&(r.level as usize)],
                    room_type,
                    polygon: polygons
                        .remove(&id)
                        .filter(|p| polygon_area(p) > 1e-9)
                        .unwrap_or_else(|| rectangle(r.lo, r.hi)),
                    open_to: Vec::new(),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        // The room whose region box holds a point, the smallest by footprint.
        let boxes: Vec<(usize, [f64; 3], [f64; 3])> = regions
            .values()
            .map(|r| (region_rooms[&r.index], r.lo, r.hi))
            .collect();
        let containing = |p: [f64; 3]| {
            boxes
                .iter()
                .filter(|(_, lo, hi)| (0..3).all(|d| lo[d] <= p[d] && p[d] <= hi[d]))
                .min_by(|a, b| footprint(a).total_cmp(&footprint(b)))
                .map(|b| b.0)
        };

        let mut doors = Vec::new();
        for p in &self.portals {
            let a = self.region_ref(&region_rooms, p.regions[0], &p.record, "region0_index")?;
            let b = self.region_ref(&region_rooms, p.regions[1], &p.record, "region1_index")?;
            if let (Some(a), Some(b)) = (a, b) {
                doors.push(Door {
                    kind: DoorKind::Door,
                    rooms: [a, b],
                    segment: [[p.lo[0], p.lo[1]], [p.hi[0], p.hi[1]]],
                    z: p.lo[2],
                    height: p.hi[2] - p.lo[2],
                });
            }
        }

        let categories = unique(
            &self.path,
            &self.categories,
            |c| (c.index, &c.record),
            "category_index",
        )?;
        let mut objects = Vec::new();
        let mut dropped_objects = Vec::new();
        for o in &self.objects {
            let (category, name) = match o.category {
                -1 => (Category::UNLABELED, Category::UNLABELED.name().to_string()),
                c => {
                    let c = usize::try_from(c).ok().and_then(|c| categories.get(&c));
                    let c = c.ok_or_else(|| {
                        err(
                            &o.record,
                            format!(
                                "`category_index` {} is not a category of this file (categories: {}, or -1 for none)",
                                o.category,
                                list(categories.keys())
                            ),
                        )
                    })?;
                    let category = Category::from_name(&c.mpcat40_name).ok_or_else(|| {
                        err(
                            &c.record,
                            format!(
                                "`mpcat40_name` {:?} is not an mpcat40 category",
                                c.mpcat40_name
                            ),
                        )
                    })?;
                    (category, c.mapping_name.clone())
                }
            };
            let room = match self.region_ref(&region_rooms, o.region, &o.record, "region_index")? {
                Some(room) => Some(room),
                None => containing(o.obb.center),
            };
            let Some(room) = room else {
                dropped_objects.push(o.index);
                continue;
            };
            let id = u32::try_from(o.index + 1).map_err(|_| {
                err(
                    &o.record,
                    format!("`object_index` {} is too large", o.index),
                )
            })?;
            objects.push(SceneObject {
                id,
                category,
                name,
                room,
                obb: o.obb,
            });
        }

        let mut viewpoint_rooms = BTreeMap::new();
        for p in &self.panoramas {
            let room = match self.region_ref(&region_rooms, p.region, &p.record, "region_index")? {
                Some(room) => Some(room),
                None => containing(p.position),
            };
            if let Some(room) = room {
                viewpoint_rooms.insert(p.name.clone(), room);
            }
        }

        Ok(Mp3dGroundTruth {
            ground_truth: GroundTruth {
                schema: GROUND_TRUTH_SCHEMA.to_string(),
                scene: self.scene.clone(),
                floors,
                rooms,
                doors,
                objects,
            },
            region_rooms,
            viewpoint_rooms,
            dropped_objects,
        })
    }

    /// The room of a region reference (the record's field `field`): `None` for `-1`, an
    /// error for a region the file does not have.
    fn region_ref(
        &self,
        region_rooms: &BTreeMap<usize, usize>,
        region: i64,
        record: &str,
        field: &str,
    ) -> Result<Option<usize>> {
        if region == -1 {
            return Ok(None);
        }
        usize::try_from(region)
            .ok()
            .and_then(|r| region_rooms.get(&r).copied())
            .map(Some)
            .ok_or_else(|| {
                format_error(
                    &self.path,
                    record,
                    format!(
                        "`{field}` {region} is not a region of this file (regions: {}, or -1 for none)",
                        list(region_rooms.keys())
                    ),
                )
            })
    }
}

/// Records by index, refusing an index given twice.
fn unique<'a, T>(
    path: &Path,
    records: &'a [T],
    key: impl Fn(&'a T) -> (usize, &'a String),
    field: &str,
) -> Result<BTreeMap<usize, &'a T>> {
    let mut by_index: BTreeMap<usize, &T> = BTreeMap::new();
    for r in records {
        let (index, record) = key(r);
        if let Some(first) = by_index.insert(index, r) {
            return Err(format_error(
                path,
                record,
                format!(
                    "`{field}` {index} is given twice (first on {})",
                    key(first).1
                ),
            ));
        }
    }
    Ok(by_index)
}

/// The indices a file declares, for an error message: a range when they run without gaps
/// from 0 (files with hundreds of categories stay readable).
fn list<'a>(keys: impl Iterator<Item = &'a usize>) -> String {
    let keys: Vec<usize> = keys.copied().collect();
    match keys.last() {
        None => "none".into(),
        Some(&last) if last + 1 == keys.len() && keys.len() > 2 => format!("0..={last}"),
        Some(_) => keys
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// The room type of a one-letter Matterport3D region label.
fn label_type(label: &str) -> Option<RoomType> {
    let mut chars = label.chars();
    match (chars.next(), chars.next()) {
        (Some(c), None) => RoomType::from_label(c),
        _ => None,
    }
}

/// The median of some values (`None` for none).
pub(crate) fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some((values[n / 2 - 1] + values[n / 2]) / 2.0),
    }
}

/// The x-y rectangle of a box, counter-clockwise.
fn rectangle(lo: [f64; 3], hi: [f64; 3]) -> Vec<[f64; 2]> {
    vec![
        [lo[0], lo[1]],
        [hi[0], lo[1]],
        [hi[0], hi[1]],
        [lo[0], hi[1]],
    ]
}

fn footprint((_, lo, hi): &(usize, [f64; 3], [f64; 3])) -> f64 {
    (hi[0] - lo[0]) * (hi[1] - lo[1])
}

/// A polygon without repeated consecutive vertices, counter-clockwise.
pub(crate) fn ccw(mut polygon: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    polygon.dedup();
    if polygon.len() > 1 && polygon.first() == polygon.last() {
        polygon.pop();
    }
    if polygon_area(&polygon) < 0.0 {
        polygon.reverse();
    }
    polygon
}
