//! Top-down pictures of a house floor: rooms coloured and labelled, objects, the navigation graph.
//!
//! [`render_floor`] draws one floor of a [`Scene`] as an architectural plan, north (+y) up and
//! east (+x) to the right:
//!
//! 1. rooms filled with a pastel colour per [`RoomType`](crate::RoomType), with a dashed line
//!    between the rooms of one open-plan space;
//! 2. stairs: the treads of flights that start on this floor with an "UP" arrow, and on the
//!    floor above the stairwell as a hatched hole with a "DN" arrow;
//! 3. objects as filled footprints in their mpcat40 colour (objects hanging high, such as
//!    ceiling lights, as outlines only), tallest drawn last as seen from above;
//! 4. walls and railings (and door frames and windows, when the mesh has any) as the mesh cut
//!    by a horizontal plane, the way an architect's plan is a section: walls at
//!    [`TopDownStyle::wall_cut_height`] above the floor, so door gaps stay open even though the
//!    lintels above them are wall boxes too;
//! 5. the navigation graph: viewpoints of this floor as dots coloured by their room, edges as
//!    thin lines, edges to another floor dashed;
//! 6. room labels (type and id) inside the rooms, optional object labels, a title, a legend
//!    of what the plan marks (including the `#k` room ids and their viewpoint colour), a scale
//!    bar and a north arrow.
//!
//! Labels go through the kit's [`LabelPlacer`]: a room's label is moved within its room,
//! then shrunk or abbreviated, off other labels, the stair marks and (where it can) the
//! viewpoints; an object's label sits on, above, below or beside its object, or is left out.
//!
//! Walls come from the mesh rather than from the room outlines, so the picture shows the
//! geometry an agent actually meets: a missing wall or a wall across a doorway is visible.
//!
//! This module decides what a house plan shows; how it is drawn (the frame, the shapes, the
//! room colours, the font, the labels, title, scale bar and north arrow) is the drawing kit's,
//! [`crate::draw`], shared with the scene-graph pictures.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use tiny_skia::{FillRule, Mask, PathBuilder, Pixmap, Transform};

use crate::category::Category;
use crate::draw::canvas::{
    encode, new_pixmap, paint, stroke, Bounds, Canvas, Frame, FrameStyle, PlanFrame,
};
use crate::draw::glyphs::{self, Anchor, Backdrop};
use crate::draw::labels::{
    abbreviate, draw_object_label, label_point, LabelKind, LabelPlacer, PxBox,
};
use crate::draw::marks::{
    draw_legend, draw_north_arrow, draw_scale_bar, draw_title, Key as LegendKey, Legend,
};
use crate::draw::palette::{room_colour, room_marker_colour, DOOR_FRAME, HALO, INK, WALL};
use crate::error::{Result, SceneError};
use crate::mesh::TriMesh;
use crate::scene::{Floor, Scene};

/// How a floor is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct TopDownStyle {
    /// The scale of the plan (default 40 px per metre). Lowered automatically when the picture
    /// would exceed [`TopDownStyle::max_side_px`].
    pub pixels_per_metre: f32,
    /// The white border around the plan, in pixels (default 32).
    pub margin_px: u32,
    /// The longest side a picture may have, in pixels (default 4096).
    pub max_side_px: u32,
    /// Draw the navigation graph (default true).
    pub show_graph: bool,
    /// Draw objects (default true).
    pub show_objects: bool,
    /// Write each object's name on it (default true).
    pub label_objects: bool,
    /// Write each room's type and id at its centroid (default true).
    pub label_rooms: bool,
    /// The scale of room labels and the title (each font pixel becomes `label_scale²`
    /// pixels; default 2). Object labels and room ids use scale 1.
    pub label_scale: u32,
    /// Draw the title line, the scale bar and the north arrow (default true).
    pub show_annotations: bool,
    /// The height above the floor (m) at which walls are cut (default 1.0): walls whose
    /// bottom is above it, such as lintels over doors, are not drawn.
    pub wall_cut_height: f64,
    /// Use one frame for every floor of the house (the bounding box of all floors), so that the
    /// pictures of different floors line up (default false: each floor's own bounding box).
    pub common_frame: bool,
}

impl Default for TopDownStyle {
    fn default() -> Self {
        Self {
            pixels_per_metre: 40.0,
            margin_px: 32,
            max_side_px: 4096,
            show_graph: true,
            show_objects: true,
            label_objects: true,
            label_rooms: true,
            label_scale: 2,
            show_annotations: true,
            wall_cut_height: 1.0,
            common_frame: false,
        }
    }
}

impl TopDownStyle {
    /// The settings the picture's frame is fitted with.
    pub(crate) fn frame_style(&self) -> FrameStyle {
        FrameStyle {
            pixels_per_metre: self.pixels_per_metre,
            margin_px: self.margin_px,
            max_side_px: self.max_side_px,
            label_scale: self.label_scale,
            show_annotations: self.show_annotations,
        }
    }
}

// The colours only house plans use; those every plan shares are the kit's palette.
const RAILING: [u8; 4] = [120, 80, 40, 255];
const WINDOW: [u8; 4] = [120, 180, 230, 255];
const TREAD_FILL: [u8; 4] = [250, 250, 250, 255];
const TREAD_LINE: [u8; 4] = [90, 90, 100, 255];
const HATCH: [u8; 4] = [110, 110, 120, 255];
const EDGE: [u8; 4] = [70, 70, 80, 150];

/// Renders one floor (by its index in the ground truth) as a picture.
pub fn render_floor(scene: &Scene, floor: usize, style: &TopDownStyle) -> Result<Pixmap> {
    render(scene, floor, style).map(|(p, _, _)| p)
}

/// [`render_floor`], also returning the frame it drew in ([`PlanFrame`]: world points to
/// pixels), for drawing on top of the plan.
pub fn render_floor_framed(
    scene: &Scene,
    floor: usize,
    style: &TopDownStyle,
) -> Result<(Pixmap, PlanFrame)> {
    render(scene, floor, style).map(|(p, f, l)| (p, PlanFrame::new(f, l)))
}

/// [`render_floor`], also returning where its labels and legend went (pixels), for checking
/// that none covers another.
pub fn render_floor_labelled(
    scene: &Scene,
    floor: usize,
    style: &TopDownStyle,
) -> Result<(Pixmap, LabelPlacer)> {
    render(scene, floor, style).map(|(p, _, l)| (p, l))
}

