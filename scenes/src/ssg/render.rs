//! Pictures of a spatial scene graph, in the drawing style of the house plans
//! ([`crate::house::topdown`]) and with the same kit ([`crate::draw`]): north (+y) up, east
//! (+x) to the right, metres to pixels at a fixed scale.
//!
//! - [`render_floor`] draws one floor of an [`Ssg`]: rooms filled by type with their outline
//!   and a label "type", "#id (confidence)" at the centroid; objects as the footprints of their
//!   boxes in their mpcat40 colour (boxes hanging high, such as ceiling lights, as outlines);
//!   the passages between rooms (a door as a short bar along the wall, an open connection as a
//!   dashed line between the two room centroids, stairs as a triangle pointing to the other
//!   floor); a title `<scene> floor k: N rooms, M objects`, a legend of what it marks
//!   (including what the `#id (confidence)` under a room's type means: its id and the
//!   confidence of its type, 0.00 for a room nothing seen could type), a scale bar and a
//!   north arrow. Labels go through the kit's
//!   [`LabelPlacer`](crate::draw::labels::LabelPlacer), off one another, the door bars, the
//!   open-connection lines and the stair marks.
//! - [`render_comparison`] overlays a predicted graph on the ground truth for one floor, for
//!   the SSG quality report: ground-truth outlines dashed grey, predicted rooms filled green
//!   when matched and red when not, ground-truth rooms nobody matched hatched orange, a legend
//!   and precision and recall in the title.
//!
//! [`floor_png`], [`comparison_png`] and [`write_floor_pngs`] encode the same pictures as PNG;
//! the `*_framed` variants also return the [`PlanFrame`] that maps world points to pixels, for
//! drawing on top of a picture (or testing one).

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use tiny_skia::{FillRule, Mask, PathBuilder, Pixmap, Transform};

use super::scene_graph::{ConnectionKind, Ssg, SsgObject, SsgRoom};
use crate::draw::canvas::{encode, new_pixmap, paint, stroke, Bounds, Canvas, Frame, FrameStyle};
use crate::draw::glyphs::{self, Anchor, Backdrop, ADVANCE, CAP_HEIGHT, LINE_HEIGHT};
use crate::draw::labels::{
    abbreviate, draw_object_label, label_point, LabelKind, LabelPlacer, PxBox,
};
use crate::draw::marks::{draw_legend, draw_north_arrow, draw_scale_bar, draw_title, Key, Legend};
use crate::draw::palette::{room_colour, DOOR_FRAME, HALO, INK, WALL};
use crate::error::{Result, SceneError};
use crate::geometry::point_segment_distance;
use crate::scene::{Floor, Room};

pub use crate::draw::palette::BACKGROUND;
/// The fill of a predicted room that has a match in the ground truth (comparison pictures).
pub const MATCHED_COLOUR: [u8; 3] = [44, 160, 44];
/// The fill of a predicted room with no match in the ground truth (comparison pictures).
pub const UNMATCHED_COLOUR: [u8; 3] = [214, 39, 40];
/// The hatching, outline and light fill of a ground-truth room that no prediction matched
/// (comparison pictures).
pub const MISSED_COLOUR: [u8; 3] = [255, 127, 14];
/// The dashed outline of a ground-truth room (comparison pictures).
pub const TRUTH_OUTLINE_COLOUR: [u8; 3] = [120, 120, 120];
/// The opacity (of 255) of the fill of predicted rooms in comparison pictures.
pub const PREDICTED_FILL_ALPHA: u8 = 110;
/// The opacity (of 255) of the light fill under the hatching of missed ground-truth rooms.
pub const MISSED_FILL_ALPHA: u8 = 45;
/// The opacity (of 255) of object footprints on floor pictures.
pub const OBJECT_FILL_ALPHA: u8 = 235;

/// Objects whose bottom is this high above their floor (ceiling lights, wall cabinets seen
/// from above) are drawn as outlines, so that what stands under them stays visible.
const HANGING_HEIGHT: f64 = 1.8;
/// The length of a door's bar (m), shortened to the wall it sits on.
const DOOR_BAR_LENGTH: f64 = 0.8;
const OPEN_LINE: [u8; 4] = [90, 90, 100, 255];
const STAIRS_MARK: [u8; 4] = [40, 40, 140, 255];
const ID_INK: [u8; 4] = [60, 60, 70, 255];
const LABEL_BOX: [u8; 4] = [255, 255, 255, 225];
const MISSED_INK: [u8; 4] = [170, 70, 0, 255];

/// How scene-graph pictures are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct SsgStyle {
    /// The scale of the plan (default 40 px per metre). Lowered automatically when the picture
    /// would exceed [`SsgStyle::max_side_px`].
    pub pixels_per_metre: f32,
    /// The white border around the plan, in pixels (default 32).
    pub margin_px: u32,
    /// The longest side a picture may have, in pixels (default 4096).
    pub max_side_px: u32,
    /// Write each room's label (default true): on floor pictures its type and
    /// "#id (confidence)", on comparisons its type and the IoU of its match.
    pub label_rooms: bool,
    /// Draw objects on floor pictures (default true).
    pub show_objects: bool,
    /// Write each object's category on it where there is room (default true).
    pub label_objects: bool,
    /// Leave out objects whose confidence is below this (default 0: draw every object).
    pub min_object_confidence: f64,
    /// Draw doors, open connections and stairs on floor pictures (default true).
    pub show_connections: bool,
    /// The scale of room names, the title and the legend (each font pixel becomes
    /// `label_scale²` pixels; default 2). Ids, confidences and object labels use scale 1.
    pub label_scale: u32,
    /// Draw the title, the legend (comparisons), the scale bar and the north arrow
    /// (default true).
    pub show_annotations: bool,
}

impl Default for SsgStyle {
    fn default() -> Self {
        Self {
            pixels_per_metre: 40.0,
            margin_px: 32,
            max_side_px: 4096,
            label_rooms: true,
            show_objects: true,
            label_objects: true,
            min_object_confidence: 0.0,
            show_connections: true,
            label_scale: 2,
            show_annotations: true,
        }
    }
}

