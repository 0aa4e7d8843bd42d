//! Floor plans: rooms, doors and stairwells on an exact centimetre grid.
//!
//! Every floor is a central hallway along x with rooms on its south and north sides; the
//! ground floor may end in a block that holds an open-plan living, dining and kitchen area (three
//! rooms, no wall between them). Stairs sit at the west end of the south side, at the same
//! place on every floor. Rooms tile each floor's footprint exactly, so walls can be found as the
//! shared edges between different rooms plus the footprint's outline. Working in integer
//! centimetres keeps those shared edges exact.

use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::category::RoomType;
use crate::error::{Result, SceneError};
use crate::scene::DoorKind;

use super::HouseConfig;

/// The rise of one stair step in cm (16 risers per 3 m storey; the issue asks for ≤ 20 cm).
pub const STEP_COUNT: i32 = 16;
/// The depth of one tread in cm.
pub const TREAD: i32 = 25;
/// The width of a flight in cm.
pub const FLIGHT_WIDTH: i32 = 100;
/// The landing in front of the first step, in cm.
pub const LANDING: i32 = 60;
/// The run of a flight: the treads below the top floor, in cm.
pub const FLIGHT_RUN: i32 = (STEP_COUNT - 1) * TREAD;
/// The x (cm) of the middle of the stairs room's walkway lane, between the first flight (x
/// 10–110) and the second (x 230–330).
pub const WALKWAY_X: i32 = 170;
/// Half the thickness of a wall, in cm.
pub const HALF_WALL: i32 = 5;

/// An axis-aligned rectangle in cm, `x0 < x1`, `y0 < y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rect {
    /// West edge.
    pub x0: i32,
    /// South edge.
    pub y0: i32,
    /// East edge.
    pub x1: i32,
    /// North edge.
    pub y1: i32,
}

impl Rect {
    /// A rectangle from its edges (sorted).
    pub fn new(xa: i32, ya: i32, xb: i32, yb: i32) -> Self {
        Self {
            x0: xa.min(xb),
            y0: ya.min(yb),
            x1: xa.max(xb),
            y1: ya.max(yb),
        }
    }

    /// Width along x.
    pub fn width(&self) -> i32 {
        self.x1 - self.x0
    }

    /// Depth along y.
    pub fn depth(&self) -> i32 {
        self.y1 - self.y0
    }

    /// Whether a point (cm) is inside or on the border.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 as f64 && x <= self.x1 as f64 && y >= self.y0 as f64 && y <= self.y1 as f64
    }

    /// Whether the interiors of two rectangles overlap.
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    /// The rectangle shrunk by `d` on every side.
    pub fn shrink(&self, d: i32) -> Rect {
        Rect {
            x0: self.x0 + d,
            y0: self.y0 + d,
            x1: self.x1 - d,
            y1: self.y1 - d,
        }
    }

    /// The parts of this rectangle outside `hole` (up to four rectangles).
    pub fn minus(&self, hole: &Rect) -> Vec<Rect> {
        if !self.overlaps(hole) {
            return vec![*self];
        }
        let mut out = Vec::new();
        let (hx0, hx1) = (hole.x0.max(self.x0), hole.x1.min(self.x1));
        let (hy0, hy1) = (hole.y0.max(self.y0), hole.y1.min(self.y1));
        if hy0 > self.y0 {
            out.push(Rect::new(self.x0, self.y0, self.x1, hy0));
        }
        if hy1 < self.y1 {
            out.push(Rect::new(self.x0, hy1, self.x1, self.y1));
        }
        if hx0 > self.x0 {
            out.push(Rect::new(self.x0, hy0, hx0, hy1));
        }
        if hx1 < self.x1 {
            out.push(Rect::new(hx1, hy0, self.x1, hy1));
        }
        out
    }
}

/// A straight piece of boundary between rooms, on a line of constant x or y.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// True when the line is `y = at` (runs along x); false when `x = at`.
    pub along_x: bool,
    /// The line's constant coordinate.
    pub at: i32,
    /// Start along the line.
    pub lo: i32,
    /// End along the line.
    pub hi: i32,
}