/// [`render_floor`], also returning the frame it drew in and its labels.
fn render(
    scene: &Scene,
    floor: usize,
    style: &TopDownStyle,
) -> Result<(Pixmap, Frame, LabelPlacer)> {
    let gt = &scene.ground_truth;
    let fl = find_floor(scene, floor)?;
    let cut = CutHeights::of(fl, style);
    // A mesh with out-of-range indices or missing labels is left out rather than trusted.
    let empty = TriMesh::new();
    let mesh = if scene.mesh.validate().is_ok() {
        &scene.mesh
    } else {
        &empty
    };
    let walls = section(mesh, Category::WALL, cut.walls);
    let railings = section(mesh, Category::RAILING, cut.railings);
    let doors = section(mesh, Category::DOOR, cut.walls);
    let windows = match Category::from_name("window") {
        Some(c) => section(mesh, c, cut.windows),
        None => Vec::new(),
    };
    let treads_up = treads(mesh, fl.z_min + 0.02, fl.z_max - 0.02);
    let below = gt.floors.iter().find(|f| f.index + 1 == fl.index);
    let treads_down = match below {
        Some(b) => treads(mesh, b.z_min + 0.02, b.z_max - 0.02),
        None => Vec::new(),
    };
    let viewpoints = floor_viewpoints(scene, fl);

    // The frame: the bounding box of what is drawn, in metres.
    let mut bounds = Bounds::default();
    for r in gt
        .rooms
        .iter()
        .filter(|r| style.common_frame || r.floor == fl.index)
    {
        r.polygon.iter().for_each(|p| bounds.add(*p));
    }
    for loop_ in walls.iter().chain(&railings) {
        loop_.iter().for_each(|p| bounds.add(*p));
    }
    for t in treads_up.iter().chain(&treads_down) {
        t.outline.iter().for_each(|p| bounds.add(*p));
    }
    for &i in &viewpoints {
        let p = scene.graph.viewpoint(i).position;
        bounds.add([p[0], p[1]]);
    }
    if style.common_frame {
        // Everything of every floor: the whole mesh and every viewpoint.
        if let Some((lo, hi)) = mesh.bounds() {
            bounds.add([lo[0] as f64, lo[1] as f64]);
            bounds.add([hi[0] as f64, hi[1] as f64]);
        }
        for v in scene.graph.viewpoints() {
            bounds.add([v.position[0], v.position[1]]);
        }
    }
    let bounds = bounds.or_unit();

    let title = title_of(scene, fl);
    // With a common frame, the widest title of all floors sets the width, so that every
    // floor's picture has the same size.
    let widest = if style.common_frame {
        gt.floors
            .iter()
            .map(|f| title_of(scene, f))
            .max_by_key(|t| t.chars().count())
            .unwrap_or_else(|| title.clone())
    } else {
        title.clone()
    };
    let rooms: Vec<_> = gt.rooms.iter().filter(|r| r.floor == fl.index).collect();
    let objects_shown = style.show_objects
        && gt
            .objects
            .iter()
            .any(|o| gt.rooms.get(o.room).is_some_and(|r| r.floor == fl.index));
    let legend = legend_of(&PlanMarks {
        rooms: !rooms.is_empty(),
        room_ids: style.label_rooms && !rooms.is_empty(),
        walls: !walls.is_empty() || !rooms.is_empty(),
        doors: !doors.is_empty(),
        windows: !windows.is_empty(),
        railings: !railings.is_empty(),
        open_plan: rooms.iter().any(|r| !r.open_to.is_empty()),
        objects: objects_shown,
        graph: style.show_graph && !viewpoints.is_empty(),
        stairs_up: !treads_up.is_empty(),
        stairs_down: !treads_down.is_empty(),
    });
    // With a common frame, the band is that of a legend of every kind of mark, so that every
    // floor's picture has the same size whatever its own legend lists.
    let measure = if style.common_frame {
        legend_of(&PlanMarks::every())
    } else {
        legend.clone()
    };
    let frame = Frame::fit(&bounds, &style.frame_style(), &widest, Some(&measure))?;
    let mut pixmap = new_pixmap(&frame)?;
    let mut canvas = Canvas {
        pixmap: &mut pixmap,
        frame: &frame,
    };

    // 1. Rooms.
    for r in &rooms {
        let c = room_colour(r.room_type);
        canvas.fill_polygon(&r.polygon, [c[0], c[1], c[2], 255]);
    }
    for r in &rooms {
        for &j in r.open_to.iter().filter(|&&j| j > r.id) {
            let Some(other) = gt.rooms.iter().find(|o| o.id == j && o.floor == fl.index) else {
                continue;
            };
            for (a, b) in shared_edges(&r.polygon, &other.polygon) {
                canvas.line(a, b, 1.5, [90, 90, 100, 255], Some(&[7.0, 5.0]));
            }
        }
    }
    // With no wall in the mesh (a hand-made scene), the room outlines stand in for walls.
    if walls.is_empty() {
        for r in &rooms {
            canvas.stroke_polygon(&r.polygon, 2.0, WALL);
        }
    }

    // 2. Stairs.
    let mut placer = LabelPlacer::new(frame.width, frame.height);
    draw_stairs_up(&mut canvas, &treads_up, &mut placer);
    draw_stairwell(&mut canvas, &treads_down, &mut placer);

    // 3. Objects, lowest top first, so that what is higher covers what is below it.
    let mut objects: Vec<_> = if style.show_objects {
        gt.objects
            .iter()
            .filter(|o| gt.rooms.get(o.room).is_some_and(|r| r.floor == fl.index))
            .collect()
    } else {
        Vec::new()
    };
    objects.sort_by(|a, b| a.obb.aabb().1[2].total_cmp(&b.obb.aabb().1[2]));
    for o in &objects {
        let (lo, _) = o.obb.aabb();
        let foot = o.obb.footprint();
        let c = o.category.colour();
        if lo[2] > fl.z_min + 1.8 {
            canvas.stroke_polygon(&foot, 1.0, [c[0] / 2, c[1] / 2, c[2] / 2, 255]);
            canvas.stroke_polygon_dashed(&foot, 1.0, [60, 60, 60, 200], &[3.0, 2.0]);
        } else {
            canvas.fill_polygon(&foot, [c[0], c[1], c[2], 235]);
            canvas.stroke_polygon(&foot, 1.0, [40, 40, 45, 255]);
        }
    }

    // 4. Walls and railings.
    canvas.fill_loops(&walls, WALL);
    canvas.fill_loops(&railings, RAILING);
    canvas.fill_loops(&doors, DOOR_FRAME);
    canvas.fill_loops(&windows, WINDOW);

    // 5. The navigation graph.
    if style.show_graph {
        draw_graph(&mut canvas, scene, &viewpoints, &mut placer);
    }

    // 6. Labels: the annotations' bands first, then rooms (the smallest, with the fewest
    // spots, first), then objects (the largest first) where they cover nothing.
    if style.show_annotations {
        let title_h = glyphs::text_size(&title, style.label_scale.clamp(1, 8)).1;
        placer.block(PxBox::new(0, 0, frame.width, title_h + 16));
    }
    if style.label_rooms {
        let mut by_area = rooms.clone();
        let area = |r: &&crate::scene::Room| crate::geometry::polygon_area(&r.polygon).abs();
        by_area.sort_by(|a, b| area(a).total_cmp(&area(b)));
        for r in by_area {
            draw_room_label(&mut canvas, r, style.label_scale, &mut placer);
        }
    }
    if style.show_objects && style.label_objects {
        let mut by_size: Vec<_> = objects.iter().collect();
        let area = |o: &&&crate::scene::SceneObject| o.obb.radii[0] * o.obb.radii[1];
        by_size.sort_by(|a, b| area(b).total_cmp(&area(a)));
        for o in by_size {
            draw_object_label(&mut canvas, &o.name, &o.obb, &mut placer);
        }
    }
    if style.show_annotations {
        draw_title(&mut canvas, &title, style.label_scale);
        if let Some(b) = draw_legend(&mut canvas, &legend) {
            placer.record(LabelKind::Legend, b);
        }
        draw_scale_bar(&mut canvas);
        draw_north_arrow(&mut canvas);
    }
    Ok((pixmap, frame, placer))
}