impl SsgStyle {
    /// The settings the picture's frame is fitted with.
    fn frame_style(&self) -> FrameStyle {
        FrameStyle {
            pixels_per_metre: self.pixels_per_metre,
            margin_px: self.margin_px,
            max_side_px: self.max_side_px,
            label_scale: self.label_scale,
            show_annotations: self.show_annotations,
        }
    }

    fn scale(&self) -> u32 {
        self.label_scale.clamp(1, 8)
    }
}

pub use crate::draw::PlanFrame;

// ---------------------------------------------------------------------------------------------
// One floor.

/// Renders one floor of a scene graph (by its index in [`Ssg::floors`]).
///
/// A floor the graph does not have is a [`SceneError::Config`]; a floor without rooms still
/// shows its objects (those whose room is unknown but whose box stands on that floor), the
/// title and the scale bar.
pub fn render_floor(ssg: &Ssg, floor: usize, style: &SsgStyle) -> Result<Pixmap> {
    render_floor_framed(ssg, floor, style).map(|(p, _)| p)
}

/// [`render_floor`], also returning the frame it drew in.
pub fn render_floor_framed(
    ssg: &Ssg,
    floor: usize,
    style: &SsgStyle,
) -> Result<(Pixmap, PlanFrame)> {
    let fl = find_floor(ssg, floor)?;
    let rooms: Vec<&SsgRoom> = ssg.rooms.iter().filter(|r| r.floor == floor).collect();
    let objects = objects_on(ssg, fl, style);

    let mut bounds = Bounds::default();
    for r in &rooms {
        r.polygon.iter().for_each(|p| bounds.add(*p));
    }
    if style.show_objects {
        for o in &objects {
            o.obb.footprint().iter().for_each(|p| bounds.add(*p));
        }
    }
    let title = format!(
        "{} floor {floor}: {}, {}",
        ssg.scene,
        plural(rooms.len(), "room"),
        plural(objects.len(), "object")
    );
    let legend = floor_legend(ssg, floor, &rooms, &objects, fl, style);
    let frame = Frame::fit(
        &bounds.or_unit(),
        &style.frame_style(),
        &title,
        Some(&legend),
    )?;
    let mut pixmap = new_pixmap(&frame)?;
    let mut canvas = Canvas {
        pixmap: &mut pixmap,
        frame: &frame,
    };
    let mut placer = LabelPlacer::new(frame.width, frame.height);

    // Rooms, then their outlines (over every fill, so that shared walls are not half covered).
    for r in &rooms {
        let c = room_colour(r.room_type);
        canvas.fill_polygon(&r.polygon, [c[0], c[1], c[2], 255]);
    }
    for r in &rooms {
        canvas.stroke_polygon(&r.polygon, 2.0, WALL);
    }
    if style.show_connections {
        draw_open_connections(&mut canvas, ssg, floor, &mut placer);
    }

    // Objects, lowest top first, so that what is higher covers what is below it.
    let mut drawn: Vec<&SsgObject> = if style.show_objects {
        objects.clone()
    } else {
        Vec::new()
    };
    drawn.sort_by(|a, b| a.obb.aabb().1[2].total_cmp(&b.obb.aabb().1[2]));
    for o in &drawn {
        let foot = o.obb.footprint();
        let c = o.category.colour();
        if o.obb.aabb().0[2] > fl.z_min + HANGING_HEIGHT {
            canvas.stroke_polygon(&foot, 1.0, [c[0] / 2, c[1] / 2, c[2] / 2, 255]);
            canvas.stroke_polygon_dashed(&foot, 1.0, [60, 60, 60, 200], &[3.0, 2.0]);
        } else {
            canvas.fill_polygon(&foot, [c[0], c[1], c[2], OBJECT_FILL_ALPHA]);
            canvas.stroke_polygon(&foot, 1.0, [40, 40, 45, 255]);
        }
    }

    if style.show_connections {
        draw_doors_and_stairs(&mut canvas, ssg, floor, &mut placer);
    }

    // Labels: rooms first (the smallest, with the fewest spots, first), then objects where
    // they cover nothing.
    if style.label_rooms {
        let mut by_area = rooms.clone();
        let area = |r: &&SsgRoom| crate::geometry::polygon_area(&r.polygon).abs();
        by_area.sort_by(|a, b| area(a).total_cmp(&area(b)));
        for r in by_area {
            let id = format!("#{} ({})", r.id, confidence(r.type_confidence));
            place_room_label(&mut canvas, r, &id, style.scale(), &mut placer);
        }
    }
    if style.show_objects && style.label_objects {
        let mut by_size = drawn.clone();
        let area = |o: &&SsgObject| o.obb.radii[0] * o.obb.radii[1];
        by_size.sort_by(|a, b| area(b).total_cmp(&area(a)));
        for o in by_size {
            draw_object_label(&mut canvas, o.category.name(), &o.obb, &mut placer);
        }
    }
    if style.show_annotations {
        draw_title(&mut canvas, &title, style.scale());
        if let Some(b) = draw_legend(&mut canvas, &legend) {
            placer.record(LabelKind::Legend, b);
        }
        draw_scale_bar(&mut canvas);
        draw_north_arrow(&mut canvas);
    }
    Ok((pixmap, PlanFrame::new(frame, placer)))
}

