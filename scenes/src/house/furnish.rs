//! Furniture: objects placed by room-type priors, against walls, in the middle of large rooms,
//! on walls and on other objects, never overlapping each other or the walls and keeping doors
//! and stairs clear.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::category::{Category, RoomType};
use crate::geometry::Obb;
use crate::scene::SceneObject;

use super::layout::{Plan, Rect, Segment, HALF_WALL};

/// Where an item goes.
#[derive(Debug, Clone, Copy)]
enum Place {
    /// On the floor, its back against a wall.
    Wall,
    /// On a wall, its bottom at this height (cm).
    WallMounted(i32),
    /// Hanging from the ceiling in the middle of the room.
    Ceiling,
    /// On the floor in the middle of the room.
    Center,
    /// On top of the last placed object with this name.
    OnTop(&'static str),
    /// On the wall above the last placed object with this name.
    Above(&'static str),
    /// On the floor around the last placed object with this name (chairs round a table).
    Around(&'static str),
}

/// An item of a room type's furnishing list.
#[derive(Debug, Clone, Copy)]
struct Item {
    name: &'static str,
    category: &'static str,
    /// Width (along the wall), depth and height ranges in cm.
    size: [(i32, i32); 3],
    place: Place,
    /// How many to try to place: `(least, most)`, each drawn with probability `p`.
    count: (u32, u32),
    p: f64,
}

const fn item(
    name: &'static str,
    category: &'static str,
    size: [(i32, i32); 3],
    place: Place,
    count: (u32, u32),
    p: f64,
) -> Item {
    Item {
        name,
        category,
        size,
        place,
        count,
        p,
    }
}

/// The furnishing list of a room type, most important first.
fn priors(t: RoomType) -> Vec<Item> {
    use Place::*;
    use RoomType::*;
    let light = item(
        "ceiling light",
        "lighting",
        [(30, 50), (30, 50), (15, 25)],
        Ceiling,
        (1, 1),
        0.9,
    );
    let picture = item(
        "picture",
        "picture",
        [(50, 110), (4, 5), (40, 80)],
        WallMounted(130),
        (1, 2),
        0.8,
    );
    let plant = item(
        "plant",
        "plant",
        [(35, 50), (35, 50), (60, 130)],
        Wall,
        (1, 1),
        0.6,
    );
    match t {
        Bedroom => vec![
            item(
                "bed",
                "bed",
                [(140, 180), (200, 210), (45, 60)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "pillow",
                "cushion",
                [(50, 60), (35, 40), (12, 15)],
                OnTop("bed"),
                (1, 2),
                0.9,
            ),
            item(
                "nightstand",
                "chest_of_drawers",
                [(40, 50), (40, 45), (50, 60)],
                Wall,
                (1, 2),
                0.9,
            ),
            item(
                "wardrobe",
                "furniture",
                [(100, 180), (55, 62), (190, 220)],
                Wall,
                (1, 1),
                0.8,
            ),
            item(
                "dresser",
                "chest_of_drawers",
                [(80, 120), (45, 50), (75, 90)],
                Wall,
                (1, 1),
                0.5,
            ),
            item(
                "mirror",
                "mirror",
                [(50, 70), (3, 4), (70, 100)],
                Above("dresser"),
                (1, 1),
                0.7,
            ),
            item(
                "curtain",
                "curtain",
                [(120, 180), (8, 10), (200, 230)],
                WallMounted(20),
                (1, 1),
                0.5,
            ),
            item(
                "lamp",
                "lighting",
                [(25, 35), (25, 35), (40, 55)],
                OnTop("nightstand"),
                (1, 1),
                0.6,
            ),
            picture,
            light,
            plant,
        ],
        Bathroom => vec![
            item(
                "bathtub",
                "bathtub",
                [(150, 170), (70, 80), (50, 60)],
                Wall,
                (1, 1),
                0.7,
            ),
            item(
                "shower",
                "shower",
                [(85, 95), (85, 95), (200, 210)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "sink",
                "sink",
                [(55, 70), (45, 50), (80, 88)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "mirror",
                "mirror",
                [(50, 70), (3, 4), (60, 80)],
                Above("sink"),
                (1, 1),
                0.95,
            ),
            item(
                "toilet",
                "toilet",
                [(38, 42), (65, 72), (75, 80)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "towel",
                "towel",
                [(50, 70), (8, 10), (60, 80)],
                WallMounted(100),
                (1, 1),
                0.8,
            ),
            item(
                "bathroom cabinet",
                "cabinet",
                [(40, 60), (25, 30), (60, 80)],
                WallMounted(140),
                (1, 1),
                0.5,
            ),
            light,
        ],
        Toilet => vec![
            item(
                "toilet",
                "toilet",
                [(38, 42), (65, 72), (75, 80)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "sink",
                "sink",
                [(40, 50), (30, 35), (80, 85)],
                Wall,
                (1, 1),
                0.9,
            ),
            item(
                "mirror",
                "mirror",
                [(40, 50), (3, 4), (50, 60)],
                Above("sink"),
                (1, 1),
                0.9,
            ),
            item(
                "towel",
                "towel",
                [(40, 50), (8, 10), (40, 50)],
                WallMounted(100),
                (1, 1),
                0.6,
            ),
            light,
        ],
        Kitchen => vec![
            item(
                "counter",
                "counter",
                [(180, 300), (60, 62), (88, 92)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "refrigerator",
                "appliances",
                [(70, 90), (65, 72), (175, 200)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "stove",
                "appliances",
                [(60, 75), (60, 62), (88, 92)],
                Wall,
                (1, 1),
                0.9,
            ),
            item(
                "kitchen sink",
                "sink",
                [(60, 90), (60, 62), (88, 92)],
                Wall,
                (1, 1),
                0.9,
            ),
            item(
                "wall cabinet",
                "cabinet",
                [(80, 160), (33, 36), (60, 72)],
                Above("counter"),
                (1, 1),
                0.8,
            ),
            item(
                "kitchen table",
                "table",
                [(80, 120), (70, 90), (74, 78)],
                Center,
                (1, 1),
                0.5,
            ),
            item(
                "stool",
                "stool",
                [(35, 40), (35, 40), (60, 75)],
                Around("kitchen table"),
                (1, 3),
                0.8,
            ),
            light,
            plant,
        ],
        DiningRoom => vec![
            item(
                "dining table",
                "table",
                [(140, 200), (85, 100), (74, 78)],
                Center,
                (1, 1),
                1.0,
            ),
            item(
                "chair",
                "chair",
                [(42, 48), (45, 52), (85, 95)],
                Around("dining table"),
                (4, 6),
                0.9,
            ),
            item(
                "sideboard",
                "cabinet",
                [(120, 180), (40, 48), (75, 90)],
                Wall,
                (1, 1),
                0.7,
            ),
            item(
                "chandelier",
                "lighting",
                [(50, 80), (50, 80), (30, 50)],
                Ceiling,
                (1, 1),
                0.9,
            ),
            picture,
            plant,
        ],
        LivingRoom | FamilyRoom | TvRoom | Lounge => vec![
            item(
                "sofa",
                "sofa",
                [(180, 240), (85, 95), (80, 90)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "cushion",
                "cushion",
                [(40, 50), (12, 15), (40, 50)],
                OnTop("sofa"),
                (1, 3),
                0.9,
            ),
            item(
                "tv stand",
                "cabinet",
                [(120, 180), (40, 45), (45, 55)],
                Wall,
                (1, 1),
                0.9,
            ),
            item(
                "tv",
                "tv_monitor",
                [(100, 140), (6, 8), (60, 80)],
                OnTop("tv stand"),
                (1, 1),
                0.95,
            ),
            item(
                "coffee table",
                "table",
                [(90, 120), (50, 60), (40, 45)],
                Center,
                (1, 1),
                0.8,
            ),
            item(
                "armchair",
                "chair",
                [(75, 85), (75, 85), (80, 95)],
                Wall,
                (1, 1),
                0.7,
            ),
            item(
                "bookshelf",
                "shelving",
                [(80, 120), (30, 35), (180, 200)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "fireplace",
                "fireplace",
                [(120, 160), (40, 50), (100, 120)],
                Wall,
                (1, 1),
                0.3,
            ),
            item(
                "floor lamp",
                "lighting",
                [(30, 40), (30, 40), (150, 170)],
                Wall,
                (1, 1),
                0.5,
            ),
            item(
                "curtain",
                "curtain",
                [(150, 220), (8, 10), (220, 240)],
                WallMounted(20),
                (1, 1),
                0.6,
            ),
            item(
                "bean bag",
                "seating",
                [(70, 80), (70, 80), (60, 70)],
                Wall,
                (1, 1),
                0.3,
            ),
            picture,
            light,
            plant,
        ],
        Office | Library => vec![
            item(
                "desk",
                "table",
                [(120, 160), (60, 75), (74, 76)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "office chair",
                "chair",
                [(55, 60), (55, 60), (95, 110)],
                Around("desk"),
                (1, 1),
                0.95,
            ),
            item(
                "bookshelf",
                "shelving",
                [(80, 120), (30, 35), (180, 200)],
                Wall,
                (1, 2),
                0.9,
            ),
            item(
                "filing cabinet",
                "cabinet",
                [(40, 50), (55, 60), (70, 100)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "whiteboard",
                "board_panel",
                [(120, 180), (3, 4), (80, 100)],
                WallMounted(100),
                (1, 1),
                0.5,
            ),
            item(
                "window blinds",
                "blinds",
                [(100, 140), (5, 6), (120, 140)],
                WallMounted(90),
                (1, 1),
                0.4,
            ),
            light,
            plant,
        ],
        Hallway | Stairs => vec![
            picture,
            item(
                "ceiling light",
                "lighting",
                [(30, 40), (30, 40), (15, 20)],
                Ceiling,
                (1, 1),
                0.8,
            ),
        ],
        Entryway => vec![
            item(
                "shoe cabinet",
                "cabinet",
                [(80, 120), (30, 35), (90, 110)],
                Wall,
                (1, 1),
                0.9,
            ),
            item(
                "coat",
                "clothes",
                [(40, 60), (15, 20), (80, 100)],
                WallMounted(90),
                (1, 2),
                0.7,
            ),
            item(
                "bench",
                "seating",
                [(80, 120), (35, 40), (45, 50)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "mirror",
                "mirror",
                [(50, 70), (3, 4), (80, 120)],
                WallMounted(100),
                (1, 1),
                0.7,
            ),
            light,
            plant,
        ],
        Closet => vec![
            item(
                "clothes rack",
                "clothes",
                [(80, 140), (50, 60), (160, 190)],
                Wall,
                (1, 1),
                0.9,
            ),
            item(
                "shelves",
                "shelving",
                [(60, 100), (35, 40), (180, 200)],
                Wall,
                (1, 1),
                0.8,
            ),
            item(
                "chest of drawers",
                "chest_of_drawers",
                [(60, 80), (45, 50), (80, 100)],
                Wall,
                (1, 1),
                0.5,
            ),
            light,
        ],
        LaundryRoom | UtilityRoom => vec![
            item(
                "washing machine",
                "appliances",
                [(58, 62), (58, 62), (84, 88)],
                Wall,
                (1, 1),
                1.0,
            ),
            item(
                "dryer",
                "appliances",
                [(58, 62), (58, 62), (84, 88)],
                Wall,
                (1, 1),
                0.7,
            ),
            item(
                "utility sink",
                "sink",
                [(50, 60), (45, 50), (85, 90)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "storage shelf",
                "shelving",
                [(80, 100), (35, 40), (170, 190)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "laundry basket",
                "objects",
                [(40, 50), (30, 35), (45, 55)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "towel",
                "towel",
                [(40, 60), (8, 10), (50, 60)],
                WallMounted(110),
                (1, 1),
                0.4,
            ),
            light,
        ],
        Gym => vec![
            item(
                "treadmill",
                "gym_equipment",
                [(70, 80), (170, 190), (130, 140)],
                Wall,
                (1, 1),
                0.9,
            ),
            item(
                "exercise bike",
                "gym_equipment",
                [(50, 60), (100, 120), (110, 130)],
                Wall,
                (1, 1),
                0.7,
            ),
            item(
                "weight bench",
                "seating",
                [(50, 60), (110, 130), (45, 50)],
                Wall,
                (1, 1),
                0.6,
            ),
            item(
                "mirror",
                "mirror",
                [(100, 160), (3, 4), (120, 160)],
                WallMounted(40),
                (1, 1),
                0.7,
            ),
            light,
        ],
        _ => vec![
            item(
                "cabinet",
                "cabinet",
                [(80, 120), (40, 50), (80, 100)],
                Wall,
                (1, 1),
                0.8,
            ),
            light,
        ],
    }
}

/// A placed object in cm before conversion: its room, footprint frame and height range.
#[derive(Debug, Clone)]
struct Placed {
    name: &'static str,
    category: Category,
    room: usize,
    /// Centre (cm) of the footprint.
    cx: f64,
    cy: f64,
    /// Half-extents along the wall (u) and away from it (v), cm.
    hu: f64,
    hv: f64,
    /// Bottom and top, cm above the floor.
    z0: f64,
    z1: f64,
    /// The direction the object faces (away from its wall), one of the four axes.
    facing: [i32; 2],
    /// The wall it stands against, if any.
    wall: Option<(Segment, [i32; 2])>,
}

impl Placed {
    /// The axis-aligned footprint (cm).
    fn footprint(&self) -> (f64, f64, f64, f64) {
        let (ex, ey) = if self.facing[0] != 0 {
            (self.hv, self.hu)
        } else {
            (self.hu, self.hv)
        };
        (self.cx - ex, self.cy - ey, self.cx + ex, self.cy + ey)
    }

    fn overlaps(&self, o: &Placed) -> bool {
        let (a, b) = (self.footprint(), o.footprint());
        a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3 && self.z0 < o.z1 && o.z0 < self.z1
    }
}

/// A wall piece of a room, on the room's side: the segment (without door gaps) and the unit
/// normal pointing into the room.
#[derive(Debug, Clone, Copy)]
struct WallPiece {
    segment: Segment,
    inward: [i32; 2],
}

/// Places the objects of every room. Objects get ids 1, 2, … in placement order; heights are
/// world heights (floor `f` stands at `f · storey` metres).
pub fn furnish(plan: &Plan, rng: &mut ChaCha8Rng, storey: f64, ceiling: f64) -> Vec<SceneObject> {
    let ceiling_cm = ceiling * 100.0;
    let mut placed: Vec<Placed> = Vec::new();
    let mut floor_of: Vec<usize> = Vec::new();
    for (room_id, room) in plan.rooms.iter().enumerate() {
        let pieces = wall_pieces(plan, room_id);
        let keep_out = keep_out_zones(plan, room_id);
        // No ceiling over a flight going up (the floor above has its hole there): nothing
        // hangs there, where it would meet the heads of those on the stairs.
        let no_ceiling: Vec<Rect> = plan.flights_from(room.floor).map(|f| f.footprint).collect();
        let free: Vec<Rect> = room.rects.iter().map(|r| r.shrink(HALF_WALL + 1)).collect();
        let area: f64 = room
            .rects
            .iter()
            .map(|r| r.width() as f64 * r.depth() as f64)
            .sum();
        let min_side = room
            .rects
            .iter()
            .map(|r| r.width().min(r.depth()))
            .max()
            .unwrap_or(0);
        let mut covered = 0.0;
        let first = placed.len();
        for it in priors(room.room_type) {
            let n = if it.count.0 == it.count.1 {
                it.count.0
            } else {
                rng.random_range(it.count.0..=it.count.1)
            };
            for _ in 0..n {
                if !rng.random_bool(it.p) {
                    continue;
                }
                let size = [
                    rng.random_range(it.size[0].0..=it.size[0].1) as f64,
                    rng.random_range(it.size[1].0..=it.size[1].1) as f64,
                    rng.random_range(it.size[2].0..=it.size[2].1) as f64,
                ];
                let on_floor = matches!(it.place, Place::Wall | Place::Center | Place::Around(_));
                let fp_area = size[0] * size[1];
                // Leave most of the floor free to walk on.
                if on_floor && covered + fp_area > 0.35 * area {
                    continue;
                }
                if matches!(it.place, Place::Center) && min_side < 240 {
                    continue;
                }
                let category =
                    Category::from_name(it.category).expect("prior categories are mpcat40");
                let ctx = Context {
                    free: &free,
                    keep_out: &keep_out,
                    no_ceiling: &no_ceiling,
                    others: &placed[first..],
                    ceiling: ceiling_cm,
                };
                let candidate = (0..40)
                    .find_map(|_| place_one(rng, &it, size, room_id, category, &pieces, &ctx));
                if let Some(obj) = candidate {
                    if on_floor {
                        covered += fp_area;
                    }
                    placed.push(obj);
                    floor_of.push(room.floor);
                }
            }
        }
    }
    placed
        .iter()
        .zip(&floor_of)
        .enumerate()
        .map(|(i, (p, &floor))| {
            let base = floor as f64 * storey;
            let yaw = (p.facing[1] as f64).atan2(p.facing[0] as f64) - std::f64::consts::FRAC_PI_2;
            SceneObject {
                id: i as u32 + 1,
                category: p.category,
                name: p.name.to_string(),
                room: p.room,
                obb: Obb::upright(
                    [p.cx / 100.0, p.cy / 100.0, base + (p.z0 + p.z1) / 200.0],
                    yaw,
                    [p.hu / 100.0, p.hv / 100.0, (p.z1 - p.z0) / 200.0],
                ),
            }
        })
        .collect()
}

struct Context<'a> {
    free: &'a [Rect],
    keep_out: &'a [(f64, f64, f64, f64)],
    no_ceiling: &'a [Rect],
    others: &'a [Placed],
    ceiling: f64,
}

fn place_one(
    rng: &mut ChaCha8Rng,
    it: &Item,
    size: [f64; 3],
    room: usize,
    category: Category,
    pieces: &[WallPiece],
    ctx: &Context,
) -> Option<Placed> {
    let (hu, hv, h) = (size[0] / 2.0, size[1] / 2.0, size[2]);
    // Each placement picks a centre, a bottom, a facing and maybe a wall; the rest is common.
    let (cx, cy, z0, facing, wall) = match it.place {
        Place::Wall | Place::WallMounted(_) => {
            let piece = pieces.get(rng.random_range(0..pieces.len().max(1)))?;
            let s = piece.segment;
            let len = (s.hi - s.lo) as f64;
            if len < size[0] + 20.0 {
                return None;
            }
            let u = s.lo as f64 + 10.0 + hu + rng.random::<f64>() * (len - 20.0 - size[0]);
            let off = HALF_WALL as f64 + 1.0 + hv;
            let (cx, cy) = if s.along_x {
                (u, s.at as f64 + piece.inward[1] as f64 * off)
            } else {
                (s.at as f64 + piece.inward[0] as f64 * off, u)
            };
            let z0 = match it.place {
                Place::WallMounted(z) => z as f64,
                _ => 0.0,
            };
            (cx, cy, z0, piece.inward, Some((s, piece.inward)))
        }
        Place::Ceiling | Place::Center => {
            let r = ctx.free[rng.random_range(0..ctx.free.len())];
            let (cx, cy) = (
                (r.x0 + r.x1) as f64 / 2.0 + rng.random_range(-30.0..=30.0),
                (r.y0 + r.y1) as f64 / 2.0 + rng.random_range(-30.0..=30.0),
            );
            let facing = if r.width() >= r.depth() {
                [0, 1]
            } else {
                [1, 0]
            };
            let z0 = if matches!(it.place, Place::Ceiling) {
                ctx.ceiling - h
            } else {
                0.0
            };
            (cx, cy, z0, facing, None)
        }
        Place::OnTop(base) => {
            let b = ctx.others.iter().rev().find(|o| o.name == base)?;
            let (x0, y0, x1, y1) = b.footprint();
            let (ex, ey) = if b.facing[0] != 0 { (hv, hu) } else { (hu, hv) };
            if x1 - x0 < 2.0 * ex || y1 - y0 < 2.0 * ey {
                return None;
            }
            let cx = rng.random_range(x0 + ex..=x1 - ex);
            let cy = rng.random_range(y0 + ey..=y1 - ey);
            (cx, cy, b.z1, b.facing, None)
        }
        Place::Above(base) => {
            let b = ctx.others.iter().rev().find(|o| o.name == base)?;
            let (s, inward) = b.wall?;
            let off = HALF_WALL as f64 + 1.0 + hv;
            let along = if s.along_x { b.cx } else { b.cy };
            let (cx, cy) = if s.along_x {
                (along, s.at as f64 + inward[1] as f64 * off)
            } else {
                (s.at as f64 + inward[0] as f64 * off, along)
            };
            let z0 = b.z1 + rng.random_range(25.0..=45.0);
            (cx, cy, z0, inward, Some((s, inward)))
        }
        Place::Around(base) => {
            let b = ctx.others.iter().rev().find(|o| o.name == base)?;
            let (x0, y0, x1, y1) = b.footprint();
            // One of the four sides of the base, pushed out from it.
            let side = rng.random_range(0..4);
            let gap = 8.0;
            let (facing, cx, cy) = match side {
                0 => (
                    [0, 1],
                    rng.random_range(x0 + hu..=(x1 - hu).max(x0 + hu)),
                    y0 - gap - hv,
                ),
                1 => (
                    [0, -1],
                    rng.random_range(x0 + hu..=(x1 - hu).max(x0 + hu)),
                    y1 + gap + hv,
                ),
                2 => (
                    [1, 0],
                    x0 - gap - hv,
                    rng.random_range(y0 + hu..=(y1 - hu).max(y0 + hu)),
                ),
                _ => (
                    [-1, 0],
                    x1 + gap + hv,
                    rng.random_range(y0 + hu..=(y1 - hu).max(y0 + hu)),
                ),
            };
            (cx, cy, 0.0, facing, None)
        }
    };
    let candidate = Placed {
        name: it.name,
        category,
        room,
        cx,
        cy,
        hu,
        hv,
        z0,
        z1: z0 + h,
        facing,
        wall,
    };
    if candidate.z1 > ctx.ceiling {
        return None;
    }
    let (x0, y0, x1, y1) = candidate.footprint();
    let inside = ctx
        .free
        .iter()
        .any(|r| x0 >= r.x0 as f64 && y0 >= r.y0 as f64 && x1 <= r.x1 as f64 && y1 <= r.y1 as f64);
    if !inside {
        return None;
    }
    // Doors and stairs stay clear up to head height.
    let blocks_passage = candidate.z0 < 220.0
        && ctx
            .keep_out
            .iter()
            .any(|k| x0 < k.2 && k.0 < x1 && y0 < k.3 && k.1 < y1);
    let hangs_over_stairs = matches!(it.place, Place::Ceiling)
        && ctx.no_ceiling.iter().any(|k| {
            x0 < k.x1 as f64 && (k.x0 as f64) < x1 && y0 < k.y1 as f64 && (k.y0 as f64) < y1
        });
    if blocks_passage || hangs_over_stairs || ctx.others.iter().any(|o| o.overlaps(&candidate)) {
        return None;
    }
    Some(candidate)
}

/// The walls of a room without their door gaps, each with its inward normal.
fn wall_pieces(plan: &Plan, room: usize) -> Vec<WallPiece> {
    let floor = plan.rooms[room].floor;
    let mut out = Vec::new();
    for (s, a, b) in plan.boundaries(floor) {
        if a != room && b != Some(room) {
            continue;
        }
        // Which side of the line is this room's?
        let m = s.mid();
        let inward = if s.along_x {
            if inside_room(plan, room, m[0], m[1] + 10.0) {
                [0, 1]
            } else {
                [0, -1]
            }
        } else if inside_room(plan, room, m[0] + 10.0, m[1]) {
            [1, 0]
        } else {
            [-1, 0]
        };
        // Cut out the doors on this line (with a margin for frames).
        for segment in s.minus(&plan.gaps_on(floor, &s), 15) {
            out.push(WallPiece { segment, inward });
        }
    }
    out
}

fn inside_room(plan: &Plan, room: usize, x: f64, y: f64) -> bool {
    plan.rooms[room].rects.iter().any(|r| r.contains(x, y))
}

/// Zones (cm, `x0, y0, x1, y1`) no floor object may enter: in front of doors on both sides, and
/// the whole floor of a stairs room.
fn keep_out_zones(plan: &Plan, room: usize) -> Vec<(f64, f64, f64, f64)> {
    let r = &plan.rooms[room];
    let mut out = Vec::new();
    if r.room_type == RoomType::Stairs {
        for q in &r.rects {
            out.push((q.x0 as f64, q.y0 as f64, q.x1 as f64, q.y1 as f64));
        }
    }
    for d in plan.doors.iter().filter(|d| d.floor == r.floor) {
        let s = d.segment;
        let (lo, hi, at) = (s.lo as f64 - 20.0, s.hi as f64 + 20.0, s.at as f64);
        let depth = 110.0;
        out.push(if s.along_x {
            (lo, at - depth, hi, at + depth)
        } else {
            (at - depth, lo, at + depth, hi)
        });
    }
    // Keep a walkway between every two doors of the room: along x from the first door, then
    // along y to the second (an L that stays inside a rectangular room).
    let doors: Vec<[f64; 2]> = plan
        .doors
        .iter()
        .filter(|d| d.floor == r.floor && d.rooms.contains(&room))
        .map(|d| d.segment.mid())
        .collect();
    let half = 60.0;
    for (i, a) in doors.iter().enumerate() {
        for b in &doors[i + 1..] {
            let (xa, xb) = (a[0].min(b[0]), a[0].max(b[0]));
            let (ya, yb) = (a[1].min(b[1]), a[1].max(b[1]));
            out.push((xa - half, a[1] - half, xb + half, a[1] + half));
            out.push((b[0] - half, ya - half, b[0] + half, yb + half));
        }
    }
    // Open-plan boundaries are walkways too: keep a strip clear along them.
    if let Some(g) = r.open_group {
        for (i, o) in plan.rooms.iter().enumerate() {
            if i == room || o.open_group != Some(g) {
                continue;
            }
            for q in &o.rects {
                for p in &r.rects {
                    // Shared horizontal edge.
                    if q.y0 == p.y1 || q.y1 == p.y0 {
                        let at = if q.y0 == p.y1 { p.y1 } else { p.y0 } as f64;
                        let (lo, hi) = (p.x0.max(q.x0) as f64, p.x1.min(q.x1) as f64);
                        if lo < hi {
                            out.push((lo + 60.0, at - 70.0, hi - 60.0, at + 70.0));
                        }
                    }
                }
            }
        }
    }
    out
}