/// What a floor plan shows, for its legend.
struct PlanMarks {
    rooms: bool,
    room_ids: bool,
    walls: bool,
    doors: bool,
    windows: bool,
    railings: bool,
    open_plan: bool,
    objects: bool,
    graph: bool,
    stairs_up: bool,
    stairs_down: bool,
}

impl PlanMarks {
    /// Every kind of mark.
    fn every() -> Self {
        Self {
            rooms: true,
            room_ids: true,
            walls: true,
            doors: true,
            windows: true,
            railings: true,
            open_plan: true,
            objects: true,
            graph: true,
            stairs_up: true,
            stairs_down: true,
        }
    }
}

/// The legend of a floor plan: an entry for each kind of mark the plan has.
fn legend_of(m: &PlanMarks) -> Legend {
    // At the scale of the ids and object labels it explains.
    let mut l = Legend::new(1);
    let swatch = |c: [u8; 4]| LegendKey::Swatch {
        fill: c,
        outline: [40, 40, 45, 255],
    };
    if m.room_ids {
        l.push(
            LegendKey::Text {
                text: "#7".into(),
                colour: [60, 60, 70, 255],
            },
            "room id, beside the colour of its viewpoints",
        );
    } else if m.rooms {
        let c = room_colour(crate::RoomType::LivingRoom);
        l.push(swatch([c[0], c[1], c[2], 255]), "room, coloured by type");
    }
    if m.walls {
        l.push(swatch(WALL), "wall");
    }
    if m.doors {
        l.push(swatch(DOOR_FRAME), "door frame");
    }
    if m.windows {
        l.push(swatch(WINDOW), "window");
    }
    if m.railings {
        l.push(swatch(RAILING), "railing");
    }
    if m.open_plan {
        l.push(
            LegendKey::Line {
                colour: [90, 90, 100, 255],
                width: 1.5,
                dashed: true,
            },
            "open-plan boundary",
        );
    }
    if m.objects {
        l.push(swatch([188, 189, 34, 235]), "object, coloured by category");
        l.push(
            LegendKey::DashedSquare {
                colour: [60, 60, 60, 255],
            },
            "object hanging high",
        );
    }
    if m.graph {
        l.push(
            LegendKey::Dot {
                fill: [31, 119, 180, 255],
                outline: [255, 255, 255, 255],
            },
            "viewpoint, coloured by room",
        );
        l.push(
            LegendKey::Line {
                colour: EDGE,
                width: 1.2,
                dashed: false,
            },
            "navigation edge",
        );
        l.push(
            LegendKey::Line {
                colour: [40, 40, 160, 220],
                width: 1.5,
                dashed: true,
            },
            "edge to another floor",
        );
    }
    if m.stairs_up {
        l.push(
            LegendKey::Text {
                text: "UP".into(),
                colour: INK,
            },
            "stairs up",
        );
    }
    if m.stairs_down {
        l.push(
            LegendKey::Text {
                text: "DN".into(),
                colour: INK,
            },
            "stairwell down",
        );
    }
    l
}

/// Renders one floor as PNG bytes.
pub fn floor_png(scene: &Scene, floor: usize, style: &TopDownStyle) -> Result<Vec<u8>> {
    let pixmap = render_floor(scene, floor, style)?;
    encode(&pixmap, &PathBuf::from(format!("floor_{floor}.png")))
}

/// Writes one picture per floor, `floor_<k>.png`, into `dir` (created when missing), and
/// returns their paths, lowest floor first.
pub fn write_floor_pngs(scene: &Scene, dir: &Path, style: &TopDownStyle) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| SceneError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for f in &scene.ground_truth.floors {
        let path = dir.join(format!("floor_{}.png", f.index));
        let bytes = encode(&render_floor(scene, f.index, style)?, &path)?;
        std::fs::write(&path, bytes).map_err(|source| SceneError::Io {
            path: path.clone(),
            source,
        })?;
        out.push(path);
    }
    Ok(out)
}

/// The title line of a floor's picture.
fn title_of(scene: &Scene, fl: &Floor) -> String {
    let plural = |n: usize, one: &str| {
        if n == 1 {
            format!("1 {one}")
        } else {
            format!("{n} {one}s")
        }
    };
    let rooms = scene
        .ground_truth
        .rooms
        .iter()
        .filter(|r| r.floor == fl.index)
        .count();
    format!(
        "{} \u{2014} floor {} ({}, {})",
        scene.id(),
        fl.index,
        plural(rooms, "room"),
        plural(floor_viewpoints(scene, fl).len(), "viewpoint")
    )
}

fn find_floor(scene: &Scene, floor: usize) -> Result<&Floor> {
    let floors = &scene.ground_truth.floors;
    floors.iter().find(|f| f.index == floor).ok_or_else(|| {
        let have: Vec<String> = floors.iter().map(|f| f.index.to_string()).collect();
        SceneError::Config(format!(
            "scene {}: no floor {floor} to draw (its floors are [{}])",
            scene.id(),
            have.join(", ")
        ))
    })
}

/// The heights at which the mesh is cut for walls (and door frames), railings and windows.
struct CutHeights {
    walls: f64,
    railings: f64,
    windows: f64,
}

impl CutHeights {
    fn of(fl: &Floor, style: &TopDownStyle) -> Self {
        // A small odd offset keeps the cut off the heights vertices are usually placed at.
        let top = fl.z_min + fl.ceiling - 0.05;
        Self {
            walls: (fl.z_min + style.wall_cut_height + 0.0123).min(top),
            railings: (fl.z_min + 0.5 + 0.0123).min(top),
            windows: (fl.z_min + 1.2 + 0.0123).min(top),
        }
    }
}

/// The viewpoints of a floor: cameras within `[z_min + 0.5, z_max + 0.5)`.
fn floor_viewpoints(scene: &Scene, fl: &Floor) -> Vec<usize> {
    (0..scene.graph.len())
        .filter(|&i| on_floor(scene.graph.viewpoint(i).position[2], fl))
        .collect()
}

fn on_floor(camera_z: f64, fl: &Floor) -> bool {
    camera_z >= fl.z_min + 0.5 && camera_z < fl.z_max + 0.5
}

// ---------------------------------------------------------------------------------------------
// Geometry from the mesh.

/// A point quantised to 0.1 mm.
type Key = (i64, i64);
/// A directed segment of the floor plane.
type Segment2 = ([f64; 2], [f64; 2]);