/// The legend of a floor picture: an entry per kind of mark it has.
fn floor_legend(
    ssg: &Ssg,
    floor: usize,
    rooms: &[&SsgRoom],
    objects: &[&SsgObject],
    fl: &Floor,
    style: &SsgStyle,
) -> Legend {
    // At the scale of the ids and object labels it explains.
    let mut l = Legend::new(1);
    if !rooms.is_empty() {
        let c = room_colour(crate::RoomType::LivingRoom);
        l.push(
            Key::Swatch {
                fill: [c[0], c[1], c[2], 255],
                outline: WALL,
            },
            "room, coloured by type",
        );
        if style.label_rooms {
            l.push(
                Key::Text {
                    text: "#3 (0.62)".into(),
                    colour: ID_INK,
                },
                "room id (confidence of its type, 0 to 1)",
            );
            if rooms.iter().any(|r| r.type_confidence == 0.0) {
                l.push(
                    Key::Text {
                        text: "(0.00)".into(),
                        colour: ID_INK,
                    },
                    "no object seen to type the room",
                );
            }
        }
    }
    if style.show_objects && !objects.is_empty() {
        l.push(
            Key::Swatch {
                fill: [188, 189, 34, OBJECT_FILL_ALPHA],
                outline: [40, 40, 45, 255],
            },
            "object, coloured by category",
        );
        if objects
            .iter()
            .any(|o| o.obb.aabb().0[2] > fl.z_min + HANGING_HEIGHT)
        {
            l.push(
                Key::DashedSquare {
                    colour: [60, 60, 60, 255],
                },
                "object hanging high",
            );
        }
    }
    if style.show_connections {
        let kinds: Vec<ConnectionKind> = ssg
            .connections
            .iter()
            .filter(|c| {
                c.rooms
                    .iter()
                    .any(|&r| ssg.rooms.get(r).is_some_and(|r| r.floor == floor))
            })
            .map(|c| c.kind)
            .collect();
        if kinds.contains(&ConnectionKind::Door) {
            l.push(
                Key::Line {
                    colour: DOOR_FRAME,
                    width: 4.0,
                    dashed: false,
                },
                "door",
            );
        }
        if kinds.contains(&ConnectionKind::Open) {
            l.push(
                Key::Line {
                    colour: OPEN_LINE,
                    width: 1.5,
                    dashed: true,
                },
                "open connection (room centre to centre)",
            );
        }
        if kinds.contains(&ConnectionKind::Stairs) {
            l.push(
                Key::Text {
                    text: "UP".into(),
                    colour: STAIRS_MARK,
                },
                "stairs to another floor (UP or DN)",
            );
        }
    }
    l
}

/// Writes a room's type over `id` inside the room, as near its label point as is free: at
/// `scale`, else at scale 1, else abbreviated; left out when none fits.
fn place_room_label(
    canvas: &mut Canvas,
    r: &SsgRoom,
    id: &str,
    scale: u32,
    placer: &mut LabelPlacer,
) {
    let full = r.room_type.name();
    let short = abbreviate(full);
    let mut names: Vec<(&str, u32)> = vec![(full, name_scale(canvas, r, full, scale))];
    if names[0].1 > 1 {
        names.push((full, 1));
    }
    if let Some(s) = &short {
        names.push((s, 1));
    }
    let blocks: Vec<[Line; 2]> = names
        .iter()
        .map(|&(n, s)| [Line::new(n, s, INK), Line::boxed(id, ID_INK)])
        .collect();
    // The drawn extent: the block and its halo or box (2 pixels).
    let sizes: Vec<(u32, u32)> = blocks
        .iter()
        .map(|b| {
            let (w, h) = block_size(b);
            (w + 4, h + 4)
        })
        .collect();
    let Some(at) = label_px(canvas, r) else {
        return;
    };
    let region = canvas.frame.px_polygon(&r.polygon);
    let at = (at.0 as f32, at.1 as f32);
    if let Some((k, b)) = placer.place_in(LabelKind::Room, &region, at, &sizes) {
        let centre = ((b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2);
        draw_block(canvas, &blocks[k], centre);
    }
}

/// Renders one floor as PNG bytes.
pub fn floor_png(ssg: &Ssg, floor: usize, style: &SsgStyle) -> Result<Vec<u8>> {
    let pixmap = render_floor(ssg, floor, style)?;
    encode(&pixmap, &PathBuf::from(format!("floor{floor}.png")))
}

/// Writes one picture per floor of the graph, `<stem>_floor<k>.png`, into `dir` (created
/// when missing), and returns their paths, lowest floor first.
pub fn write_floor_pngs(
    ssg: &Ssg,
    dir: &Path,
    stem: &str,
    style: &SsgStyle,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| SceneError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::with_capacity(ssg.floors.len());
    for k in 0..ssg.floors.len() {
        let path = dir.join(format!("{stem}_floor{k}.png"));
        let bytes = encode(&render_floor(ssg, k, style)?, &path)?;
        std::fs::write(&path, bytes).map_err(|source| SceneError::Io {
            path: path.clone(),
            source,
        })?;
        out.push(path);
    }
    Ok(out)
}

fn find_floor(ssg: &Ssg, floor: usize) -> Result<&Floor> {
    ssg.floors.get(floor).ok_or_else(|| {
        SceneError::Config(format!(
            "scene graph {}: no floor {floor} to draw ({})",
            ssg.scene,
            floor_list(ssg)
        ))
    })
}

fn floor_list(ssg: &Ssg) -> String {
    match ssg.floors.len() {
        0 => "it has no floors".to_string(),
        1 => "its only floor is 0".to_string(),
        n => format!("its floors are 0–{}", n - 1),
    }
}

/// The objects of a floor: those whose room is on it and, for objects without a (valid)
/// room, those whose box bottom lies in the storey; with finite boxes and enough confidence.
fn objects_on<'a>(ssg: &'a Ssg, fl: &Floor, style: &SsgStyle) -> Vec<&'a SsgObject> {
    ssg.objects
        .iter()
        .filter(|o| o.confidence >= style.min_object_confidence || o.confidence.is_nan())
        .filter(|o| {
            o.obb
                .center
                .iter()
                .chain(&o.obb.radii)
                .chain(&o.obb.axis0)
                .chain(&o.obb.axis1)
                .all(|v| v.is_finite())
        })
        .filter(|o| match o.room.and_then(|r| ssg.rooms.get(r)) {
            Some(room) => room.floor == fl.index,
            None => ssg.floor_at(o.obb.aabb().0[2]) == Some(fl.index),
        })
        .collect()
}

