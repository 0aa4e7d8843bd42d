//! What a viewpoint sees: sightings from the pre-exploration (object id → ray hits per
//! viewpoint), distances from a camera to an object's box, and the 36 discretised MatterSim
//! views (12 headings × 3 elevations) an object appears in, with its rough 2-D box in each.

use spatialnav_scenes::geometry::{dot, sub};
use spatialnav_scenes::{Obb, Scene, SceneObject};

/// The fewest ray hits from a viewpoint for an object to count as seen from it.
pub const MIN_HITS: usize = 3;

/// "A few metres": an object within this distance of a viewpoint (camera to box, same floor)
/// may be mentioned at that viewpoint even when the pre-exploration's rays missed it.
pub const NEAR_DISTANCE: f64 = 3.0;

/// REVERIE's range: an object is listed as visible from a viewpoint (and the viewpoint is a
/// goal of the object) only when it is seen and its box is within this distance of the camera.
pub const REVERIE_RANGE: f64 = 3.0;

/// Width of a MatterSim discretised view in pixels, as in REVERIE's `bbox2d`.
pub const VIEW_WIDTH: f64 = 640.0;
/// Height of a MatterSim discretised view in pixels.
pub const VIEW_HEIGHT: f64 = 480.0;
/// Vertical field of view of a discretised view (MatterSim's 60°).
pub const VIEW_VFOV: f64 = std::f64::consts::FRAC_PI_3;

/// The number of ray hits an object got from a viewpoint (0 when unlisted or out of range).
pub fn hits(visible: &[Vec<(u32, usize)>], viewpoint: usize, object: u32) -> usize {
    visible
        .get(viewpoint)
        .and_then(|list| list.iter().find(|(id, _)| *id == object))
        .map_or(0, |&(_, h)| h)
}

/// Whether an object counts as seen from a viewpoint (at least [`MIN_HITS`] ray hits).
pub fn sees(visible: &[Vec<(u32, usize)>], viewpoint: usize, object: u32) -> bool {
    hits(visible, viewpoint, object) >= MIN_HITS
}

/// The distance from a point to an oriented box (0 inside it).
pub fn box_distance(obb: &Obb, p: [f64; 3]) -> f64 {
    obb.distance_to(p)
}

/// The floor of a room id (`None` when the scene has no such room).
pub fn room_floor(scene: &Scene, room: usize) -> Option<usize> {
    room_by_id(scene, room).map(|r| r.floor)
}

/// The room with an id (rooms are stored at their index; a search covers other layouts).
pub fn room_by_id(scene: &Scene, room: usize) -> Option<&spatialnav_scenes::Room> {
    let rooms = &scene.ground_truth.rooms;
    match rooms.get(room) {
        Some(r) if r.id == room => Some(r),
        _ => rooms.iter().find(|r| r.id == room),
    }
}

/// The room of a viewpoint (`usize::MAX` when the scene does not say).
pub fn viewpoint_room(scene: &Scene, viewpoint: usize) -> usize {
    scene
        .viewpoint_rooms
        .get(viewpoint)
        .copied()
        .unwrap_or(usize::MAX)
}

/// The floor of a viewpoint: its room's floor, else the floor holding its camera height
/// 1.5 m above the walking surface.
pub fn viewpoint_floor(scene: &Scene, viewpoint: usize) -> Option<usize> {
    room_floor(scene, viewpoint_room(scene, viewpoint)).or_else(|| {
        let z = scene.graph.viewpoint(viewpoint).position[2] - 1.5;
        scene.ground_truth.floor_at(z)
    })
}

/// Whether an object is within [`NEAR_DISTANCE`] of a viewpoint's camera, on the same floor.
pub fn is_near(scene: &Scene, viewpoint: usize, object: &SceneObject) -> bool {
    room_floor(scene, object.room) == viewpoint_floor(scene, viewpoint)
        && box_distance(&object.obb, scene.graph.viewpoint(viewpoint).position) <= NEAR_DISTANCE
}

/// Whether an object may be mentioned at a viewpoint: seen from it or near it.
pub fn perceivable(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    viewpoint: usize,
    object: &SceneObject,
) -> bool {
    sees(visible, viewpoint, object.id) || is_near(scene, viewpoint, object)
}

/// Whether a viewpoint is a REVERIE goal of an object: the object is seen from it, within
/// [`REVERIE_RANGE`], and the viewpoint stands in the object's room.
pub fn is_reverie_goal(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    viewpoint: usize,
    object: &SceneObject,
) -> bool {
    viewpoint_room(scene, viewpoint) == object.room
        && in_reverie_range(scene, visible, viewpoint, object)
}

/// Whether an object belongs in a viewpoint's REVERIE visible-object list: seen from it and
/// within [`REVERIE_RANGE`] (whatever room it stands in).
pub fn in_reverie_range(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    viewpoint: usize,
    object: &SceneObject,
) -> bool {
    sees(visible, viewpoint, object.id)
        && box_distance(&object.obb, scene.graph.viewpoint(viewpoint).position) <= REVERIE_RANGE
}

/// The heading (0 = +y, clockwise positive) and elevation (up positive) of a discretised view
/// `0..36`: view `12·e + h` looks at heading `30°·h` and elevation `30°·(e − 1)`, as MatterSim
/// numbers them.
pub fn view_direction(view: usize) -> (f64, f64) {
    let step = std::f64::consts::PI / 6.0;
    ((view % 12) as f64 * step, ((view / 12) as f64 - 1.0) * step)
}

