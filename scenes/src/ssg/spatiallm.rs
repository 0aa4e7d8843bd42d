//! SpatialLM layouts: the `.txt` files that SpatialLM (the 3-D point-cloud language model
//! the SpatialNav paper fine-tuned for object detection) writes, read into typed walls,
//! doors, windows and object boxes, and the boxes turned into scene-graph objects.
//!
//! # The format
//!
//! One entity per line, written by `to_language_string` in SpatialLM's
//! `spatiallm/layout/entity.py` (field lists from the comments there and from
//! `code_template.txt`, the reference code given to the model in its prompt):
//!
//! ```text
//! wall_0=Wall(ax,ay,az,bx,by,bz,height,thickness)
//! door_0=Door(wall_id,position_x,position_y,position_z,width,height)
//! window_0=Window(wall_id,position_x,position_y,position_z,width,height)
//! bbox_0=Bbox(class,position_x,position_y,position_z,angle_z,scale_x,scale_y,scale_z)
//! ```
//!
//! where `wall_id` is written `wall_<id>`, for example
//! `door_1=Door(wall_6,3.14,1.18,1.13,0.92,2.12)` and
//! `bbox_4=Bbox(coffee_table,-6.31,3.14,5.30,-1.5708,1.1875,0.84375,0.9375)`. The numbers
//! are plain decimal floats (Python's `str(float)`).
//!
//! # Meaning of the numbers
//!
//! - **Frame and units.** z is up and the unit is the metre: "input point clouds are
//!   considered axis-aligned where the z-axis is the up axis" (SpatialLM `README.md`) and
//!   "the value 1 refer to 1 meter in the real world" (`EXAMPLE.md`). `inference.py` shifts
//!   the cloud to positive coordinates for the model and translates the layout back by the
//!   cloud's minimum (`layout.translate(min_extent)`), so the layout is in the frame of the
//!   input point cloud. A cloud exported from a spatialnav scene is in the world frame, and
//!   so are the layouts SpatialLM returns for it: no conversion is applied here.
//! - **Boxes.** `(position_x, position_y, position_z)` is the box's **centre** and
//!   `scale_x/y/z` its **full** size along its own axes: `eval.py` builds
//!   `BBox3D(position…, scale_x, scale_y, scale_z, euler_angles=[0, 0, angle_z],
//!   is_center=True)`, and `visualize.py` draws `Boxes3D(centers=center,
//!   half_sizes=0.5 * scale)` rotated by `Rotation.from_rotvec([0, 0, angle_z])`
//!   (`Layout.to_boxes` in `layout/layout.py`). `angle_z` is in radians about +z,
//!   counter-clockwise seen from above: it turns the box's x axis (the one `scale_x`
//!   measures) from +x towards +y, which is [`Obb::upright`]'s `yaw`. The model's
//!   quantisation range for it is ±2π (`NORMALIZATION_PRESET["angle"] = (-6.2832, 6.2832)`).
//!   SpatialLM's reader takes the absolute value of each scale (`Bbox.__post_init__`); so
//!   does this one. Zero sizes occur in real output (a carpet with `scale_z` 0.0 at floor
//!   height); they are kept, and give a degenerate box.
//! - **Walls.** `(ax, ay, az)` and `(bx, by, bz)` are the two ends of the wall's bottom
//!   edge and `height` rises from them: `Layout.to_boxes` centres the wall at
//!   `(a + b)/2 + (0, 0, height/2)` with size `(|b − a|, thickness, height)`, and `eval.py`'s
//!   corners are `a, b, b + height·z, a + height·z`. `thickness` is often 0.0.
//! - **Doors and windows.** `position` is the centre of the opening, `width` runs along the
//!   wall it belongs to and `height` up: `eval.py` spans `position ± width/2` along the wall
//!   direction and `± height/2` in z; the opening takes its wall's direction and thickness.
//!
//! Sources, read through the code index: `spatiallm/layout/entity.py`,
//! `spatiallm/layout/layout.py`, `eval.py`, `code_template.txt`, `EXAMPLE.md` of
//! github.com/manycore-research/SpatialLM (as carried unchanged by its fork
//! `whu-pzhang/SpatialLM`), and that repository's `README.md`, `inference.py` and
//! `visualize.py`; a layout SpatialLM-Llama-1B produced for a Replica room, published in a
//! third-party demo, confirms the centre convention (a 0.8125 m sofa centred 0.40 m above
//! walls whose `az` is the floor).
//!
//! # Reading
//!
//! SpatialLM's own reader (`Layout.from_str`) skips any line it cannot parse and any door or
//! window whose wall was not declared on an earlier line. This one is strict about syntax
//! and lenient about references:
//!
//! - blank lines and lines starting with `#` are skipped (SpatialLM writes neither);
//! - a line that is not `<kind>_<id>=<Kind>(<fields>)` with a known kind (`wall`, `door`,
//!   `window`, `bbox`), the constructor of that kind, the right number of fields, numbers that
//!   parse and are finite, non-negative wall and opening sizes, and an id not used before by
//!   the same kind is a [`SceneError::Format`] naming the file, the line (`line 7`) and the
//!   field, and quoting the line;
//! - a door or window naming a wall that the file does not have is kept;
//!   [`SpatialLmLayout::wall`] finds the wall of an opening, and
//!   [`SpatialLmLayout::opening_obb`] gives `None` for such an opening.
//!
//! # Classes
//!
//! SpatialLM 1.1 detects the 59 object classes of [`SPATIALLM_CLASSES`] (the `--category`
//! choices of its `inference.py`, the `spatiallm59` label set of its benchmark). Each maps to
//! an mpcat40 [`Category`] by the table there; [`SPATIALLM_ALIASES`] adds names its
//! benchmark and fine-tunes use (`cabinet`, `dresser`, ScanNet's classes). Names are matched
//! case-insensitively with blanks read as `_` (`eval.py` itself swaps the two). A class in
//! neither table is not guessed: [`SpatialLmLayout::to_ssg_objects`] leaves its boxes out and
//! lists its name.