fn plural(n: usize, one: &str) -> String {
    if n == 1 {
        format!("1 {one}")
    } else {
        format!("{n} {one}s")
    }
}

fn confidence(c: f64) -> String {
    if c.is_finite() {
        format!("{c:.2}")
    } else {
        "?".to_string()
    }
}

/// Dashed lines between the centroids of rooms of one open space.
fn draw_open_connections(canvas: &mut Canvas, ssg: &Ssg, floor: usize, placer: &mut LabelPlacer) {
    for c in ssg
        .connections
        .iter()
        .filter(|c| c.kind == ConnectionKind::Open)
    {
        let (Some(a), Some(b)) = (ssg.rooms.get(c.rooms[0]), ssg.rooms.get(c.rooms[1])) else {
            continue;
        };
        if a.floor == floor || b.floor == floor {
            canvas.line(a.centroid, b.centroid, 1.5, OPEN_LINE, Some(&[7.0, 5.0]));
            placer.block_line(
                canvas.frame.px(a.centroid),
                canvas.frame.px(b.centroid),
                1.5,
            );
        }
    }
}

/// Doors as short bars along the wall they pierce, stairs as triangles pointing to the floor
/// they lead to.
fn draw_doors_and_stairs(canvas: &mut Canvas, ssg: &Ssg, floor: usize, placer: &mut LabelPlacer) {
    for c in &ssg.connections {
        let (Some(a), Some(b)) = (ssg.rooms.get(c.rooms[0]), ssg.rooms.get(c.rooms[1])) else {
            continue;
        };
        if (a.floor != floor && b.floor != floor) || !c.position.iter().all(|v| v.is_finite()) {
            continue;
        }
        match c.kind {
            ConnectionKind::Open => {}
            ConnectionKind::Door => {
                let (u, half) = wall_direction(c.position, a, b);
                let p = c.position;
                let (s, e) = (
                    [p[0] - u[0] * half, p[1] - u[1] * half],
                    [p[0] + u[0] * half, p[1] + u[1] * half],
                );
                canvas.line(s, e, 7.0, [255, 255, 255, 255], None);
                canvas.line(s, e, 4.0, DOOR_FRAME, None);
                placer.block_line(canvas.frame.px(s), canvas.frame.px(e), 7.0);
            }
            ConnectionKind::Stairs => {
                let other = if a.floor == floor { b } else { a };
                let up = other.floor >= floor;
                let (x, y) = canvas.frame.px(c.position);
                let r = 9.0;
                let dir = if up { -1.0 } else { 1.0 };
                placer.block(PxBox::around(x, y, r + 1.0));
                let (tw, th) = glyphs::text_size("UP", 1);
                placer.block(PxBox::new(
                    (x + r + 2.0) as i32,
                    (y - th as f32 / 2.0 - 1.0) as i32,
                    tw + 2,
                    th + 2,
                ));
                let mut pb = PathBuilder::new();
                pb.move_to(x, y + dir * r);
                pb.line_to(x - r * 0.9, y - dir * r * 0.6);
                pb.line_to(x + r * 0.9, y - dir * r * 0.6);
                pb.close();
                if let Some(path) = pb.finish() {
                    canvas.pixmap.fill_path(
                        &path,
                        &paint(STAIRS_MARK),
                        FillRule::Winding,
                        Transform::identity(),
                        None,
                    );
                    canvas.pixmap.stroke_path(
                        &path,
                        &paint([255, 255, 255, 255]),
                        &stroke(1.5, None),
                        Transform::identity(),
                        None,
                    );
                }
                glyphs::draw_text_anchored(
                    canvas.pixmap,
                    if up { "UP" } else { "DN" },
                    (x + r + 3.0).round() as i32,
                    y.round() as i32,
                    Anchor::Left,
                    1,
                    STAIRS_MARK,
                    Backdrop::Box {
                        colour: LABEL_BOX,
                        padding: 1,
                    },
                );
            }
        }
    }
}

/// The direction of the wall a door at `p` sits on (the nearest outline edge of its two rooms
/// within 0.5 m, else across the line between the rooms' centroids) and half the bar's length.
fn wall_direction(p: [f64; 2], a: &SsgRoom, b: &SsgRoom) -> ([f64; 2], f64) {
    let mut best: Option<(f64, [f64; 2], f64)> = None;
    for poly in [&a.polygon, &b.polygon] {
        let n = poly.len();
        for i in 0..n {
            let (s, e) = (poly[i], poly[(i + 1) % n]);
            let len = (e[0] - s[0]).hypot(e[1] - s[1]);
            if len.is_nan() || len <= 1e-6 {
                continue;
            }
            let d = point_segment_distance(p, s, e);
            if d < 0.5 && best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, [(e[0] - s[0]) / len, (e[1] - s[1]) / len], len));
            }
        }
    }
    if let Some((_, u, len)) = best {
        return (u, DOOR_BAR_LENGTH.min(len) / 2.0);
    }
    let (ca, cb) = (a.centroid, b.centroid);
    let len = (cb[0] - ca[0]).hypot(cb[1] - ca[1]);
    if len > 1e-6 && len.is_finite() {
        (
            [-(cb[1] - ca[1]) / len, (cb[0] - ca[0]) / len],
            DOOR_BAR_LENGTH / 2.0,
        )
    } else {
        ([1.0, 0.0], DOOR_BAR_LENGTH / 2.0)
    }
}

// ---------------------------------------------------------------------------------------------
// Comparison of a prediction with the ground truth.

