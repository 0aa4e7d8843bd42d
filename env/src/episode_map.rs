//! Top-down plans for a person reading an episode (the report's trajectory pictures, not an
//! agent's observation): one picture per floor of a scan, and the frame that puts world points
//! and viewpoints on it.
//!
//! Design: what a plan shows depends on what the scan has, and is chosen here once for every
//! caller:
//! - a house (built-in, or a scene folder of a dataset from `spatialnav generate`): its
//!   architectural plan ([`house::topdown`]), with its navigation graph;
//! - a real Matterport3D scan (a navigation graph and REVERIE's boxes, no mesh): the scene
//!   graph built from the boxes ([`ScanGraph`]) drawn as rooms and objects, under the
//!   navigation graph's edges and viewpoints;
//! - a continuous scene: the house's plan where it has one (else a blank plan), under the
//!   navigable grid's places of that floor, in green.
//!
//! No path is drawn into a picture: one plan serves every episode of its scan and is written
//! once, and an episode's walked and reference paths are pixel positions
//! ([`ScanPlans::graph_paths`], [`ScanPlans::continuous_paths`]) that a page draws over it, so
//! that a report of thousands of episodes holds one picture per floor.

use std::collections::HashMap;

use spatialnav_scenes::draw::{blank_plan, PlanFrame};
use spatialnav_scenes::house::topdown::{self, TopDownStyle};
use spatialnav_scenes::ssg::render::{render_floor_framed, SsgStyle};
use spatialnav_scenes::{GroundTruth, NavGraph, Scene};
use tiny_skia::{Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::continuous::navgrid::NavGrid;
use crate::error::{EnvError, Result};
use crate::observe::observer::{builtin_house, read_house, scan_graph, SceneSource};
use crate::synthetic::house_dataset::SceneFiles;

/// What a floor's picture shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanKind {
    /// A house's architectural plan with its navigation graph.
    HousePlan,
    /// A real scan's scene graph (rooms and objects) with its navigation graph.
    SceneGraph,
    /// The navigable grid of a continuous scene (over the house's plan where it has one).
    NavigableGrid,
}

impl PlanKind {
    /// The kind in words, as a report captions it.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanKind::HousePlan => "house plan",
            PlanKind::SceneGraph => "scene graph and navigation graph",
            PlanKind::NavigableGrid => "navigable grid",
        }
    }
}

/// One floor's picture.
#[derive(Debug, Clone)]
pub struct FloorPlan {
    /// The floor (0 = lowest).
    pub floor: usize,
    /// What the picture shows.
    pub kind: PlanKind,
    /// A caption: the scan, the floor and what is drawn.
    pub title: String,
    /// The picture, PNG.
    pub png: Vec<u8>,
    /// World points to its pixels.
    pub frame: PlanFrame,
}

/// A point on one of a scan's plans: its floor and pixel position (x right, y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanPoint {
    /// The floor whose picture it is on.
    pub floor: usize,
    /// Pixels from the left.
    pub x: f32,
    /// Pixels from the top.
    pub y: f32,
}

/// An episode on its scan's plans.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodePaths {
    /// The poses walked, start first (a point each).
    pub walked: Vec<PlanPoint>,
    /// The reference path.
    pub reference: Vec<PlanPoint>,
    /// The goal.
    pub goal: Option<PlanPoint>,
    /// The success radius around the goal, in the goal floor's pixels.
    pub goal_radius_px: f64,
}

/// How a point's floor is found.
#[derive(Debug, Clone)]
enum Floors {
    /// By height, in the ground truth's storeys.
    Storeys(GroundTruth),
    /// Everything on one picture (a scene without storeys).
    One,
}

/// The plans of one scan and what places points on them.
#[derive(Debug, Clone)]
pub struct ScanPlans {
    /// The scan.
    pub scan: String,
    /// One picture per floor, lowest first.
    pub plans: Vec<FloorPlan>,
    /// Each viewpoint id's floor and position.
    viewpoints: HashMap<String, (usize, [f64; 3])>,
    floors: Floors,
}

/// How far below its storey's floor height a point may stand and still be on that storey (a
/// stair tread, a grid place's surface).
const TREAD_SLACK: f64 = 0.05;