use std::path::Path;

use crate::category::Category;
use crate::error::{Result, SceneError};
use crate::geometry::Obb;
use crate::ssg::SsgObject;

/// SpatialLM's object classes and the mpcat40 category each becomes.
///
/// The first column is SpatialLM 1.1's vocabulary, in the order of `inference.py`'s
/// `--category` choices. The second is the mpcat40 name, chosen as Matterport3D labels the
/// same things where its annotations show it (`pillow` → `cushion`, `nightstand` →
/// `chest_of_drawers`, `desk` → `table`, `range hood` → `objects`, `microwave` and
/// `refrigerator` → `appliances`, `chandelier` → `lighting`) and as this crate's procedural
/// houses do otherwise (`wardrobe` → `furniture`, `sideboard` and TV stands → `cabinet`,
/// `clothes rack` → `clothes`, `washing machine` → `appliances`). Judgement calls, for want
/// of a Matterport3D label: a `carpet` is `floor` (mpcat40 has no rug class; the
/// NYU-40 "floor mat" it descends from is floor covering), a `wall_decoration` is a
/// `picture`, a `computer` is a `tv_monitor` (its display), a `bar` is a `counter`, a
/// (folding) `screen` is `furniture`, and SpatialLM's furniture groups
/// (`*_combination`) take the category of their main piece.
pub const SPATIALLM_CLASSES: [(&str, &str); 59] = [
    ("sofa", "sofa"),
    ("chair", "chair"),
    ("dining_chair", "chair"),
    ("bar_chair", "chair"),
    ("stool", "stool"),
    ("bed", "bed"),
    ("pillow", "cushion"),
    ("wardrobe", "furniture"),
    ("nightstand", "chest_of_drawers"),
    ("tv_cabinet", "cabinet"),
    ("wine_cabinet", "cabinet"),
    ("bathroom_cabinet", "cabinet"),
    ("shoe_cabinet", "cabinet"),
    ("entrance_cabinet", "cabinet"),
    ("decorative_cabinet", "cabinet"),
    ("washing_cabinet", "cabinet"),
    ("wall_cabinet", "cabinet"),
    ("sideboard", "cabinet"),
    ("cupboard", "cabinet"),
    ("coffee_table", "table"),
    ("dining_table", "table"),
    ("side_table", "table"),
    ("dressing_table", "table"),
    ("desk", "table"),
    ("integrated_stove", "appliances"),
    ("gas_stove", "appliances"),
    ("range_hood", "objects"),
    ("micro-wave_oven", "appliances"),
    ("sink", "sink"),
    ("stove", "appliances"),
    ("refrigerator", "appliances"),
    ("hand_sink", "sink"),
    ("shower", "shower"),
    ("shower_room", "shower"),
    ("toilet", "toilet"),
    ("tub", "bathtub"),
    ("illumination", "lighting"),
    ("chandelier", "lighting"),
    ("floor-standing_lamp", "lighting"),
    ("wall_decoration", "picture"),
    ("painting", "picture"),
    ("curtain", "curtain"),
    ("carpet", "floor"),
    ("plants", "plant"),
    ("potted_bonsai", "plant"),
    ("tv", "tv_monitor"),
    ("computer", "tv_monitor"),
    ("air_conditioner", "appliances"),
    ("washing_machine", "appliances"),
    ("clothes_rack", "clothes"),
    ("mirror", "mirror"),
    ("bookcase", "shelving"),
    ("cushion", "cushion"),
    ("bar", "counter"),
    ("screen", "furniture"),
    ("combination_sofa", "sofa"),
    ("dining_table_combination", "table"),
    ("leisure_table_and_chair_combination", "table"),
    ("multifunctional_combination_bed", "bed"),
];