/// Quantises a point to 0.1 mm, so that corners computed twice meet exactly.
fn key(p: [f64; 2]) -> Key {
    ((p[0] * 1e4).round() as i64, (p[1] * 1e4).round() as i64)
}

/// The outlines where the horizontal plane at height `z` cuts the triangles of a category:
/// closed loops, counter-clockwise around solid material for a closed mesh with outward
/// normals, so that filling them with the non-zero rule fills the cut material.
///
/// Each triangle crossing the plane gives one segment, oriented so that the solid lies on its
/// left; segments are then chained end to start. A vertex exactly on the plane counts as above
/// it, so every crossing triangle gives exactly two crossing edges.
fn section(mesh: &TriMesh, category: Category, z: f64) -> Vec<Vec<[f64; 2]>> {
    let mut segments: Vec<Segment2> = Vec::new();
    for i in 0..mesh.len() {
        if mesh.categories.get(i) != Some(&category) {
            continue;
        }
        let t = mesh.triangle(i);
        let v: [[f64; 3]; 3] = t.map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]);
        let above = v.map(|p| p[2] >= z);
        if above.iter().all(|&a| a) || above.iter().all(|&a| !a) {
            continue;
        }
        let mut pts = Vec::with_capacity(2);
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            if above[a] != above[b] {
                // Interpolate from the lower to the upper end, so that both triangles sharing
                // the edge compute the same point.
                let (lo, hi) = if v[a][2] < v[b][2] {
                    (v[a], v[b])
                } else {
                    (v[b], v[a])
                };
                let s = (z - lo[2]) / (hi[2] - lo[2]);
                pts.push([lo[0] + s * (hi[0] - lo[0]), lo[1] + s * (hi[1] - lo[1])]);
            }
        }
        if pts.len() != 2 {
            continue;
        }
        let n = mesh.normal(i);
        // Walking along z × n keeps the outward normal on the right, the solid on the left.
        let d = [-(n[1] as f64), n[0] as f64];
        let (mut p, mut q) = (pts[0], pts[1]);
        if (q[0] - p[0]) * d[0] + (q[1] - p[1]) * d[1] < 0.0 {
            std::mem::swap(&mut p, &mut q);
        }
        if key(p) != key(q) {
            segments.push((p, q));
        }
    }
    chain(&segments)
}

/// Chains directed segments end to start into loops (or open chains where the mesh has holes).
fn chain(segments: &[Segment2]) -> Vec<Vec<[f64; 2]>> {
    let mut by_start: HashMap<Key, Vec<usize>> = HashMap::new();
    for (i, s) in segments.iter().enumerate() {
        by_start.entry(key(s.0)).or_default().push(i);
    }
    let mut used = vec![false; segments.len()];
    let mut loops = Vec::new();
    for first in 0..segments.len() {
        if used[first] {
            continue;
        }
        used[first] = true;
        let start = key(segments[first].0);
        let mut pts = vec![segments[first].0];
        let mut end = segments[first].1;
        loop {
            if key(end) == start {
                break;
            }
            pts.push(end);
            let next = by_start
                .get(&key(end))
                .and_then(|c| c.iter().copied().find(|&j| !used[j]));
            match next {
                Some(j) => {
                    used[j] = true;
                    end = segments[j].1;
                }
                None => break,
            }
        }
        let pts = drop_collinear(pts);
        if pts.len() >= 3 {
            loops.push(pts);
        }
    }
    loops
}

/// A closed polyline without the points that lie on the line through their neighbours.
fn drop_collinear(pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let n = pts.len();
    if n < 4 {
        return pts;
    }
    let keep: Vec<[f64; 2]> = (0..n)
        .filter(|&i| {
            let (a, b, c) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
            let len = ((c[0] - a[0]).powi(2) + (c[1] - a[1]).powi(2)).sqrt();
            // Distance of b from the line a–c, under 0.1 mm.
            len == 0.0 || cross2(a, b, c).abs() / len > 1e-4
        })
        .map(|i| pts[i])
        .collect();
    if keep.len() >= 3 {
        keep
    } else {
        pts
    }
}

/// One step's walking surface: the outline of the up-facing stairs triangles at one height.
#[derive(Debug, Clone)]
struct Tread {
    /// Its height.
    z: f64,
    /// Its outline (the boundary of its triangles).
    outline: Vec<[f64; 2]>,
    /// Its triangles, projected.
    triangles: Vec<[[f64; 2]; 3]>,
}

impl Tread {
    fn centre(&self) -> [f64; 2] {
        let n = self.outline.len().max(1) as f64;
        let (x, y) = self
            .outline
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
        [x / n, y / n]
    }

    fn bounds(&self) -> Bounds {
        let mut b = Bounds::default();
        self.outline.iter().for_each(|p| b.add(*p));
        b
    }
}

/// The treads of stairs whose walking surface lies strictly between `z_lo` and `z_hi`.
fn treads(mesh: &TriMesh, z_lo: f64, z_hi: f64) -> Vec<Tread> {
    // Up-facing stairs triangles, grouped by height (cm) and then by shared corners.
    let mut by_height: HashMap<i64, Vec<[[f64; 3]; 3]>> = HashMap::new();
    for i in 0..mesh.len() {
        if mesh.categories.get(i) != Some(&Category::STAIRS) || mesh.normal(i)[2] < 0.9 {
            continue;
        }
        let t = mesh
            .triangle(i)
            .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]);
        let z = (t[0][2] + t[1][2] + t[2][2]) / 3.0;
        if z > z_lo && z < z_hi {
            by_height
                .entry((z * 100.0).round() as i64)
                .or_default()
                .push(t);
        }
    }
    let mut out = Vec::new();
    let mut heights: Vec<_> = by_height.into_iter().collect();
    heights.sort_by_key(|(h, _)| *h);
    for (_, tris) in heights {
        // Components of triangles sharing a corner.
        let mut parent: Vec<usize> = (0..tris.len()).collect();
        fn find(p: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while p[r] != r {
                r = p[r];
            }
            p[i] = r;
            r
        }
        let mut corner_owner: HashMap<Key, usize> = HashMap::new();
        for (i, t) in tris.iter().enumerate() {
            for c in t {
                let k = key([c[0], c[1]]);
                if let Some(&j) = corner_owner.get(&k) {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a] = b;
                } else {
                    corner_owner.insert(k, i);
                }
            }
        }
        let mut groups: HashMap<usize, Vec<usize>> = HashMap::new();
        for i in 0..tris.len() {
            let r = find(&mut parent, i);
            groups.entry(r).or_default().push(i);
        }
        let mut groups: Vec<Vec<usize>> = groups.into_values().collect();
        groups.sort();
        for g in groups {
            let projected: Vec<[[f64; 2]; 3]> =
                g.iter().map(|&i| tris[i].map(|p| [p[0], p[1]])).collect();
            let z = g.iter().map(|&i| tris[i][0][2]).sum::<f64>() / g.len() as f64;
            let outline = boundary(&projected).into_iter().max_by_key(|l| l.len());
            if let Some(outline) = outline {
                out.push(Tread {
                    z,
                    outline,
                    triangles: projected,
                });
            }
        }
    }
    out
}