/// The discretised views of a camera at `camera` in which an object's box appears, each with
/// the box's rough 2-D bounds `[x, y, w, h]` in a 640×480 image (the projected hull of 27
/// points of the box, clipped to the image). Never empty: when no sample point projects into
/// any view (a box right under the camera), the view nearest the box centre's direction is
/// given with the whole image as its bounds.
pub fn object_views(camera: [f64; 3], obb: &Obb) -> Vec<(u8, [i32; 4])> {
    let axes = obb.axes();
    let samples: Vec<[f64; 3]> = (0..27)
        .map(|k| {
            let s = [
                (k % 3) as f64 - 1.0,
                ((k / 3) % 3) as f64 - 1.0,
                (k / 9) as f64 - 1.0,
            ];
            let mut p = obb.center;
            for (i, axis) in axes.iter().enumerate() {
                for d in 0..3 {
                    p[d] += s[i] * obb.radii[i] * axis[d];
                }
            }
            p
        })
        .collect();
    let focal = VIEW_HEIGHT / 2.0 / (VIEW_VFOV / 2.0).tan();
    let mut out = Vec::new();
    for view in 0..36 {
        let (h, e) = view_direction(view);
        let forward = [h.sin() * e.cos(), h.cos() * e.cos(), e.sin()];
        let right = [h.cos(), -h.sin(), 0.0];
        let up = spatialnav_scenes::geometry::cross(right, forward);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let mut inside = false;
        for p in &samples {
            let d = sub(*p, camera);
            let z = dot(d, forward);
            if z < 0.05 {
                continue;
            }
            let u = VIEW_WIDTH / 2.0 + focal * dot(d, right) / z;
            let v = VIEW_HEIGHT / 2.0 - focal * dot(d, up) / z;
            inside |= (0.0..=VIEW_WIDTH).contains(&u) && (0.0..=VIEW_HEIGHT).contains(&v);
            lo = [lo[0].min(u), lo[1].min(v)];
            hi = [hi[0].max(u), hi[1].max(v)];
        }
        if !inside {
            continue;
        }
        let x0 = lo[0].clamp(0.0, VIEW_WIDTH).round() as i32;
        let y0 = lo[1].clamp(0.0, VIEW_HEIGHT).round() as i32;
        let x1 = hi[0].clamp(0.0, VIEW_WIDTH).round() as i32;
        let y1 = hi[1].clamp(0.0, VIEW_HEIGHT).round() as i32;
        if x1 > x0 && y1 > y0 {
            out.push((view as u8, [x0, y0, x1 - x0, y1 - y0]));
        }
    }
    if out.is_empty() {
        let (h, e) = spatialnav_scenes::direction(&camera, &obb.center);
        let step = std::f64::consts::PI / 6.0;
        let hi = (h.rem_euclid(std::f64::consts::TAU) / step).round() as usize % 12;
        let ei = ((e / step).round() + 1.0).clamp(0.0, 2.0) as usize;
        out.push((
            (ei * 12 + hi) as u8,
            [0, 0, VIEW_WIDTH as i32, VIEW_HEIGHT as i32],
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_distance_is_zero_inside_and_euclidean_outside() {
        let b = Obb::from_corners([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        assert_eq!(box_distance(&b, [0.5, 0.5, 0.5]), 0.0);
        assert!((box_distance(&b, [2.0, 0.5, 0.5]) - 1.0).abs() < 1e-12);
        assert!((box_distance(&b, [2.0, 2.0, 0.5]) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn a_box_straight_ahead_is_in_the_level_view_at_heading_zero() {
        // Camera at the origin, box 3 m along +y at eye level: heading 0, elevation 0 is view 12.
        let b = Obb::upright([0.0, 3.0, 0.0], 0.0, [0.3, 0.3, 0.3]);
        let views = object_views([0.0, 0.0, 0.0], &b);
        let (v, bbox) = views.iter().find(|(v, _)| *v == 12).copied().unwrap();
        assert_eq!(v, 12);
        // Centred in the image.
        let cx = bbox[0] + bbox[2] / 2;
        let cy = bbox[1] + bbox[3] / 2;
        assert!((cx - 320).abs() <= 2 && (cy - 240).abs() <= 2, "{bbox:?}");
        // The box is also at the edge of the neighbouring headings (±30°, 75° wide views) but
        // never behind the camera.
        assert!(
            views
                .iter()
                .all(|(v, _)| [11, 12, 13, 0, 1, 23, 24, 25, 35].contains(&(*v as usize))),
            "{views:?}"
        );
        // A box to the right (+x) is in heading 90° (index 3).
        let r = Obb::upright([3.0, 0.0, -1.0], 0.0, [0.3, 0.3, 0.3]);
        let views = object_views([0.0, 0.0, 0.0], &r);
        assert!(views.iter().any(|(v, _)| *v % 12 == 3), "{views:?}");
    }

    #[test]
    fn a_box_under_the_camera_still_gets_a_view() {
        let b = Obb::upright([0.0, 0.0, -1.5], 0.0, [0.01, 0.01, 0.01]);
        let views = object_views([0.0, 0.0, 0.0], &b);
        assert_eq!(views.len(), 1);
        assert!(views[0].0 < 12, "{views:?}");
    }
}