/// Class names outside SpatialLM 1.1's vocabulary that its evaluation and fine-tunes use, and
/// their mpcat40 categories: `cabinet` and `dresser` from the `spatiallm20` benchmark classes
/// of `eval.py`, and the ScanNet classes (`table`, `counter`, `bookshelf`, `picture`,
/// `otherfurniture`, …) that ScanNet-fine-tuned SpatialLM models emit.
pub const SPATIALLM_ALIASES: [(&str, &str); 15] = [
    ("cabinet", "cabinet"),
    ("dresser", "chest_of_drawers"),
    ("table", "table"),
    ("counter", "counter"),
    ("bookshelf", "shelving"),
    ("picture", "picture"),
    ("bathtub", "bathtub"),
    ("shower_curtain", "curtain"),
    ("lamp", "lighting"),
    ("plant", "plant"),
    ("television", "tv_monitor"),
    ("otherfurniture", "furniture"),
    ("door", "door"),
    ("window", "window"),
    ("rug", "floor"),
];

/// The mpcat40 category of a SpatialLM class name (case-insensitive, blanks read as `_`),
/// by [`SPATIALLM_CLASSES`] and then [`SPATIALLM_ALIASES`]; `None` for any other name.
pub fn spatiallm_category(class: &str) -> Option<Category> {
    let name = class.trim().to_lowercase().replace(' ', "_");
    SPATIALLM_CLASSES
        .iter()
        .chain(SPATIALLM_ALIASES.iter())
        .find(|(c, _)| *c == name)
        .and_then(|(_, mpcat40)| Category::from_name(mpcat40))
}

/// A wall: a vertical rectangle standing on the segment from `start` to `end`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialLmWall {
    /// The id of `wall_<id>`.
    pub id: u32,
    /// One end of the bottom edge (`ax, ay, az`), in metres.
    pub start: [f64; 3],
    /// The other end of the bottom edge (`bx, by, bz`), in metres.
    pub end: [f64; 3],
    /// How far the wall rises above its bottom edge, in metres.
    pub height: f64,
    /// Its thickness in metres (SpatialLM often gives 0).
    pub thickness: f64,
}

impl SpatialLmWall {
    /// The wall as a box, as SpatialLM's `Layout.to_boxes` draws it: centred over the middle
    /// of its bottom edge, its first axis along the wall, half-extents half its length,
    /// thickness and height.
    pub fn obb(&self) -> Obb {
        let d = [
            self.end[0] - self.start[0],
            self.end[1] - self.start[1],
            self.end[2] - self.start[2],
        ];
        let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let center = [
            (self.start[0] + self.end[0]) / 2.0,
            (self.start[1] + self.end[1]) / 2.0,
            (self.start[2] + self.end[2]) / 2.0 + self.height / 2.0,
        ];
        Obb::upright(
            center,
            self.yaw(),
            [length / 2.0, self.thickness / 2.0, self.height / 2.0],
        )
    }