/// The boundary loops of a set of projected triangles: edges used by one triangle only,
/// oriented counter-clockwise and chained.
fn boundary(triangles: &[[[f64; 2]; 3]]) -> Vec<Vec<[f64; 2]>> {
    let mut edges: HashMap<(Key, Key), Segment2> = HashMap::new();
    for t in triangles {
        let ccw = cross2(t[0], t[1], t[2]) >= 0.0;
        let t = if ccw { *t } else { [t[0], t[2], t[1]] };
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            // An edge used in both directions is inside the set.
            if edges.remove(&(key(b), key(a))).is_none() {
                edges.insert((key(a), key(b)), (a, b));
            }
        }
    }
    let mut segs: Vec<_> = edges.into_values().collect();
    segs.sort_by(|a, b| {
        (a.0[0], a.0[1])
            .partial_cmp(&(b.0[0], b.0[1]))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    chain(&segs)
}

fn cross2(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Groups treads into flights: treads whose bounds touch, lowest first within each flight.
fn flights(treads: &[Tread]) -> Vec<Vec<&Tread>> {
    let mut parent: Vec<usize> = (0..treads.len()).collect();
    fn find(p: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while p[r] != r {
            r = p[r];
        }
        p[i] = r;
        r
    }
    for i in 0..treads.len() {
        for j in i + 1..treads.len() {
            if (treads[i].z - treads[j].z).abs() < 0.45
                && treads[i].bounds().touches(&treads[j].bounds(), 0.01)
            {
                let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                parent[a] = b;
            }
        }
    }
    let mut groups: HashMap<usize, Vec<&Tread>> = HashMap::new();
    for (i, t) in treads.iter().enumerate() {
        let r = find(&mut parent, i);
        groups.entry(r).or_default().push(t);
    }
    let mut out: Vec<Vec<&Tread>> = groups.into_values().collect();
    for f in &mut out {
        f.sort_by(|a, b| a.z.total_cmp(&b.z));
    }
    out.sort_by(|a, b| {
        let (ca, cb) = (a[0].centre(), b[0].centre());
        (ca[0], ca[1])
            .partial_cmp(&(cb[0], cb[1]))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    out
}

/// The pieces of edges two polygons share (collinear, overlapping, at least 1 cm long).
fn shared_edges(a: &[[f64; 2]], b: &[[f64; 2]]) -> Vec<Segment2> {
    let mut out = Vec::new();
    let eps = 1e-3;
    for i in 0..a.len() {
        let (p, q) = (a[i], a[(i + 1) % a.len()]);
        let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        if len < eps {
            continue;
        }
        let u = [(q[0] - p[0]) / len, (q[1] - p[1]) / len];
        for j in 0..b.len() {
            let (r, s) = (b[j], b[(j + 1) % b.len()]);
            // Both ends of the other edge on this edge's line.
            let off = |x: [f64; 2]| (x[0] - p[0]) * u[1] - (x[1] - p[1]) * u[0];
            if off(r).abs() > eps || off(s).abs() > eps {
                continue;
            }
            let along = |x: [f64; 2]| (x[0] - p[0]) * u[0] + (x[1] - p[1]) * u[1];
            let (t0, t1) = (along(r).min(along(s)), along(r).max(along(s)));
            let (lo, hi) = (t0.max(0.0), t1.min(len));
            if hi - lo > 0.01 {
                out.push((
                    [p[0] + lo * u[0], p[1] + lo * u[1]],
                    [p[0] + hi * u[0], p[1] + hi * u[1]],
                ));
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The parts of the picture.

fn draw_stairs_up(canvas: &mut Canvas, treads: &[Tread], placer: &mut LabelPlacer) {
    for t in treads {
        canvas.fill_polygon(&t.outline, TREAD_FILL);
    }
    for t in treads {
        canvas.stroke_polygon(&t.outline, 1.0, TREAD_LINE);
    }
    for flight in flights(treads) {
        let (first, last) = (flight[0], flight[flight.len() - 1]);
        let a = canvas.frame.px(first.centre());
        let b = canvas.frame.px(last.centre());
        canvas.arrow_px(a, b, 1.5, 9.0, INK);
        placer.block_line(a, b, 9.0);
        placer.block(mark_box("UP", a));
        glyphs::draw_text_anchored(
            canvas.pixmap,
            "UP",
            a.0.round() as i32,
            a.1.round() as i32,
            Anchor::Center,
            1,
            INK,
            Backdrop::Box {
                colour: [255, 255, 255, 230],
                padding: 1,
            },
        );
    }
}

/// The stairwell on the floor above a flight: the hole hatched, its outline and a "DN" arrow.
fn draw_stairwell(canvas: &mut Canvas, treads: &[Tread], placer: &mut LabelPlacer) {
    if treads.is_empty() {
        return;
    }
    let (w, h) = (canvas.pixmap.width(), canvas.pixmap.height());
    for flight in flights(treads) {
        let tris: Vec<[[f64; 2]; 3]> = flight
            .iter()
            .flat_map(|t| t.triangles.iter().copied())
            .collect();
        let mut pb = PathBuilder::new();
        for t in &tris {
            canvas.add_polygon(&mut pb, t);
        }
        let Some(path) = pb.finish() else { continue };
        let Some(mut mask) = Mask::new(w, h) else {
            continue;
        };
        mask.fill_path(&path, FillRule::Winding, true, Transform::identity());
        canvas.pixmap.fill_path(
            &path,
            &paint([236, 236, 240, 255]),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
        // Diagonal hatching clipped to the hole.
        let b = path.bounds();
        let step = 7.0;
        let span = b.width() + b.height();
        let mut pb = PathBuilder::new();
        let mut s = -span;
        while s < span {
            pb.move_to(b.left() + s, b.bottom());
            pb.line_to(b.left() + s + b.height(), b.top());
            s += step;
        }
        if let Some(hatch) = pb.finish() {
            canvas.pixmap.stroke_path(
                &hatch,
                &paint(HATCH),
                &stroke(1.0, None),
                Transform::identity(),
                Some(&mask),
            );
        }
        for outline in boundary(&tris) {
            canvas.stroke_polygon(&outline, 1.5, TREAD_LINE);
        }
        let (top, bottom) = (flight[flight.len() - 1], flight[0]);
        let a = canvas.frame.px(top.centre());
        let z = canvas.frame.px(bottom.centre());
        canvas.arrow_px(a, z, 1.5, 9.0, INK);
        placer.block_line(a, z, 9.0);
        placer.block(mark_box("DN", a));
        glyphs::draw_text_anchored(
            canvas.pixmap,
            "DN",
            a.0.round() as i32,
            a.1.round() as i32,
            Anchor::Center,
            1,
            INK,
            Backdrop::Box {
                colour: [255, 255, 255, 230],
                padding: 1,
            },
        );
    }
}

/// The box of a stair mark's text centred on `at`, with its backdrop.
fn mark_box(text: &str, at: (f32, f32)) -> PxBox {
    let (w, h) = glyphs::text_size(text, 1);
    PxBox::centred(at.0, at.1, w + 2, h + 2)
}

fn draw_graph(canvas: &mut Canvas, scene: &Scene, viewpoints: &[usize], placer: &mut LabelPlacer) {
    let graph = &scene.graph;
    let here: std::collections::HashSet<usize> = viewpoints.iter().copied().collect();
    let xy = |i: usize| {
        let p = graph.viewpoint(i).position;
        [p[0], p[1]]
    };
    for &i in viewpoints {
        for e in graph.neighbours(i) {
            if here.contains(&e.to) {
                if e.to > i {
                    canvas.line(xy(i), xy(e.to), 1.2, EDGE, None);
                }
            } else if e.to < graph.len() {
                canvas.line(xy(i), xy(e.to), 1.5, [40, 40, 160, 220], Some(&[4.0, 3.0]));
            }
        }
    }
    for &i in viewpoints {
        let c = match scene.viewpoint_rooms.get(i) {
            Some(&r) => room_marker_colour(r),
            None => [0, 0, 0],
        };
        let p = canvas.frame.px(xy(i));
        canvas.disc_px(p, 3.5, [c[0], c[1], c[2], 255], Some([255, 255, 255, 255]));
        placer.avoid(PxBox::around(p.0, p.1, 4.5));
    }
}

/// Draws a room's type and id inside the room, as near its [`label_point`] as is free: at the
/// style's scale, else at scale 1, else abbreviated; left out when none fits.
fn draw_room_label(
    canvas: &mut Canvas,
    room: &crate::scene::Room,
    scale: u32,
    placer: &mut LabelPlacer,
) {
    let scale = scale.clamp(1, 8);
    let full = room.room_type.name();
    let short = abbreviate(full);
    let id = format!("#{}", room.id);
    let (iw, ih) = glyphs::text_size(&id, 1);
    let swatch = ih as i32 - 2;
    let row_w = (swatch + 3) as u32 + iw;
    // Each form: the name, its scale, and the block (name over the id row) with its halo.
    let mut forms: Vec<(&str, u32)> = vec![(full, scale)];
    if scale > 1 {
        forms.push((full, 1));
    }
    if let Some(s) = &short {
        forms.push((s, 1));
    }
    let block = |(name, s): (&str, u32)| {
        let (w, h) = glyphs::text_size(name, s);
        (w.max(row_w) + 2 * s, h + 3 + ih + 2 * s)
    };
    let sizes: Vec<(u32, u32)> = forms.iter().map(|&f| block(f)).collect();
    let region = canvas.frame.px_polygon(&room.polygon);
    let at = canvas.frame.px(label_point(room));
    let Some((k, b)) = placer.place_in(LabelKind::Room, &region, at, &sizes) else {
        return;
    };
    let (name, s) = forms[k];
    let (w, h) = glyphs::text_size(name, s);
    let cx = (b.x0 + b.x1) / 2;
    let top = b.y0 + s as i32;
    glyphs::draw_text(
        canvas.pixmap,
        name,
        cx - w as i32 / 2,
        top,
        s,
        INK,
        Some(HALO),
    );
    // The id, after a swatch of the colour of the room's viewpoint dots.
    let left = cx - row_w as i32 / 2;
    let id_top = top + h as i32 + 3;
    let m = room_marker_colour(room.id);
    canvas.rect_px(
        left as f32 - 1.0,
        id_top as f32,
        swatch as f32 + 2.0,
        swatch as f32 + 2.0,
        [255, 255, 255, 255],
    );
    canvas.rect_px(
        left as f32,
        id_top as f32 + 1.0,
        swatch as f32,
        swatch as f32,
        [m[0], m[1], m[2], 255],
    );
    glyphs::draw_text(
        canvas.pixmap,
        &id,
        left + swatch + 3,
        id_top,
        1,
        [60, 60, 70, 255],
        Some(HALO),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::category::RoomType;
    use crate::geometry::Obb;
    use crate::mesh::Surface;
    use crate::navgraph::{NavGraph, Viewpoint};
    use crate::scene::{Door, DoorKind, GroundTruth, Room, SceneObject, GROUND_TRUTH_SCHEMA};

    /// Two rooms side by side (a kitchen open to a living room) and a bedroom with a door,
    /// walls as boxes with a lintel over the door, a table and a ceiling light.
    fn small_scene() -> Scene {
        let square =
            |x0: f64, y0: f64, x1: f64, y1: f64| vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
        let rooms = vec![
            Room {
                id: 0,
                floor: 0,
                room_type: RoomType::Kitchen,
                polygon: square(0.0, 0.0, 4.0, 4.0),
                open_to: vec![1],
            },
            Room {
                id: 1,
                floor: 0,
                room_type: RoomType::LivingRoom,
                polygon: square(4.0, 0.0, 9.0, 4.0),
                open_to: vec![0],
            },
            Room {
                id: 2,
                floor: 0,
                room_type: RoomType::Bedroom,
                polygon: square(0.0, 4.0, 9.0, 8.0),
                open_to: vec![],
            },
        ];
        let wall = Surface {
            category: Category::WALL,
            instance: 0,
            colour: [200, 200, 200],
        };
        let mut mesh = TriMesh::new();
        let t = 0.05;
        let mut wall_box =
            |lo: [f64; 3], hi: [f64; 3]| mesh.push_box(&Obb::from_corners(lo, hi), wall);
        // Outline.
        wall_box([-t, -t, 0.0], [9.0 + t, t, 2.7]);
        wall_box([-t, 8.0 - t, 0.0], [9.0 + t, 8.0 + t, 2.7]);
        wall_box([-t, -t, 0.0], [t, 8.0 + t, 2.7]);
        wall_box([9.0 - t, -t, 0.0], [9.0 + t, 8.0 + t, 2.7]);
        // The wall between the bedroom and the open space, a door from x = 2 to 3 with a lintel.
        wall_box([0.0, 4.0 - t, 0.0], [2.0, 4.0 + t, 2.7]);
        wall_box([2.0, 4.0 - t, 2.1], [3.0, 4.0 + t, 2.7]);
        wall_box([3.0, 4.0 - t, 0.0], [9.0, 4.0 + t, 2.7]);
        let objects = vec![
            SceneObject {
                id: 1,
                category: Category::from_name("table").unwrap(),
                name: "dining table".into(),
                room: 0,
                obb: Obb::upright([2.0, 2.0, 0.375], 0.3, [0.8, 0.45, 0.375]),
            },
            SceneObject {
                id: 2,
                category: Category::from_name("lighting").unwrap(),
                name: "ceiling light".into(),
                room: 2,
                obb: Obb::upright([6.0, 6.0, 2.6], 0.0, [0.2, 0.2, 0.1]),
            },
        ];
        let vp = |id: &str, x: f64, y: f64| Viewpoint {
            id: id.into(),
            position: [x, y, 1.5],
            height: Some(1.5),
        };
        let graph = NavGraph::new(
            "tiny",
            vec![vp("a", 1.0, 1.0), vp("b", 6.5, 2.0), vp("c", 2.5, 6.0)],
            &[(0, 1), (0, 2)],
        );
        Scene {
            ground_truth: GroundTruth {
                schema: GROUND_TRUTH_SCHEMA.into(),
                scene: "tiny".into(),
                floors: vec![Floor {
                    index: 0,
                    z_min: 0.0,
                    z_max: 3.0,
                    ceiling: 2.7,
                }],
                rooms,
                doors: vec![Door {
                    kind: DoorKind::Door,
                    rooms: [0, 2],
                    segment: [[2.0, 4.0], [3.0, 4.0]],
                    z: 0.0,
                    height: 2.1,
                }],
                objects,
            },
            mesh,
            graph,
            viewpoint_rooms: vec![0, 1, 2],
        }
    }

    fn rgba(p: &Pixmap, x: f32, y: f32) -> [u8; 4] {
        let c = p
            .pixel(x.round() as u32, y.round() as u32)
            .expect("inside the picture");
        [c.red(), c.green(), c.blue(), c.alpha()]
    }

    #[test]
    fn png_bytes_decode_to_the_rendered_size() {
        let scene = small_scene();
        let style = TopDownStyle::default();
        let pixmap = render_floor(&scene, 0, &style).unwrap();
        let bytes = floor_png(&scene, 0, &style).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let back = Pixmap::decode_png(&bytes).unwrap();
        assert_eq!(
            (back.width(), back.height()),
            (pixmap.width(), pixmap.height())
        );
        // 9 m × 8 m at 40 px/m plus margins and the title and footer bands.
        assert!(pixmap.width() >= 9 * 40 && pixmap.height() >= 8 * 40);
    }

    #[test]
    fn an_unknown_floor_is_a_config_error() {
        let scene = small_scene();
        let err = render_floor(&scene, 3, &TopDownStyle::default()).unwrap_err();
        assert!(matches!(err, SceneError::Config(_)), "{err}");
        assert!(err.to_string().contains("no floor 3"), "{err}");
        assert!(floor_png(&scene, 1, &TopDownStyle::default()).is_err());
    }

    #[test]
    fn walls_are_cut_with_door_gaps_open_and_labels_drawn() {
        let scene = small_scene();
        let style = TopDownStyle {
            show_graph: false,
            ..TopDownStyle::default()
        };
        let (p, frame, _) = render(&scene, 0, &style).unwrap();
        // A wall pixel, and the door gap at (2.5, 4.0) left open (bedroom or kitchen colour).
        let (wx, wy) = frame.px([5.0, 4.0]);
        assert_eq!(rgba(&p, wx, wy), WALL);
        let (dx, dy) = frame.px([2.5, 4.0]);
        assert_ne!(rgba(&p, dx, dy), WALL, "the door gap is open");
        // Label ink near the living room's centroid.
        let (cx, cy) = frame.px([6.5, 2.0]);
        let mut ink = 0;
        for y in (cy as i32 - 20)..(cy as i32 + 20) {
            for x in (cx as i32 - 60)..(cx as i32 + 60) {
                if rgba(&p, x as f32, y as f32) == INK {
                    ink += 1;
                }
            }
        }
        assert!(ink > 30, "only {ink} label pixels near the centroid");
        // The kitchen keeps its pastel colour away from labels and objects.
        let (kx, ky) = frame.px([0.5, 3.5]);
        let k = room_colour(RoomType::Kitchen);
        assert_eq!(rgba(&p, kx, ky), [k[0], k[1], k[2], 255]);
    }

    #[test]
    fn sections_of_boxes_are_closed_counter_clockwise_loops() {
        let mut mesh = TriMesh::new();
        let s = Surface {
            category: Category::WALL,
            instance: 0,
            colour: [0, 0, 0],
        };
        mesh.push_box(&Obb::upright([1.0, 2.0, 1.0], 0.4, [1.0, 0.1, 1.0]), s);
        mesh.push_box(&Obb::from_corners([0.0, 0.0, 2.0], [1.0, 1.0, 2.5]), s);
        let loops = section(&mesh, Category::WALL, 0.7);
        assert_eq!(loops.len(), 1, "the high box is not cut");
        assert_eq!(loops[0].len(), 4);
        let area: f64 = crate::geometry::polygon_area(&loops[0]);
        assert!((area - 0.4).abs() < 1e-4, "area {area}");
        assert!(section(&mesh, Category::STAIRS, 0.7).is_empty());
    }

    #[test]
    fn writes_one_png_per_floor() {
        let scene = small_scene();
        let dir = std::env::temp_dir().join(format!("topdown_test_{}", std::process::id()));
        let paths = write_floor_pngs(&scene, &dir, &TopDownStyle::default()).unwrap();
        assert_eq!(paths, vec![dir.join("floor_0.png")]);
        assert!(Pixmap::load_png(&paths[0]).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
        // A directory that cannot be created is an IO error naming it.
        let bad = Path::new("/proc/no/such/dir");
        let err = write_floor_pngs(&scene, bad, &TopDownStyle::default()).unwrap_err();
        assert!(matches!(err, SceneError::Io { .. }), "{err}");
    }

    #[test]
    fn broken_inputs_do_not_panic() {
        let mut scene = small_scene();
        scene.mesh.triangles.push([999, 0, 1]);
        scene.viewpoint_rooms.clear();
        scene.ground_truth.objects[0].room = 77;
        scene.ground_truth.rooms[1].polygon = vec![[f64::NAN, 0.0], [1.0, f64::INFINITY]];
        scene.ground_truth.rooms[2].polygon.clear();
        let p = render_floor(&scene, 0, &TopDownStyle::default()).unwrap();
        assert!(p.width() > 0);
        let odd = TopDownStyle {
            pixels_per_metre: 0.001,
            margin_px: u32::MAX,
            max_side_px: 0,
            label_scale: 1000,
            ..TopDownStyle::default()
        };
        render_floor(&scene, 0, &odd).unwrap();
        let bad = TopDownStyle {
            pixels_per_metre: f32::NAN,
            ..TopDownStyle::default()
        };
        assert!(matches!(
            render_floor(&scene, 0, &bad),
            Err(SceneError::Config(_))
        ));
    }

    #[test]
    fn a_huge_house_is_scaled_to_the_cap() {
        let mut scene = small_scene();
        scene.ground_truth.rooms[2].polygon =
            vec![[0.0, 4.0], [300.0, 4.0], [300.0, 8.0], [0.0, 8.0]];
        let p = render_floor(&scene, 0, &TopDownStyle::default()).unwrap();
        assert!(p.width() <= 4096 && p.height() <= 4096);
        assert!(p.width() > 3000);
    }

    #[test]
    fn labels_of_l_shaped_rooms_stay_inside() {
        let room = Room {
            id: 0,
            floor: 0,
            room_type: RoomType::Hallway,
            // An L whose centroid lies in the notch's corner region.
            polygon: vec![
                [0.0, 0.0],
                [6.0, 0.0],
                [6.0, 1.0],
                [1.0, 1.0],
                [1.0, 6.0],
                [0.0, 6.0],
            ],
            open_to: vec![],
        };
        let p = label_point(&room);
        assert!(room.contains_xy(p), "{p:?}");
        let square = Room {
            polygon: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]],
            ..room
        };
        assert_eq!(label_point(&square), [2.0, 2.0]);
    }

    #[test]
    fn a_common_frame_lines_floors_up() {
        let mut scene = small_scene();
        scene.ground_truth.floors.push(Floor {
            index: 1,
            z_min: 3.0,
            z_max: 6.0,
            ceiling: 2.7,
        });
        scene.ground_truth.rooms.push(Room {
            id: 3,
            floor: 1,
            room_type: RoomType::Office,
            polygon: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]],
            open_to: vec![],
        });
        let own = TopDownStyle::default();
        let common = TopDownStyle {
            common_frame: true,
            ..own.clone()
        };
        let size = |p: Pixmap| (p.width(), p.height());
        let a = size(render_floor(&scene, 0, &own).unwrap());
        let b = size(render_floor(&scene, 1, &own).unwrap());
        assert!(b.1 < a.1, "{a:?} {b:?}");
        let a = size(render_floor(&scene, 0, &common).unwrap());
        let b = size(render_floor(&scene, 1, &common).unwrap());
        assert_eq!(a, b);
    }

    /// Renders real houses for a person to look at: `cargo test -p spatialnav-scenes
    /// render_sample_houses -- --ignored`, pictures in `$TOPDOWN_DIR` (default
    /// `<tmp>/topdown`).
    #[test]
    #[ignore]
    fn render_sample_houses() {
        let dir = std::env::var_os("TOPDOWN_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| std::env::temp_dir().join("topdown"));
        let seeds: Vec<u64> = std::env::var("SEEDS")
            .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
            .unwrap_or_else(|_| vec![1, 2, 3]);
        write_floor_pngs(&small_scene(), &dir.join("tiny"), &TopDownStyle::default()).unwrap();
        // A sheet of every glyph at scales 1 and 3.
        let chars: String = (' '..='~').chain("—–°×²→↑↓é".chars()).collect();
        let lines: Vec<String> = chars
            .chars()
            .collect::<Vec<_>>()
            .chunks(32)
            .map(|c| c.iter().collect())
            .collect();
        let text = lines.join("\n");
        let mut sheet = Pixmap::new(620, 200).unwrap();
        sheet.fill(tiny_skia::Color::WHITE);
        glyphs::draw_text(&mut sheet, &text, 4, 4, 1, INK, None);
        glyphs::draw_text(&mut sheet, &text, 4, 50, 3, INK, Some([255, 200, 0, 255]));
        sheet.save_png(dir.join("glyphs.png")).unwrap();
        for seed in seeds {
            let scene = match super::super::generate(seed, &super::super::HouseConfig::default()) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("seed {seed}: {e}");
                    continue;
                }
            };
            let style = TopDownStyle {
                pixels_per_metre: std::env::var("PPM")
                    .ok()
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(40.0),
                ..TopDownStyle::default()
            };
            for line in diagnose(&scene) {
                eprintln!("  {line}");
            }
            let t = std::time::Instant::now();
            let floors = scene.ground_truth.floors.len();
            for f in 0..floors {
                render_floor(&scene, f, &style).unwrap();
            }
            let render_ms = t.elapsed().as_secs_f64() * 1e3 / floors as f64;
            let t = std::time::Instant::now();
            let paths = write_floor_pngs(&scene, &dir.join(scene.id()), &style).unwrap();
            eprintln!(
                "seed {seed}: {} floors, {render_ms:.1} ms per floor to render, {:.1} ms per floor to render, encode and write: {:?}",
                paths.len(),
                t.elapsed().as_secs_f64() * 1e3 / paths.len() as f64,
                paths
            );
        }
    }

    /// Things a person looking at the pictures would want to check, as text.
    fn diagnose(scene: &Scene) -> Vec<String> {
        let gt = &scene.ground_truth;
        let mut out = Vec::new();
        let objs = &gt.objects;
        let lights = objs
            .iter()
            .filter(|o| o.category.name() == "lighting")
            .count();
        let names: Vec<&str> = objs
            .iter()
            .filter(|o| o.category.name() == "lighting")
            .map(|o| o.name.as_str())
            .collect();
        out.push(format!(
            "{} rooms, {} objects, {lights} lighting {names:?}",
            gt.rooms.len(),
            objs.len()
        ));
        for (i, a) in objs.iter().enumerate() {
            for b in &objs[i + 1..] {
                if a.obb.overlaps(&b.obb, 0.01) {
                    out.push(format!(
                        "overlap: #{} {} (room {}) and #{} {} (room {})",
                        a.id, a.name, a.room, b.id, b.name, b.room
                    ));
                }
            }
            let room = &gt.rooms[a.room];
            let c = a.obb.center;
            if !room.contains_xy([c[0], c[1]]) {
                out.push(format!(
                    "#{} {} centre outside its room {}",
                    a.id, a.name, a.room
                ));
            }
        }
        for d in &gt.doors {
            if d.kind == crate::scene::DoorKind::Stairs {
                continue;
            }
            let [p, q] = d.segment;
            let len = d.width();
            let u = [(q[0] - p[0]) / len, (q[1] - p[1]) / len];
            let c = d.center();
            let yaw = u[1].atan2(u[0]);
            let passage = Obb::upright([c[0], c[1], d.z + 1.0], yaw, [len / 2.0 - 0.05, 0.45, 0.8]);
            for o in objs {
                if o.obb.overlaps(&passage, 0.0) {
                    out.push(format!(
                        "door {:?} {:?} rooms {:?} blocked by #{} {}",
                        d.kind, d.segment, d.rooms, o.id, o.name
                    ));
                }
            }
        }
        for (i, v) in scene.graph.viewpoints().iter().enumerate() {
            let p = v.position;
            let floor_z = p[2] - v.height.unwrap_or(1.5);
            for o in objs {
                let (lo, hi) = o.obb.aabb();
                if lo[2] < floor_z + 1.6
                    && hi[2] > floor_z + 0.1
                    && o.obb
                        .contains([p[0], p[1], lo[2].max(floor_z + 0.1) + 0.01], 0.1)
                {
                    out.push(format!(
                        "viewpoint {i} ({}) inside #{} {}",
                        v.id, o.id, o.name
                    ));
                }
            }
            if let (Some(&r), Some(actual)) = (
                scene.viewpoint_rooms.get(i),
                gt.room_at([p[0], p[1], floor_z + 0.01]),
            ) {
                if r != actual {
                    out.push(format!(
                        "viewpoint {i} assigned room {r} but stands in room {actual}"
                    ));
                }
            }
        }
        out
    }
}