impl Segment {
    /// The parts of this segment outside `gaps` (intervals along its line, each widened by
    /// `margin` on both ends), in order along the line.
    pub fn minus(&self, gaps: &[(i32, i32)], margin: i32) -> Vec<Segment> {
        let mut pieces = vec![(self.lo, self.hi)];
        for &(g_lo, g_hi) in gaps {
            let (a, b) = (g_lo - margin, g_hi + margin);
            pieces = pieces
                .into_iter()
                .flat_map(|(lo, hi)| {
                    if b <= lo || a >= hi {
                        return vec![(lo, hi)];
                    }
                    let mut v = Vec::new();
                    if a > lo {
                        v.push((lo, a));
                    }
                    if b < hi {
                        v.push((b, hi));
                    }
                    v
                })
                .collect();
        }
        pieces
            .into_iter()
            .map(|(lo, hi)| Segment { lo, hi, ..*self })
            .collect()
    }

    /// The segment's end points in cm.
    pub fn ends(&self) -> [[i32; 2]; 2] {
        if self.along_x {
            [[self.lo, self.at], [self.hi, self.at]]
        } else {
            [[self.at, self.lo], [self.at, self.hi]]
        }
    }

    /// The midpoint in cm.
    pub fn mid(&self) -> [f64; 2] {
        let m = (self.lo + self.hi) as f64 / 2.0;
        if self.along_x {
            [m, self.at as f64]
        } else {
            [self.at as f64, m]
        }
    }
}

/// A room of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanRoom {
    /// The floor.
    pub floor: usize,
    /// The type.
    pub room_type: RoomType,
    /// The rectangles whose union is the room (they do not overlap).
    pub rects: Vec<Rect>,
    /// The outline, counter-clockwise, in cm.
    pub polygon: Vec<[i32; 2]>,
    /// The open-plan group the room belongs to (rooms of one group have no wall between them).
    pub open_group: Option<usize>,
}

/// A passage of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanDoor {
    /// The floor.
    pub floor: usize,
    /// The kind.
    pub kind: DoorKind,
    /// The two rooms.
    pub rooms: [usize; 2],
    /// Where it is on the boundary.
    pub segment: Segment,
}

/// One flight of stairs from `from_floor` to the floor above.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    /// The lower floor.
    pub from_floor: usize,
    /// The footprint of the treads (x across, y along the run).
    pub footprint: Rect,
    /// The y of the first riser; the flight climbs towards `y_top`.
    pub y_bottom: i32,
    /// The y where the top floor begins.
    pub y_top: i32,
    /// The stairs room on the lower floor.
    pub lower_room: usize,
    /// The stairs room on the upper floor.
    pub upper_room: usize,
}

impl Flight {
    /// The x of the centre line of the flight.
    pub fn center_x(&self) -> f64 {
        (self.footprint.x0 + self.footprint.x1) as f64 / 2.0
    }

    /// The y of the middle of tread `k` (1-based), counted from the bottom.
    pub fn tread_y(&self, k: i32) -> f64 {
        let dir = (self.y_top - self.y_bottom).signum();
        self.y_bottom as f64 + dir as f64 * ((k as f64 - 0.5) * TREAD as f64)
    }
}

/// A floor plan of a whole house.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The number of floors.
    pub floors: usize,
    /// The rooms.
    pub rooms: Vec<PlanRoom>,
    /// The passages.
    pub doors: Vec<PlanDoor>,
    /// The flights of stairs.
    pub flights: Vec<Flight>,
    /// The bounding rectangle of each floor (rooms cover it, or an L inside it when the open-plan
    /// block reaches past rooms-free sides).
    pub footprints: Vec<Rect>,
}

impl Plan {
    /// The room of a floor that holds a point (cm), if any.
    pub fn room_at(&self, floor: usize, x: f64, y: f64) -> Option<usize> {
        self.rooms
            .iter()
            .position(|r| r.floor == floor && r.rects.iter().any(|q| q.contains(x, y)))
    }

    /// The holes in a floor's walking surface: the flights arriving from below.
    pub fn holes(&self, floor: usize) -> Vec<Rect> {
        self.flights
            .iter()
            .filter(|f| f.from_floor + 1 == floor)
            .map(|f| f.footprint)
            .collect()
    }

    /// The flights leaving a floor upwards.
    pub fn flights_from(&self, floor: usize) -> impl Iterator<Item = &Flight> {
        self.flights.iter().filter(move |f| f.from_floor == floor)
    }