    /// The direction of the wall from `start` to `end`, as a yaw about z (radians,
    /// counter-clockwise from +x).
    pub fn yaw(&self) -> f64 {
        (self.end[1] - self.start[1]).atan2(self.end[0] - self.start[0])
    }
}

/// A door or a window: an opening in a wall.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialLmOpening {
    /// The id of `door_<id>` or `window_<id>`.
    pub id: u32,
    /// The id of the wall it is in (`wall_<id>`; the file need not declare that wall).
    pub wall: u32,
    /// The centre of the opening (`position_x, position_y, position_z`), in metres.
    pub center: [f64; 3],
    /// Its width along the wall, in metres.
    pub width: f64,
    /// Its height, in metres.
    pub height: f64,
}

/// An object's box.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialLmBox {
    /// The id of `bbox_<id>`.
    pub id: u32,
    /// The class name as written (see [`spatiallm_category`]).
    pub class: String,
    /// The centre (`position_x, position_y, position_z`), in metres.
    pub center: [f64; 3],
    /// The turn about +z in radians, counter-clockwise seen from above (`angle_z`).
    pub angle_z: f64,
    /// The full size along the box's own x, y and z (`scale_x, scale_y, scale_z`), in
    /// metres, made non-negative as SpatialLM's reader does.
    pub scale: [f64; 3],
}

impl SpatialLmBox {
    /// The box as an upright [`Obb`]: turned by `angle_z`, half-extents half the scale.
    pub fn obb(&self) -> Obb {
        Obb::upright(self.center, self.angle_z, self.scale.map(|s| s / 2.0))
    }

    /// The mpcat40 category of its class, if the class is known ([`spatiallm_category`]).
    pub fn category(&self) -> Option<Category> {
        spatiallm_category(&self.class)
    }
}

/// A SpatialLM layout: everything one `.txt` file holds, in file order per kind.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpatialLmLayout {
    /// The object boxes (`bbox_<id>=Bbox(…)`).
    pub objects: Vec<SpatialLmBox>,
    /// The walls (`wall_<id>=Wall(…)`).
    pub walls: Vec<SpatialLmWall>,
    /// The doors (`door_<id>=Door(…)`).
    pub doors: Vec<SpatialLmOpening>,
    /// The windows (`window_<id>=Window(…)`).
    pub windows: Vec<SpatialLmOpening>,
}

/// The entity kinds of a layout line, with the constructor name and the field names the
/// SpatialLM sources use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Wall,
    Door,
    Window,
    Bbox,
}

impl Kind {
    fn of_label(label: &str) -> Option<Self> {
        match label {
            "wall" => Some(Self::Wall),
            "door" => Some(Self::Door),
            "window" => Some(Self::Window),
            "bbox" => Some(Self::Bbox),
            _ => None,
        }
    }

    fn constructor(self) -> &'static str {
        match self {
            Self::Wall => "Wall",
            Self::Door => "Door",
            Self::Window => "Window",
            Self::Bbox => "Bbox",
        }
    }

    fn fields(self) -> &'static [&'static str] {
        match self {
            Self::Wall => &["ax", "ay", "az", "bx", "by", "bz", "height", "thickness"],
            Self::Door | Self::Window => &[
                "wall_id",
                "position_x",
                "position_y",
                "position_z",
                "width",
                "height",
            ],
            Self::Bbox => &[
                "class",
                "position_x",
                "position_y",
                "position_z",
                "angle_z",
                "scale_x",
                "scale_y",
                "scale_z",
            ],
        }
    }
}

/// One line being parsed: where it is, for errors.
struct Line<'a> {
    path: &'a Path,
    number: usize,
    text: &'a str,
}