/// The storey a height is on, allowing for [`TREAD_SLACK`].
fn storey_at(gt: &GroundTruth, z: f64) -> Option<usize> {
    gt.floor_at(z + TREAD_SLACK)
}

/// The plans' scale, in pixels per metre (the house plans' default is 40; a report shows many).
const PIXELS_PER_METRE: f32 = 32.0;

/// The navigable grid's places, drawn over the plan.
const GRID_FILL: [u8; 4] = [40, 170, 90, 80];

/// The navigation graph drawn over a real scan's scene graph.
const EDGE: [u8; 4] = [90, 90, 100, 200];
const VIEWPOINT: [u8; 4] = [40, 40, 50, 255];

fn paint(c: [u8; 4]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c[0], c[1], c[2], c[3]);
    p.anti_alias = true;
    p
}

fn encode(pixmap: &Pixmap, scan: &str, floor: usize) -> Result<Vec<u8>> {
    pixmap
        .encode_png()
        .map_err(|e| EnvError::Config(format!("scan {scan} floor {floor}: PNG encoding: {e}")))
}

/// A house scene from its dataset folder (ground truth, mesh, graph).
fn dataset_house(files: &SceneFiles, scan: &str) -> Result<Scene> {
    let (ground_truth, mesh, graph) = read_house(files, scan)?;
    let viewpoint_rooms = graph
        .positions()
        .iter()
        .map(|p| ground_truth.room_at(*p).unwrap_or(usize::MAX))
        .collect();
    Ok(Scene {
        ground_truth,
        mesh,
        graph,
        viewpoint_rooms,
    })
}

/// The house a scan is, if it is one: built-in, or a dataset's scene folder. `None` for a
/// real scan (a dataset without the scan's folder).
fn house_of(source: &SceneSource, scan: &str) -> Result<Option<Scene>> {
    if !source.has_scene(scan) {
        return Ok(None);
    }
    match source {
        SceneSource::Builtin => builtin_house(scan).map(Some),
        SceneSource::Dataset(dir) => dataset_house(&SceneFiles::of(dir, scan), scan).map(Some),
    }
}

fn house_style() -> TopDownStyle {
    TopDownStyle {
        pixels_per_metre: PIXELS_PER_METRE,
        common_frame: true,
        ..TopDownStyle::default()
    }
}

fn viewpoints_of(
    graph: &NavGraph,
    floor_of: impl Fn(usize) -> usize,
) -> HashMap<String, (usize, [f64; 3])> {
    (0..graph.len())
        .map(|i| {
            let v = graph.viewpoint(i);
            (v.id.clone(), (floor_of(i), v.position))
        })
        .collect()
}

impl ScanPlans {
    /// The plans of `scan` for a run on the navigation graph: the house's plan, or a real
    /// scan's scene graph under its navigation graph.
    pub fn of_graph(source: &SceneSource, scan: &str) -> Result<Self> {
        if let Some(scene) = house_of(source, scan)? {
            let style = house_style();
            let mut plans = Vec::new();
            for f in &scene.ground_truth.floors {
                let (pixmap, frame) = topdown::render_floor_framed(&scene, f.index, &style)?;
                plans.push(FloorPlan {
                    floor: f.index,
                    kind: PlanKind::HousePlan,
                    title: format!("{scan} floor {}: house plan and navigation graph", f.index),
                    png: encode(&pixmap, scan, f.index)?,
                    frame,
                });
            }
            let gt = scene.ground_truth.clone();
            let viewpoints = viewpoints_of(&scene.graph, |i| {
                gt.floor_at(scene.graph.viewpoint(i).position[2])
                    .unwrap_or(0)
            });
            return Ok(Self {
                scan: scan.to_string(),
                plans,
                viewpoints,
                floors: Floors::Storeys(gt),
            });
        }
        let SceneSource::Dataset(dir) = source else {
            unreachable!("the built-in scenes are houses")
        };
        let (graph, _, built) = scan_graph(dir, scan, false)?;
        let style = SsgStyle {
            pixels_per_metre: PIXELS_PER_METRE,
            ..SsgStyle::default()
        };
        let mut plans = Vec::new();
        for (floor, _) in built.ssg.floors.iter().enumerate() {
            let (mut pixmap, frame) = render_floor_framed(&built.ssg, floor, &style)?;
            draw_graph(&mut pixmap, &frame, &graph, |i| {
                built.viewpoint_floor[i] == floor
            });
            plans.push(FloorPlan {
                floor,
                kind: PlanKind::SceneGraph,
                title: format!(
                    "{scan} floor {floor}: scene graph (rooms, objects) and navigation graph"
                ),
                png: encode(&pixmap, scan, floor)?,
                frame,
            });
        }
        let viewpoints = viewpoints_of(&graph, |i| built.viewpoint_floor[i]);
        Ok(Self {
            scan: scan.to_string(),
            plans,
            viewpoints,
            floors: Floors::One,
        })
    }