    /// The door and opening gaps (not stair feet, which are not in walls) on the line of a
    /// boundary segment, as intervals along it, sorted.
    pub fn gaps_on(&self, floor: usize, s: &Segment) -> Vec<(i32, i32)> {
        let mut gaps: Vec<(i32, i32)> = self
            .doors
            .iter()
            .filter(|d| d.floor == floor && d.kind != DoorKind::Stairs)
            .map(|d| d.segment)
            .filter(|ds| ds.along_x == s.along_x && ds.at == s.at)
            .map(|ds| (ds.lo, ds.hi))
            .collect();
        gaps.sort_unstable();
        gaps
    }

    /// Whether two rooms share one open space (no wall between them).
    pub fn open_between(&self, a: usize, b: usize) -> bool {
        let (ga, gb) = (self.rooms[a].open_group, self.rooms[b].open_group);
        ga.is_some() && ga == gb
    }

    /// The walls of a floor: every boundary segment between two rooms that are not open to each
    /// other, and the footprint's outline, each with the rooms on either side (`None` outside).
    pub fn boundaries(&self, floor: usize) -> Vec<(Segment, usize, Option<usize>)> {
        let rects: Vec<(usize, Rect)> = self
            .rooms
            .iter()
            .enumerate()
            .filter(|(_, r)| r.floor == floor)
            .flat_map(|(i, r)| r.rects.iter().map(move |q| (i, *q)))
            .collect();
        let mut out = Vec::new();
        for &(room, r) in &rects {
            // The four sides, each with the coordinate of the line and the outward sign.
            let sides = [
                (true, r.y0, r.x0, r.x1, -1),
                (true, r.y1, r.x0, r.x1, 1),
                (false, r.x0, r.y0, r.y1, -1),
                (false, r.x1, r.y0, r.y1, 1),
            ];
            for (along_x, at, lo, hi, sign) in sides {
                // Pieces of the side covered by neighbouring rectangles.
                let mut covered: Vec<(i32, i32, usize)> = Vec::new();
                for &(other, q) in &rects {
                    let (q_at, q_lo, q_hi) = match (along_x, sign) {
                        (true, -1) => (q.y1, q.x0, q.x1),
                        (true, _) => (q.y0, q.x0, q.x1),
                        (false, -1) => (q.x1, q.y0, q.y1),
                        (false, _) => (q.x0, q.y0, q.y1),
                    };
                    if q_at != at || q == r {
                        continue;
                    }
                    let (a, b) = (lo.max(q_lo), hi.min(q_hi));
                    if a < b {
                        covered.push((a, b, other));
                    }
                }
                covered.sort();
                let mut cursor = lo;
                for &(a, b, other) in &covered {
                    if a > cursor {
                        out.push((seg(along_x, at, cursor, a), room, None));
                    }
                    cursor = cursor.max(b);
                    // Each shared wall once, from the lower-numbered room; none inside a room or an
                    // open-plan area.
                    if other != room && room < other && !self.open_between(room, other) {
                        out.push((seg(along_x, at, a, b), room, Some(other)));
                    }
                }
                if cursor < hi {
                    out.push((seg(along_x, at, cursor, hi), room, None));
                }
            }
        }
        out
    }
}

fn seg(along_x: bool, at: i32, lo: i32, hi: i32) -> Segment {
    Segment {
        along_x,
        at,
        lo,
        hi,
    }
}

/// The fewest rooms a house of `floors` floors can have: a hallway and one more room per floor,
/// plus a stairs room per floor when there are several floors, and at least four in all.
pub fn min_rooms(floors: usize) -> usize {
    let per_floor = if floors > 1 { 3 } else { 2 };
    (floors * per_floor).max(4)
}

/// The most rooms a house of `floors` floors can hold.
pub fn max_rooms(floors: usize) -> usize {
    let overhead = if floors > 1 { 2 } else { 1 };
    floors * (overhead + MAX_REGULAR_PER_FLOOR)
}

/// The most rooms besides hallway and stairs on one floor.
pub const MAX_REGULAR_PER_FLOOR: usize = 8;