/// Renders one floor of a predicted scene graph over the same floor of the ground truth, for
/// the SSG quality report.
///
/// `matches` lists `(predicted room, ground-truth room, IoU)`, rooms as indices into
/// [`Ssg::rooms`] of `predicted` and `truth`; entries for rooms of other floors are ignored,
/// an index past the end is a [`SceneError::Config`]. The two graphs' floors are matched by
/// index: floor `k` of the prediction is compared with floor `k` of the truth, and a floor
/// that only one of the graphs has is drawn with the other graph's side empty (asking for a
/// floor neither has is an error).
///
/// The picture shows ground-truth outlines as thick grey dashed lines labelled with their type;
/// predicted rooms as translucent fills, [`MATCHED_COLOUR`] when some entry of `matches`
/// names them and [`UNMATCHED_COLOUR`] otherwise, labelled with their predicted type and the
/// IoU of their best match; ground-truth rooms no entry names hatched and outlined in
/// [`MISSED_COLOUR`] ("missed"); a legend; and a title with the floor's precision (matched
/// predicted rooms / predicted rooms), recall (matched ground-truth rooms / ground-truth rooms)
/// and mean IoU. The frame covers both graphs' rooms on that floor.
pub fn render_comparison(
    predicted: &Ssg,
    truth: &Ssg,
    floor: usize,
    matches: &[(usize, usize, f64)],
    style: &SsgStyle,
) -> Result<Pixmap> {
    render_comparison_framed(predicted, truth, floor, matches, style).map(|(p, _)| p)
}

/// The room counts and scores of one floor of a comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorScore {
    /// Predicted rooms on the floor.
    pub predicted: usize,
    /// Ground-truth rooms on the floor.
    pub truth: usize,
    /// Predicted rooms of the floor that some match names.
    pub matched_predicted: usize,
    /// Ground-truth rooms of the floor that some match names.
    pub matched_truth: usize,
    /// The mean IoU of the best match of each matched predicted room (`None` with no match).
    pub mean_iou: Option<f64>,
}

impl FloorScore {
    /// Matched predicted rooms / predicted rooms (`None` with no predicted room).
    pub fn precision(&self) -> Option<f64> {
        (self.predicted > 0).then(|| self.matched_predicted as f64 / self.predicted as f64)
    }

    /// Matched ground-truth rooms / ground-truth rooms (`None` with no ground-truth room).
    pub fn recall(&self) -> Option<f64> {
        (self.truth > 0).then(|| self.matched_truth as f64 / self.truth as f64)
    }
}

/// What a comparison of one floor draws: which rooms, which are matched, and the scores.
struct Comparison {
    pred_rooms: Vec<usize>,
    truth_rooms: Vec<usize>,
    /// The best IoU of each matched predicted room (NaN when no entry had a finite IoU).
    best_iou: HashMap<usize, f64>,
    matched_truth: HashSet<usize>,
    score: FloorScore,
}

fn compare(
    predicted: &Ssg,
    truth: &Ssg,
    floor: usize,
    matches: &[(usize, usize, f64)],
) -> Result<Comparison> {
    if floor >= predicted.floors.len().max(truth.floors.len()) {
        return Err(SceneError::Config(format!(
            "no floor {floor} to compare: the predicted scene graph of {} has {} floor(s), the ground truth {} has {}",
            predicted.scene,
            predicted.floors.len(),
            truth.scene,
            truth.floors.len()
        )));
    }
    for (i, &(p, t, _)) in matches.iter().enumerate() {
        if p >= predicted.rooms.len() || t >= truth.rooms.len() {
            return Err(SceneError::Config(format!(
                "matches[{i}] = ({p}, {t}): the predicted graph has {} rooms and the ground truth {} (expected room indices)",
                predicted.rooms.len(),
                truth.rooms.len()
            )));
        }
    }
    let pred_rooms: Vec<usize> = (0..predicted.rooms.len())
        .filter(|&i| predicted.rooms[i].floor == floor)
        .collect();
    let truth_rooms: Vec<usize> = (0..truth.rooms.len())
        .filter(|&i| truth.rooms[i].floor == floor)
        .collect();
    let mut best_iou: HashMap<usize, f64> = HashMap::new();
    let mut matched_truth = HashSet::new();
    for &(p, t, iou) in matches {
        if predicted.rooms[p].floor == floor {
            let best = best_iou.entry(p).or_insert(f64::NAN);
            if iou.is_finite() && (best.is_nan() || iou > *best) {
                *best = iou;
            }
        }
        if truth.rooms[t].floor == floor {
            matched_truth.insert(t);
        }
    }
    let finite: Vec<f64> = best_iou
        .values()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let score = FloorScore {
        predicted: pred_rooms.len(),
        truth: truth_rooms.len(),
        matched_predicted: best_iou.len(),
        matched_truth: matched_truth.len(),
        mean_iou: (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64),
    };
    Ok(Comparison {
        pred_rooms,
        truth_rooms,
        best_iou,
        matched_truth,
        score,
    })
}

/// The scores [`render_comparison`] writes in its title, without drawing anything.
pub fn comparison_score(
    predicted: &Ssg,
    truth: &Ssg,
    floor: usize,
    matches: &[(usize, usize, f64)],
) -> Result<FloorScore> {
    compare(predicted, truth, floor, matches).map(|c| c.score)
}