    /// The plans of `scan` for a continuous run: the navigable grid's places of each floor
    /// over the house's plan, or over a blank plan (one picture) where the scene has no
    /// storeys.
    pub fn of_continuous(source: &SceneSource, scan: &str, grid: &NavGrid) -> Result<Self> {
        let positions: Vec<[f64; 3]> = (0..grid.len() as u32).map(|n| grid.position(n)).collect();
        let house = house_of(source, scan)?;
        let mut plans = Vec::new();
        let floors = match &house {
            Some(scene) => {
                let style = TopDownStyle {
                    show_graph: false,
                    ..house_style()
                };
                let gt = &scene.ground_truth;
                for f in &gt.floors {
                    let (mut pixmap, frame) = topdown::render_floor_framed(scene, f.index, &style)?;
                    let on_floor = positions
                        .iter()
                        .filter(|p| storey_at(gt, p[2]) == Some(f.index));
                    draw_cells(&mut pixmap, &frame, on_floor, grid.cell());
                    plans.push(FloorPlan {
                        floor: f.index,
                        kind: PlanKind::NavigableGrid,
                        title: format!(
                            "{scan} floor {}: navigable grid over the house plan",
                            f.index
                        ),
                        png: encode(&pixmap, scan, f.index)?,
                        frame,
                    });
                }
                Floors::Storeys(gt.clone())
            }
            None => {
                let mut lo = [f64::INFINITY; 2];
                let mut hi = [f64::NEG_INFINITY; 2];
                for p in &positions {
                    for k in 0..2 {
                        lo[k] = lo[k].min(p[k]);
                        hi[k] = hi[k].max(p[k]);
                    }
                }
                if positions.is_empty() {
                    (lo, hi) = ([0.0, 0.0], [1.0, 1.0]);
                }
                let title = format!("{scan}: navigable grid, every level");
                let (mut pixmap, frame) = blank_plan(lo, hi, &title, PIXELS_PER_METRE)?;
                draw_cells(&mut pixmap, &frame, positions.iter(), grid.cell());
                plans.push(FloorPlan {
                    floor: 0,
                    kind: PlanKind::NavigableGrid,
                    title,
                    png: encode(&pixmap, scan, 0)?,
                    frame,
                });
                Floors::One
            }
        };
        Ok(Self {
            scan: scan.to_string(),
            plans,
            viewpoints: HashMap::new(),
            floors,
        })
    }

    /// The plan of `floor`, if the scan has it.
    pub fn plan(&self, floor: usize) -> Option<&FloorPlan> {
        self.plans.iter().find(|p| p.floor == floor)
    }

    /// Where a world point (metres, z up) falls on the plans: its floor by height.
    pub fn point(&self, p: [f64; 3]) -> Option<PlanPoint> {
        let floor = match &self.floors {
            Floors::Storeys(gt) => storey_at(gt, p[2]).or_else(|| gt.floor_at(p[2]))?,
            Floors::One => self.plans.first()?.floor,
        };
        self.on_floor(floor, p)
    }

    fn on_floor(&self, floor: usize, p: [f64; 3]) -> Option<PlanPoint> {
        let (x, y) = self.plan(floor)?.frame.to_pixel([p[0], p[1]]);
        Some(PlanPoint { floor, x, y })
    }