/// The width range (cm) of a room of a type along the hallway.
fn width_range(t: RoomType) -> (i32, i32) {
    use RoomType::*;
    match t {
        Bedroom => (320, 420),
        Bathroom => (220, 280),
        Toilet | Closet => (170, 210),
        Kitchen => (300, 400),
        DiningRoom => (300, 380),
        LivingRoom => (420, 520),
        FamilyRoom | TvRoom => (360, 460),
        Office | Library => (280, 360),
        LaundryRoom | UtilityRoom => (200, 260),
        Entryway => (220, 280),
        Gym => (320, 400),
        _ => (300, 380),
    }
}

/// Picks each floor's room types (besides hallway and stairs), in order of importance.
fn room_programme(rng: &mut ChaCha8Rng, floors: usize, total: usize) -> Result<Vec<Vec<RoomType>>> {
    use RoomType::*;
    let overhead = if floors > 1 { 2 } else { 1 };
    let regular = total - floors * overhead;
    // Share the regular rooms out, the ground floor first.
    let mut counts = vec![regular / floors; floors];
    for c in counts.iter_mut().take(regular % floors) {
        *c += 1;
    }
    if counts.iter().any(|&c| c == 0 || c > MAX_REGULAR_PER_FLOOR) {
        return Err(SceneError::Config(format!(
            "{total} rooms cannot be spread over {floors} floors (each floor needs a hallway{} and at least one more room, and holds at most {} more)",
            if floors > 1 { ", a stairs room" } else { "" },
            MAX_REGULAR_PER_FLOOR
        )));
    }
    let mut programme = Vec::with_capacity(floors);
    for (f, &count) in counts.iter().enumerate() {
        let mut wanted: Vec<RoomType> = if floors == 1 {
            vec![
                LivingRoom,
                Kitchen,
                Bedroom,
                Bathroom,
                DiningRoom,
                Bedroom,
                Entryway,
                Office,
                Closet,
                LaundryRoom,
            ]
        } else if f == 0 {
            vec![
                Kitchen,
                LivingRoom,
                DiningRoom,
                Toilet,
                Entryway,
                FamilyRoom,
                LaundryRoom,
                Office,
            ]
        } else {
            vec![
                Bedroom, Bathroom, Bedroom, Closet, Bedroom, Office, TvRoom, Bathroom,
            ]
        };
        // A little variety in the optional tail.
        let extras = [Library, Gym, UtilityRoom, TvRoom, FamilyRoom, Office];
        if wanted.len() > 4 && rng.random_bool(0.5) {
            let i = rng.random_range(4..wanted.len());
            wanted[i] = extras[rng.random_range(0..extras.len())];
        }
        wanted.truncate(count);
        programme.push(wanted);
    }
    Ok(programme)
}

/// A room placed along one side of the hallway, before its width is final.
#[derive(Debug, Clone)]
struct SideRoom {
    room_type: RoomType,
    width: i32,
    /// A room carved from this one's far corner (ensuite bathroom, walk-in closet).
    carve: Option<(RoomType, i32, i32)>,
}