/// [`render_comparison`], also returning the frame it drew in.
pub fn render_comparison_framed(
    predicted: &Ssg,
    truth: &Ssg,
    floor: usize,
    matches: &[(usize, usize, f64)],
    style: &SsgStyle,
) -> Result<(Pixmap, PlanFrame)> {
    let cmp = compare(predicted, truth, floor, matches)?;
    let pred = |i: &usize| &predicted.rooms[*i];
    let gt = |i: &usize| &truth.rooms[*i];

    let mut bounds = Bounds::default();
    for r in cmp
        .pred_rooms
        .iter()
        .map(pred)
        .chain(cmp.truth_rooms.iter().map(gt))
    {
        r.polygon.iter().for_each(|p| bounds.add(*p));
    }
    let title = comparison_title(&truth.scene, floor, &cmp.score);
    let scale = style.scale();
    let legend = ComparisonLegend::new(scale);
    // The frame leaves room for two lines above the plan: the title and the legend.
    let measure = format!("{title}\n{}", legend.text);
    let frame = Frame::fit(&bounds.or_unit(), &style.frame_style(), &measure, None)?;
    let mut pixmap = new_pixmap(&frame)?;
    let mut canvas = Canvas {
        pixmap: &mut pixmap,
        frame: &frame,
    };

    let missed: Vec<&SsgRoom> = cmp
        .truth_rooms
        .iter()
        .filter(|i| !cmp.matched_truth.contains(i))
        .map(gt)
        .collect();
    for r in &missed {
        let [cr, cg, cb] = MISSED_COLOUR;
        canvas.fill_polygon(&r.polygon, [cr, cg, cb, MISSED_FILL_ALPHA]);
        hatch_polygon(&mut canvas, &r.polygon, [cr, cg, cb, 255]);
    }
    let colour_of = |i: &usize| {
        if cmp.best_iou.contains_key(i) {
            MATCHED_COLOUR
        } else {
            UNMATCHED_COLOUR
        }
    };
    for i in &cmp.pred_rooms {
        let [r, g, b] = colour_of(i);
        canvas.fill_polygon(&pred(i).polygon, [r, g, b, PREDICTED_FILL_ALPHA]);
    }
    for i in &cmp.pred_rooms {
        let [r, g, b] = colour_of(i);
        canvas.stroke_polygon(
            &pred(i).polygon,
            1.5,
            [r / 2 + 20, g / 2 + 20, b / 2 + 20, 255],
        );
    }
    let [gr, gg, gb] = TRUTH_OUTLINE_COLOUR;
    for i in cmp
        .truth_rooms
        .iter()
        .filter(|i| cmp.matched_truth.contains(i))
    {
        canvas.stroke_polygon_dashed(&gt(i).polygon, 4.0, [gr, gg, gb, 230], &[12.0, 7.0]);
    }
    for r in &missed {
        let [cr, cg, cb] = MISSED_COLOUR;
        canvas.stroke_polygon(&r.polygon, 3.0, [cr, cg, cb, 255]);
    }

    let mut placer = LabelPlacer::new(frame.width, frame.height);
    if style.label_rooms {
        for i in &cmp.pred_rooms {
            let r = pred(i);
            let name = r.room_type.name();
            let name_scale = name_scale(&canvas, r, name, scale);
            let iou = match cmp.best_iou.get(i) {
                Some(v) if v.is_finite() => format!("IoU {v:.2}"),
                Some(_) => "IoU ?".to_string(),
                None => "no match".to_string(),
            };
            let lines = [Line::new(name, name_scale, INK), Line::boxed(&iou, ID_INK)];
            if let Some(at) = label_px(&canvas, r) {
                let b = draw_block(&mut canvas, &lines, at);
                placer.record(LabelKind::Room, b);
            }
        }
        for i in &cmp.truth_rooms {
            let r = gt(i);
            let name = r.room_type.name();
            let Some(at) = label_px(&canvas, r) else {
                continue;
            };
            if cmp.matched_truth.contains(i) {
                let text = format!("GT {name}");
                let lines = [Line::boxed(&text, [90, 90, 95, 255])];
                place_block(&mut canvas, &lines, at, &mut placer);
            } else {
                let lines = [
                    Line::new(name, name_scale(&canvas, r, name, scale), MISSED_INK),
                    Line::boxed("missed", MISSED_INK),
                ];
                place_block(&mut canvas, &lines, at, &mut placer);
            }
        }
    }
    if style.show_annotations {
        draw_title(&mut canvas, &title, scale);
        legend.draw(&mut canvas, 8, 8 + (LINE_HEIGHT * scale) as i32);
        draw_scale_bar(&mut canvas);
        draw_north_arrow(&mut canvas);
    }
    Ok((pixmap, PlanFrame::new(frame, placer)))
}

/// Renders a comparison as PNG bytes.
pub fn comparison_png(
    predicted: &Ssg,
    truth: &Ssg,
    floor: usize,
    matches: &[(usize, usize, f64)],
    style: &SsgStyle,
) -> Result<Vec<u8>> {
    let pixmap = render_comparison(predicted, truth, floor, matches, style)?;
    encode(
        &pixmap,
        &PathBuf::from(format!("comparison_floor{floor}.png")),
    )
}

/// Writes one comparison picture per floor (`<stem>_compare_floor<k>.png`, floors of either
/// graph) into `dir` (created when missing), and returns their paths.
pub fn write_comparison_pngs(
    predicted: &Ssg,
    truth: &Ssg,
    matches: &[(usize, usize, f64)],
    dir: &Path,
    stem: &str,
    style: &SsgStyle,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| SceneError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let floors = predicted.floors.len().max(truth.floors.len());
    let mut out = Vec::with_capacity(floors);
    for k in 0..floors {
        let path = dir.join(format!("{stem}_compare_floor{k}.png"));
        let pixmap = render_comparison(predicted, truth, k, matches, style)?;
        let bytes = encode(&pixmap, &path)?;
        std::fs::write(&path, bytes).map_err(|source| SceneError::Io {
            path: path.clone(),
            source,
        })?;
        out.push(path);
    }
    Ok(out)
}

fn comparison_title(scene: &str, floor: usize, s: &FloorScore) -> String {
    let ratio = |v: Option<f64>, n: usize, d: usize| match v {
        Some(v) => format!("{v:.2} ({n}/{d})"),
        None => format!("\u{2013} ({n}/{d})"),
    };
    let iou = match s.mean_iou {
        Some(v) => format!("{v:.2}"),
        None => "\u{2013}".to_string(),
    };
    format!(
        "{scene} floor {floor}: precision {}, recall {}, mean IoU {iou}",
        ratio(s.precision(), s.matched_predicted, s.predicted),
        ratio(s.recall(), s.matched_truth, s.truth),
    )
}