    /// Where a viewpoint is on the plans (its own floor on a scan's scene graph).
    pub fn viewpoint(&self, id: &str) -> Result<PlanPoint> {
        let &(floor, p) = self
            .viewpoints
            .get(id)
            .ok_or_else(|| EnvError::Config(format!("scan {}: no viewpoint {id}", self.scan)))?;
        self.on_floor(floor, p).ok_or_else(|| {
            EnvError::Config(format!("scan {}: no plan of floor {floor}", self.scan))
        })
    }

    fn radius_px(&self, goal: Option<PlanPoint>, radius: f64) -> f64 {
        goal.and_then(|g| self.plan(g.floor))
            .map_or(0.0, |p| radius * p.frame.pixels_per_metre())
    }

    /// An episode on the navigation graph: the viewpoints walked and the reference path's, by
    /// id; the goal is the reference path's last viewpoint, `radius` metres around it.
    pub fn graph_paths(
        &self,
        walked: &[String],
        reference: &[String],
        radius: f64,
    ) -> Result<EpisodePaths> {
        let place = |ids: &[String]| -> Result<Vec<PlanPoint>> {
            ids.iter().map(|id| self.viewpoint(id)).collect()
        };
        let reference = place(reference)?;
        let goal = reference.last().copied();
        Ok(EpisodePaths {
            walked: place(walked)?,
            goal,
            goal_radius_px: self.radius_px(goal, radius),
            reference,
        })
    }

    /// An episode in continuous space: the positions walked and the reference path's, and the
    /// goal with its success radius (metres). A point on no floor's plan is left out.
    pub fn continuous_paths(
        &self,
        walked: &[[f64; 3]],
        reference: &[[f64; 3]],
        goal: [f64; 3],
        radius: f64,
    ) -> EpisodePaths {
        let place = |ps: &[[f64; 3]]| ps.iter().filter_map(|p| self.point(*p)).collect();
        let goal = self.point(goal);
        EpisodePaths {
            walked: place(walked),
            reference: place(reference),
            goal,
            goal_radius_px: self.radius_px(goal, radius),
        }
    }
}

/// The navigation graph's edges within one floor and its viewpoints there.
fn draw_graph(
    pixmap: &mut Pixmap,
    frame: &PlanFrame,
    graph: &NavGraph,
    on_floor: impl Fn(usize) -> bool,
) {
    let xy = |i: usize| {
        let p = graph.viewpoint(i).position;
        frame.to_pixel([p[0], p[1]])
    };
    let mut edges = PathBuilder::new();
    for a in (0..graph.len()).filter(|&a| on_floor(a)) {
        for e in graph.neighbours(a) {
            if a < e.to && on_floor(e.to) {
                let (p, q) = (xy(a), xy(e.to));
                edges.move_to(p.0, p.1);
                edges.line_to(q.0, q.1);
            }
        }
    }
    if let Some(path) = edges.finish() {
        let stroke = Stroke {
            width: 1.2,
            ..Stroke::default()
        };
        pixmap.stroke_path(&path, &paint(EDGE), &stroke, Transform::identity(), None);
    }
    let mut dots = PathBuilder::new();
    for i in (0..graph.len()).filter(|&i| on_floor(i)) {
        let (x, y) = xy(i);
        dots.push_circle(x, y, 2.5);
    }
    if let Some(path) = dots.finish() {
        pixmap.fill_path(
            &path,
            &paint(VIEWPOINT),
            tiny_skia::FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

/// The navigable grid's places as translucent cells.
fn draw_cells<'a>(
    pixmap: &mut Pixmap,
    frame: &PlanFrame,
    places: impl Iterator<Item = &'a [f64; 3]>,
    cell: f64,
) {
    let side = (cell * frame.pixels_per_metre()).max(1.0) as f32;
    let fill = paint(GRID_FILL);
    let mut cells = PathBuilder::new();
    for p in places {
        let (x, y) = frame.to_pixel([p[0], p[1]]);
        if let Some(r) = Rect::from_xywh(x - side / 2.0, y - side / 2.0, side, side) {
            cells.push_rect(r);
        }
    }
    if let Some(path) = cells.finish() {
        // One path, so that overlapping neighbours do not darken where they meet.
        pixmap.fill_path(
            &path,
            &fill,
            tiny_skia::FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}