/// Draws the plan of a house.
pub fn plan(
    rng: &mut ChaCha8Rng,
    config: &HouseConfig,
    floors: usize,
    total: usize,
) -> Result<Plan> {
    let programme = room_programme(rng, floors, total)?;
    let hall_w = rng.random_range(130..=160);
    let stairs_w = if floors == 3 { 340 } else { 230 };
    let south_d = if floors > 1 {
        rng.random_range(540..=600)
    } else {
        rng.random_range(420..=560)
    };
    let y_hall0 = south_d;
    let y_hall1 = south_d + hall_w;

    let mut p = Plan {
        floors,
        rooms: Vec::new(),
        doors: Vec::new(),
        flights: Vec::new(),
        footprints: Vec::new(),
    };
    let mut stairs_rooms = Vec::new();
    let mut next_group = 0;

    for (f, types) in programme.into_iter().enumerate() {
        let mut types = types;
        // The open-plan block at the east end of the ground floor.
        let mut block: Vec<RoomType> = Vec::new();
        let has = |ts: &[RoomType], t: RoomType| ts.contains(&t);
        if f == 0
            && has(&types, RoomType::Kitchen)
            && has(&types, RoomType::DiningRoom)
            && has(&types, RoomType::LivingRoom)
            && rng.random_bool(config.open_plan_probability)
        {
            block = vec![
                RoomType::LivingRoom,
                RoomType::DiningRoom,
                RoomType::Kitchen,
            ];
            types.retain(|t| !block.contains(t));
        }
        // Carve an ensuite bathroom and a walk-in closet from bedrooms where there are any.
        let mut carves: Vec<RoomType> = Vec::new();
        for t in [RoomType::Bathroom, RoomType::Closet] {
            let bedrooms = types.iter().filter(|&&x| x == RoomType::Bedroom).count();
            // Keep at least two rooms along the hallway so both sides have one.
            if bedrooms > carves.len() && has(&types, t) && types.len() > 2 && rng.random_bool(0.5)
            {
                let i = types.iter().position(|&x| x == t).expect("present");
                types.remove(i);
                carves.push(t);
            }
        }
        let mut side_rooms: Vec<SideRoom> = types
            .iter()
            .map(|&t| {
                let (lo, hi) = width_range(t);
                SideRoom {
                    room_type: t,
                    width: rng.random_range(lo..=hi),
                    carve: None,
                }
            })
            .collect();
        for (k, t) in carves.into_iter().enumerate() {
            let host = side_rooms
                .iter_mut()
                .filter(|s| s.room_type == RoomType::Bedroom)
                .nth(k)
                .expect("a bedroom per carve");
            let (w, d) = (rng.random_range(200..=240), rng.random_range(200..=240));
            host.width += w;
            host.carve = Some((t, w, d));
        }
        // Sides: stairs open the south side, the entryway the north side; the rest balance.
        let mut south: Vec<SideRoom> = Vec::new();
        let mut north: Vec<SideRoom> = Vec::new();
        if floors > 1 {
            south.push(SideRoom {
                room_type: RoomType::Stairs,
                width: stairs_w,
                carve: None,
            });
        }
        if let Some(i) = side_rooms
            .iter()
            .position(|s| s.room_type == RoomType::Entryway)
        {
            north.push(side_rooms.remove(i));
        }
        // Keep the important rooms first but vary the order along the hallway.
        let mut order: Vec<SideRoom> = side_rooms;
        if order.len() > 2 {
            order[1..].shuffle(rng);
        }
        for s in order {
            let ws: i32 = south.iter().map(|r| r.width).sum();
            let wn: i32 = north.iter().map(|r| r.width).sum();
            if ws <= wn {
                south.push(s);
            } else {
                north.push(s);
            }
        }
        if north.is_empty() && south.len() > 1 {
            // The open-plan block lines its kitchen up with the north side, so it needs one.
            north.push(south.pop().expect("two rooms"));
        }
        // Without north rooms the open-plan block still reaches as far north as they would.
        let north_d = if north.is_empty() && block.is_empty() {
            0
        } else {
            rng.random_range(400..=520)
        };
        let len_s: i32 = south.iter().map(|r| r.width).sum();
        let len_n: i32 = north.iter().map(|r| r.width).sum();
        let length = len_s.max(len_n).max(400);
        stretch(&mut south, length);
        stretch(&mut north, length);

        let first_room = p.rooms.len();
        let hallway = push_rect_room(
            &mut p,
            f,
            RoomType::Hallway,
            Rect::new(0, y_hall0, length, y_hall1),
            None,
        );
        // South side: v grows from the hallway (y = y_hall0) towards y = 0.
        let mut x = 0;
        for s in &south {
            let id = place_side_room(&mut p, f, s, x, y_hall0, -1, south_d);
            if s.room_type == RoomType::Stairs {
                stairs_rooms.push(id);
            } else {
                door_to_hallway(
                    &mut p,
                    rng,
                    f,
                    id,
                    hallway,
                    x,
                    x + s.width,
                    y_hall0,
                    s.room_type,
                );
            }
            x += s.width;
        }
        let mut x = 0;
        for s in &north {
            let id = place_side_room(&mut p, f, s, x, y_hall1, 1, north_d);
            door_to_hallway(
                &mut p,
                rng,
                f,
                id,
                hallway,
                x,
                x + s.width,
                y_hall1,
                s.room_type,
            );
            x += s.width;
        }
        let total_d = south_d + hall_w + north_d;
        let mut footprint = Rect::new(0, 0, length, total_d);
        if south.is_empty() {
            footprint.y0 = y_hall0;
        }
        if !block.is_empty() {
            let block_w = rng.random_range(440..=560);
            let (x0, x1) = (length, length + block_w);
            let y_dining = y_hall1 + 120;
            let group = Some(next_group);
            next_group += 1;
            push_rect_room(
                &mut p,
                f,
                RoomType::LivingRoom,
                Rect::new(x0, 0, x1, y_hall0),
                group,
            );
            let dining = push_rect_room(
                &mut p,
                f,
                RoomType::DiningRoom,
                Rect::new(x0, y_hall0, x1, y_dining),
                group,
            );
            push_rect_room(
                &mut p,
                f,
                RoomType::Kitchen,
                Rect::new(x0, y_dining, x1, total_d),
                group,
            );
            p.doors.push(PlanDoor {
                floor: f,
                kind: DoorKind::Opening,
                rooms: [hallway, dining],
                segment: seg(false, length, y_hall0 + 10, y_hall1 - 10),
            });
            footprint.x1 = x1;
        }
        p.footprints.push(footprint);
        debug_assert!(p.rooms[first_room..].iter().all(|r| r.floor == f));
    }

    // Flights and the stairs' doors to the hallways.
    for f in 0..floors.saturating_sub(1) {
        let lane_x0 = if f == 0 {
            10
        } else {
            stairs_w - 10 - FLIGHT_WIDTH
        };
        let y_bottom = y_hall0 - LANDING;
        let y_top = y_bottom - FLIGHT_RUN;
        p.flights.push(Flight {
            from_floor: f,
            footprint: Rect::new(lane_x0, y_top, lane_x0 + FLIGHT_WIDTH, y_bottom),
            y_bottom,
            y_top,
            lower_room: stairs_rooms[f],
            upper_room: stairs_rooms[f + 1],
        });
    }
    for (f, &room) in stairs_rooms.iter().enumerate() {
        let hallway = p
            .rooms
            .iter()
            .position(|r| r.floor == f && r.room_type == RoomType::Hallway)
            .expect("every floor has a hallway");
        // The ground floor's door faces the foot of the first flight; upper floors' doors open
        // onto the walkway beside the flight that arrives from below.
        let (lo, hi) = if f == 0 {
            (15, 15 + 90)
        } else {
            (120, 120 + 90)
        };
        p.doors.push(PlanDoor {
            floor: f,
            kind: DoorKind::Door,
            rooms: [room, hallway],
            segment: seg(true, y_hall0, lo, hi),
        });
    }
    for fl in p.flights.clone() {
        p.doors.push(PlanDoor {
            floor: fl.from_floor,
            kind: DoorKind::Stairs,
            rooms: [fl.lower_room, fl.upper_room],
            segment: seg(true, fl.y_bottom, fl.footprint.x0, fl.footprint.x1),
        });
    }
    Ok(p)
}