/// Diagonal hatching clipped to a polygon.
fn hatch_polygon(canvas: &mut Canvas, pts: &[[f64; 2]], c: [u8; 4]) {
    let (w, h) = (canvas.pixmap.width(), canvas.pixmap.height());
    let Some(path) = canvas.polygon_path(pts) else {
        return;
    };
    let Some(mut mask) = Mask::new(w, h) else {
        return;
    };
    mask.fill_path(&path, FillRule::Winding, true, Transform::identity());
    let b = path.bounds();
    let step = 9.0;
    let span = b.width() + b.height();
    let mut pb = PathBuilder::new();
    let mut s = -b.height();
    while s < span {
        pb.move_to(b.left() + s, b.bottom());
        pb.line_to(b.left() + s + b.height(), b.top());
        s += step;
    }
    if let Some(lines) = pb.finish() {
        canvas.pixmap.stroke_path(
            &lines,
            &paint(c),
            &stroke(2.0, None),
            Transform::identity(),
            Some(&mask),
        );
    }
}

/// The legend line of a comparison: a swatch and a name per kind of region.
struct ComparisonLegend {
    scale: u32,
    /// The legend as text, with three spaces where each swatch goes (to measure it).
    text: String,
    /// Each entry's swatch kind and the character column its swatch starts at.
    entries: Vec<(Swatch, usize)>,
}

#[derive(Debug, Clone, Copy)]
enum Swatch {
    Matched,
    Unmatched,
    Missed,
    Truth,
}

impl ComparisonLegend {
    fn new(scale: u32) -> Self {
        let items = [
            (Swatch::Matched, "matched prediction"),
            (Swatch::Unmatched, "unmatched prediction"),
            (Swatch::Missed, "missed truth"),
            (Swatch::Truth, "truth outline"),
        ];
        let mut text = String::new();
        let mut entries = Vec::new();
        for (k, (swatch, name)) in items.into_iter().enumerate() {
            if k > 0 {
                text.push_str("    ");
            }
            entries.push((swatch, text.chars().count()));
            text.push_str("   ");
            text.push_str(name);
        }
        Self {
            scale,
            text,
            entries,
        }
    }