impl Line<'_> {
    fn error(&self, message: String) -> SceneError {
        const SHOWN: usize = 160;
        let quoted = if self.text.chars().count() > SHOWN {
            let head: String = self.text.chars().take(SHOWN).collect();
            format!("{head:?}…")
        } else {
            format!("{:?}", self.text)
        };
        SceneError::Format {
            path: self.path.to_path_buf(),
            record: format!("line {}", self.number),
            message: format!("{message}, in {quoted}"),
        }
    }

    /// A field that must be a finite number.
    fn number(&self, kind: Kind, index: usize, value: &str) -> Result<f64> {
        let name = kind.fields()[index];
        let ctor = kind.constructor();
        let v: f64 = value.parse().map_err(|_| {
            self.error(format!(
                "field {} ({name}) of {ctor} is {value:?}, not a number",
                index + 1
            ))
        })?;
        if !v.is_finite() {
            return Err(self.error(format!(
                "field {} ({name}) of {ctor} is {value:?}; expected a finite number",
                index + 1
            )));
        }
        Ok(v)
    }

    /// A field that must be a finite number of at least 0 (a size).
    fn size(&self, kind: Kind, index: usize, value: &str) -> Result<f64> {
        let v = self.number(kind, index, value)?;
        if v < 0.0 {
            return Err(self.error(format!(
                "field {} ({}) of {} is {value:?}; expected a size of at least 0",
                index + 1,
                kind.fields()[index],
                kind.constructor()
            )));
        }
        Ok(v)
    }

    fn point(&self, kind: Kind, first: usize, fields: &[&str]) -> Result<[f64; 3]> {
        Ok([
            self.number(kind, first, fields[first])?,
            self.number(kind, first + 1, fields[first + 1])?,
            self.number(kind, first + 2, fields[first + 2])?,
        ])
    }
}