/// Widens the rooms of a side so that they fill `length` exactly.
fn stretch(side: &mut [SideRoom], length: i32) {
    let current: i32 = side.iter().map(|r| r.width).sum();
    if side.is_empty() || current >= length {
        return;
    }
    let extra = length - current;
    let n = side.len() as i32;
    for (i, r) in side.iter_mut().enumerate() {
        r.width += extra / n + i32::from((i as i32) < extra % n);
    }
}

fn push_rect_room(p: &mut Plan, floor: usize, t: RoomType, r: Rect, group: Option<usize>) -> usize {
    p.rooms.push(PlanRoom {
        floor,
        room_type: t,
        rects: vec![r],
        polygon: vec![[r.x0, r.y0], [r.x1, r.y0], [r.x1, r.y1], [r.x0, r.y1]],
        open_group: group,
    });
    p.rooms.len() - 1
}

/// Places a side room (and the room carved from it) at `x`, with the hallway edge at `y_edge`
/// and the room extending `depth` in direction `dir` (−1 south, +1 north).
fn place_side_room(
    p: &mut Plan,
    floor: usize,
    s: &SideRoom,
    x: i32,
    y_edge: i32,
    dir: i32,
    depth: i32,
) -> usize {
    let (x0, x1) = (x, x + s.width);
    let y_far = y_edge + dir * depth;
    let Some((carved, w, d)) = s.carve else {
        return push_rect_room(
            p,
            floor,
            s.room_type,
            Rect::new(x0, y_edge, x1, y_far),
            None,
        );
    };
    // The carved room takes the far east corner; the host keeps an L.
    let y_cut = y_far - dir * d;
    let host_rects = vec![
        Rect::new(x0, y_edge, x1 - w, y_far),
        Rect::new(x1 - w, y_edge, x1, y_cut),
    ];
    let mut polygon = vec![
        [x0, y_edge],
        [x1, y_edge],
        [x1, y_cut],
        [x1 - w, y_cut],
        [x1 - w, y_far],
        [x0, y_far],
    ];
    if dir < 0 {
        // Mirrored in y: reverse to keep the outline counter-clockwise.
        polygon.reverse();
    }
    p.rooms.push(PlanRoom {
        floor,
        room_type: s.room_type,
        rects: host_rects,
        polygon,
        open_group: None,
    });
    let host = p.rooms.len() - 1;
    let carved_id = push_rect_room(p, floor, carved, Rect::new(x1 - w, y_cut, x1, y_far), None);
    let door_lo = x1 - w + 20;
    p.doors.push(PlanDoor {
        floor,
        kind: DoorKind::Door,
        rooms: [host, carved_id],
        segment: seg(true, y_cut, door_lo, door_lo + 80),
    });
    host
}