    fn draw(&self, canvas: &mut Canvas, x: i32, y: i32) {
        let s = self.scale as f32;
        let col = (ADVANCE * self.scale) as f32;
        let (sw, sh) = (2.0 * col - s, (CAP_HEIGHT * self.scale) as f32);
        glyphs::draw_text(
            canvas.pixmap,
            &self.text,
            x,
            y,
            self.scale,
            INK,
            Some([255, 255, 255, 255]),
        );
        for &(swatch, column) in &self.entries {
            let x0 = x as f32 + column as f32 * col;
            let y0 = y as f32;
            let square = [[x0, y0], [x0 + sw, y0], [x0 + sw, y0 + sh], [x0, y0 + sh]];
            let fill = |canvas: &mut Canvas, c: [u8; 3], a: u8| {
                canvas.rect_px(x0, y0, sw, sh, [255, 255, 255, 255]);
                canvas.rect_px(x0, y0, sw, sh, [c[0], c[1], c[2], a]);
            };
            let outline = |canvas: &mut Canvas, c: [u8; 4], w: f32| {
                for k in 0..4 {
                    let (a, b) = (square[k], square[(k + 1) % 4]);
                    canvas.line_px((a[0], a[1]), (b[0], b[1]), w, c, None);
                }
            };
            match swatch {
                Swatch::Matched | Swatch::Unmatched => {
                    let c = if matches!(swatch, Swatch::Matched) {
                        MATCHED_COLOUR
                    } else {
                        UNMATCHED_COLOUR
                    };
                    fill(canvas, c, PREDICTED_FILL_ALPHA);
                    outline(
                        canvas,
                        [c[0] / 2 + 20, c[1] / 2 + 20, c[2] / 2 + 20, 255],
                        1.5,
                    );
                }
                Swatch::Missed => {
                    let c = MISSED_COLOUR;
                    fill(canvas, c, MISSED_FILL_ALPHA);
                    let mut k = -sh;
                    while k < sw {
                        let (a, b) = ((x0 + k).max(x0), (x0 + k + sh).min(x0 + sw));
                        if b > a {
                            let ya = y0 + sh - (a - (x0 + k));
                            let yb = y0 + sh - (b - (x0 + k));
                            canvas.line_px((a, ya), (b, yb), 1.5, [c[0], c[1], c[2], 255], None);
                        }
                        k += 6.0;
                    }
                    outline(canvas, [c[0], c[1], c[2], 255], 2.0);
                }
                Swatch::Truth => {
                    let [r, g, b] = TRUTH_OUTLINE_COLOUR;
                    let ym = y0 + sh / 2.0;
                    canvas.line_px(
                        (x0, ym),
                        (x0 + sw, ym),
                        4.0,
                        [r, g, b, 230],
                        Some(&[6.0, 3.0]),
                    );
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Labels.

/// One line of a label: its text, scale and colour.
struct Line<'a> {
    text: &'a str,
    scale: u32,
    colour: [u8; 4],
    backdrop: Backdrop,
}

impl<'a> Line<'a> {
    /// A line with a halo.
    fn new(text: &'a str, scale: u32, colour: [u8; 4]) -> Self {
        Self {
            text,
            scale,
            colour,
            backdrop: Backdrop::Halo(HALO),
        }
    }

    /// A small line on a light box, legible over outlines and dashed lines.
    fn boxed(text: &'a str, colour: [u8; 4]) -> Self {
        Self {
            text,
            scale: 1,
            colour,
            backdrop: Backdrop::Box {
                colour: LABEL_BOX,
                padding: 1,
            },
        }
    }
}

/// The size of a block of centred lines, 3 pixels apart.
fn block_size(lines: &[Line]) -> (u32, u32) {
    let mut w = 0;
    let mut h = 0;
    for (k, l) in lines.iter().enumerate() {
        let (lw, lh) = glyphs::text_size(l.text, l.scale);
        w = w.max(lw);
        h += lh + if k > 0 { 3 } else { 0 };
    }
    (w, h)
}

/// Draws a block of lines centred on `at` (pixels) with a halo; returns the box it covers.
fn draw_block(canvas: &mut Canvas, lines: &[Line], at: (i32, i32)) -> PxBox {
    let (w, h) = block_size(lines);
    let mut y = at.1 - h as i32 / 2;
    let top = y;
    for l in lines {
        let (_, lh) = glyphs::text_size(l.text, l.scale);
        glyphs::draw_text_anchored(
            canvas.pixmap,
            l.text,
            at.0,
            y,
            Anchor::Top,
            l.scale,
            l.colour,
            l.backdrop,
        );
        y += lh as i32 + 3;
    }
    PxBox::new(at.0 - w as i32 / 2, top, w, h).grow(2)
}

/// Draws a block at `at`, or below or above the labels it would cover, at the first place
/// that is free (below when none is).
fn place_block(canvas: &mut Canvas, lines: &[Line], at: (i32, i32), placer: &mut LabelPlacer) {
    let (w, h) = block_size(lines);
    let step = h as i32 + 6;
    let spots = [0, step, -step, 2 * step, -2 * step]
        .map(|dy| PxBox::new(at.0 - w as i32 / 2, at.1 + dy - h as i32 / 2, w, h).grow(2));
    match placer.place_first(LabelKind::Room, &spots) {
        Some(b) => {
            draw_block(canvas, lines, (at.0, (b.y0 + b.y1) / 2));
        }
        None => {
            let b = draw_block(canvas, lines, (at.0, at.1 + step));
            placer.record(LabelKind::Room, b);
        }
    }
}

/// Where a room's label goes, in pixels: its centroid, or a point well inside an L-shaped
/// room (as on house plans); `None` when the outline is not finite.
fn label_px(canvas: &Canvas, r: &SsgRoom) -> Option<(i32, i32)> {
    let room = Room {
        id: r.id,
        floor: r.floor,
        room_type: r.room_type,
        polygon: r.polygon.clone(),
        open_to: Vec::new(),
    };
    let p = label_point(&room);
    let (x, y) = canvas.frame.px(p);
    (x.is_finite() && y.is_finite()).then(|| (x.round() as i32, y.round() as i32))
}

/// The scale of a room's name: the style's, or 1 when that would not fit across the room.
fn name_scale(canvas: &Canvas, r: &SsgRoom, name: &str, scale: u32) -> u32 {
    let xs = r.polygon.iter().map(|p| p[0]).filter(|x| x.is_finite());
    let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    if lo > hi {
        return 1;
    }
    let room_w = ((hi - lo) * canvas.frame.ppm) as u32;
    if glyphs::text_size(name, scale).0 + 4 > room_w {
        1
    } else {
        scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::category::RoomType;

    fn square(id: usize, x0: f64, y0: f64, x1: f64, y1: f64) -> SsgRoom {
        SsgRoom::new(
            id,
            0,
            RoomType::Kitchen,
            1.0,
            vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
        )
    }

    fn graph(rooms: Vec<SsgRoom>) -> Ssg {
        let floors = vec![Floor {
            index: 0,
            z_min: 0.0,
            z_max: 3.0,
            ceiling: 2.7,
        }];
        Ssg::new("t", floors, rooms, vec![], vec![])
    }

    #[test]
    fn scores_count_distinct_rooms_of_the_floor() {
        let truth = graph(vec![
            square(0, 0.0, 0.0, 2.0, 2.0),
            square(1, 2.0, 0.0, 4.0, 2.0),
        ]);
        let pred = graph(vec![
            square(0, 0.0, 0.0, 2.0, 2.0),
            square(1, 2.0, 0.0, 4.0, 2.0),
            square(2, 5.0, 0.0, 6.0, 1.0),
        ]);
        let s =
            comparison_score(&pred, &truth, 0, &[(0, 0, 0.9), (0, 1, 0.2), (1, 1, 0.8)]).unwrap();
        assert_eq!((s.matched_predicted, s.predicted), (2, 3));
        assert_eq!((s.matched_truth, s.truth), (2, 2));
        assert_eq!(s.recall(), Some(1.0));
        assert!((s.precision().unwrap() - 2.0 / 3.0).abs() < 1e-12);
        // The best match of each predicted room counts once.
        assert!((s.mean_iou.unwrap() - 0.85).abs() < 1e-12);
        let none = comparison_score(&graph(vec![]), &truth, 0, &[]).unwrap();
        assert_eq!(
            (none.precision(), none.recall(), none.mean_iou),
            (None, Some(0.0), None)
        );
        assert!(comparison_title("t", 0, &none).contains("precision \u{2013} (0/0)"));
    }

    #[test]
    fn bad_matches_and_floors_are_config_errors() {
        let truth = graph(vec![square(0, 0.0, 0.0, 2.0, 2.0)]);
        let err = comparison_score(&truth, &truth, 0, &[(0, 5, 1.0)]).unwrap_err();
        assert!(err.to_string().contains("matches[0]"), "{err}");
        let err = comparison_score(&truth, &truth, 1, &[]).unwrap_err();
        assert!(matches!(err, SceneError::Config(_)), "{err}");
    }

    #[test]
    fn doors_lie_along_the_nearest_wall() {
        let a = square(0, 0.0, 0.0, 4.0, 4.0);
        let b = square(1, 0.0, 4.0, 4.0, 8.0);
        let (u, half) = wall_direction([2.0, 4.0], &a, &b);
        assert!(
            u[1].abs() < 1e-9 && (u[0].abs() - 1.0).abs() < 1e-9,
            "{u:?}"
        );
        assert_eq!(half, DOOR_BAR_LENGTH / 2.0);
        // Far from every wall: across the line between the centroids.
        let (u, _) = wall_direction([2.0, 40.0], &a, &b);
        assert!(u[1].abs() < 1e-9, "{u:?}");
    }
}