impl SpatialLmLayout {
    /// Reads a SpatialLM layout `.txt` file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a layout file; `source` names it in errors. See the
    /// [module documentation](self) for the format and what counts as malformed.
    pub fn parse(text: &str, source: &Path) -> Result<Self> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut layout = Self::default();
        for (i, raw) in text.lines().enumerate() {
            let trimmed = raw.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            let line = Line {
                path: source,
                number: i + 1,
                text: trimmed,
            };
            layout.parse_line(&line)?;
        }
        Ok(layout)
    }

    fn parse_line(&mut self, line: &Line) -> Result<()> {
        const SHAPE: &str =
            "expected `<kind>_<id>=<Kind>(<fields>)` with kind wall, door, window or bbox";
        let Some((label, value)) = line.text.split_once('=') else {
            return Err(line.error(format!("no `=`; {SHAPE}")));
        };
        let label = label.trim();
        let Some((kind_name, id)) = label.split_once('_') else {
            return Err(line.error(format!("entity {label:?} has no `_<id>`; {SHAPE}")));
        };
        let kind = Kind::of_label(kind_name).ok_or_else(|| {
            line.error(format!(
                "unknown entity {kind_name:?} (expected wall, door, window or bbox)"
            ))
        })?;
        let id: u32 = id.parse().map_err(|_| {
            line.error(format!(
                "entity {label:?}: the id {id:?} is not a non-negative integer"
            ))
        })?;
        let ctor = kind.constructor();
        let inner = value
            .trim()
            .strip_prefix(ctor)
            .map(str::trim_start)
            .and_then(|v| v.strip_prefix('('))
            .and_then(|v| v.strip_suffix(')'))
            .ok_or_else(|| {
                line.error(format!(
                    "{label} must be written `{label}={ctor}(…)` (a {kind_name} entity), \
                     found {:?}",
                    value.trim()
                ))
            })?;
        let fields: Vec<&str> = inner.split(',').map(str::trim).collect();
        let names = kind.fields();
        if fields.len() != names.len() {
            return Err(line.error(format!(
                "{ctor} has {} fields, expected {} ({})",
                fields.len(),
                names.len(),
                names.join(",")
            )));
        }
        let duplicate = match kind {
            Kind::Wall => self.walls.iter().any(|w| w.id == id),
            Kind::Door => self.doors.iter().any(|d| d.id == id),
            Kind::Window => self.windows.iter().any(|w| w.id == id),
            Kind::Bbox => self.objects.iter().any(|b| b.id == id),
        };
        if duplicate {
            return Err(line.error(format!("a second {label} (ids are unique per kind)")));
        }
        match kind {
            Kind::Wall => self.walls.push(SpatialLmWall {
                id,
                start: line.point(kind, 0, &fields)?,
                end: line.point(kind, 3, &fields)?,
                height: line.size(kind, 6, fields[6])?,
                thickness: line.size(kind, 7, fields[7])?,
            }),
            Kind::Door | Kind::Window => {
                let wall = fields[0]
                    .strip_prefix("wall_")
                    .and_then(|w| w.parse::<u32>().ok())
                    .ok_or_else(|| {
                        line.error(format!(
                            "field 1 (wall_id) of {ctor} is {:?}; expected `wall_<id>`",
                            fields[0]
                        ))
                    })?;
                let opening = SpatialLmOpening {
                    id,
                    wall,
                    center: line.point(kind, 1, &fields)?,
                    width: line.size(kind, 4, fields[4])?,
                    height: line.size(kind, 5, fields[5])?,
                };
                if kind == Kind::Door {
                    self.doors.push(opening);
                } else {
                    self.windows.push(opening);
                }
            }
            Kind::Bbox => {
                if fields[0].is_empty() {
                    return Err(line.error("field 1 (class) of Bbox is empty".into()));
                }
                let center = line.point(kind, 1, &fields)?;
                let angle_z = line.number(kind, 4, fields[4])?;
                let scale = [
                    line.number(kind, 5, fields[5])?.abs(),
                    line.number(kind, 6, fields[6])?.abs(),
                    line.number(kind, 7, fields[7])?.abs(),
                ];
                self.objects.push(SpatialLmBox {
                    id,
                    class: fields[0].to_string(),
                    center,
                    angle_z,
                    scale,
                });
            }
        }
        Ok(())
    }

    /// The wall with this id, if the layout has it.
    pub fn wall(&self, id: u32) -> Option<&SpatialLmWall> {
        self.walls.iter().find(|w| w.id == id)
    }

    /// A door or window as a box: centred on its position, turned like its wall, half-extents
    /// half its width, half the wall's thickness and half its height. `None` when the layout
    /// has no wall of that id.
    pub fn opening_obb(&self, opening: &SpatialLmOpening) -> Option<Obb> {
        let wall = self.wall(opening.wall)?;
        Some(Obb::upright(
            opening.center,
            wall.yaw(),
            [
                opening.width / 2.0,
                wall.thickness / 2.0,
                opening.height / 2.0,
            ],
        ))
    }

    /// The object boxes as scene-graph objects, in file order, and the class names that map
    /// to no category.
    ///
    /// Each box whose class [`spatiallm_category`] knows becomes an [`SsgObject`] with id
    /// `first_id`, `first_id + 1`, … (in that order, wrapping past `u32::MAX`), its
    /// category, confidence 1 (SpatialLM gives no score), no room (room assignment is the
    /// graph builder's business) and its upright box ([`SpatialLmBox::obb`]). Boxes of other
    /// classes are left out; their class names are returned once each, as written, in order
    /// of first appearance. Walls, doors and windows are not objects and are not included.
    pub fn to_ssg_objects(&self, first_id: u32) -> (Vec<SsgObject>, Vec<String>) {
        let mut objects = Vec::with_capacity(self.objects.len());
        let mut unmapped: Vec<String> = Vec::new();
        for b in &self.objects {
            match b.category() {
                Some(category) => {
                    objects.push(SsgObject {
                        id: first_id.wrapping_add(objects.len() as u32),
                        category,
                        confidence: 1.0,
                        room: None,
                        obb: b.obb(),
                        name: None,
                        seen_from: Vec::new(),
                    });
                }
                None => {
                    if !unmapped.contains(&b.class) {
                        unmapped.push(b.class.clone());
                    }
                }
            }
        }
        (objects, unmapped)
    }
}

/// SpatialLM's boxes as the object stage of [`crate::ssg::SsgBuilder`]: the layout was made
/// from the same cloud by SpatialLM, so the cloud itself is not looked at. Boxes whose class
/// has no mpcat40 category are left out ([`SpatialLmLayout::to_ssg_objects`] names them).
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialLmDetector {
    /// The layout.
    pub layout: SpatialLmLayout,
}

impl crate::ssg::objects::ObjectDetector for SpatialLmDetector {
    fn detect(&self, _cloud: &crate::ssg::voxels::VoxelCloud) -> Result<Vec<SsgObject>> {
        Ok(self.layout.to_ssg_objects(1).0)
    }
}