/// Adds the door from a side room to the hallway.
#[allow(clippy::too_many_arguments)]
fn door_to_hallway(
    p: &mut Plan,
    rng: &mut ChaCha8Rng,
    floor: usize,
    room: usize,
    hallway: usize,
    x0: i32,
    x1: i32,
    y: i32,
    t: RoomType,
) {
    let (kind, width) = if t == RoomType::Entryway {
        (DoorKind::Opening, (x1 - x0 - 60).min(200))
    } else {
        (DoorKind::Door, 90)
    };
    let lo_min = x0 + 25;
    let lo_max = (x1 - 25 - width).max(lo_min);
    let lo = rng.random_range(lo_min..=lo_max);
    p.doors.push(PlanDoor {
        floor,
        kind,
        rooms: [room, hallway],
        segment: seg(true, y, lo, lo + width),
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rooms_do_not_overlap_and_stay_in_the_footprint() {
        for seed in 0..50 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let floors = 1 + (seed % 3) as usize;
            let total = (min_rooms(floors) + seed as usize % 5).min(max_rooms(floors));
            let p = plan(&mut rng, &HouseConfig::default(), floors, total).unwrap();
            assert_eq!(p.rooms.len(), total, "seed {seed}");
            for f in 0..floors {
                let rects: Vec<Rect> = p
                    .rooms
                    .iter()
                    .filter(|r| r.floor == f)
                    .flat_map(|r| r.rects.clone())
                    .collect();
                let fp = p.footprints[f];
                for (i, a) in rects.iter().enumerate() {
                    assert!(a.x0 >= fp.x0 && a.y0 >= fp.y0 && a.x1 <= fp.x1 && a.y1 <= fp.y1);
                    for b in &rects[i + 1..] {
                        assert!(
                            !a.overlaps(b),
                            "seed {seed} floor {f}: {a:?} overlaps {b:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn segment_minus_gaps() {
        let s = seg(true, 0, 0, 1000);
        let spans = |v: Vec<Segment>| v.iter().map(|p| (p.lo, p.hi)).collect::<Vec<_>>();
        assert_eq!(
            spans(s.minus(&[(100, 190), (500, 590)], 0)),
            vec![(0, 100), (190, 500), (590, 1000)]
        );
        assert_eq!(
            spans(s.minus(&[(100, 190)], 15)),
            vec![(0, 85), (205, 1000)]
        );
        // Gaps beyond the segment or covering it.
        assert_eq!(spans(s.minus(&[(2000, 2090)], 0)), vec![(0, 1000)]);
        assert!(s.minus(&[(-10, 1010)], 0).is_empty());
    }

    #[test]
    fn rect_minus_hole() {
        let r = Rect::new(0, 0, 10, 10);
        let parts = r.minus(&Rect::new(2, 2, 4, 4));
        let area: i32 = parts.iter().map(|q| q.width() * q.depth()).sum();
        assert_eq!(area, 96);
        assert_eq!(r.minus(&Rect::new(20, 20, 30, 30)), vec![r]);
    }
}
