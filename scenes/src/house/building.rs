//! The house as one labelled triangle mesh: floors, ceilings, walls with door openings, stairs,
//! railings and furniture (boxes and simple composites).

use crate::category::{Category, RoomType};
use crate::geometry::Obb;
use crate::mesh::{Surface, TriMesh};
use crate::scene::SceneObject;

use super::layout::{Plan, Rect, HALF_WALL, STEP_COUNT, TREAD};

/// Heights of the building, in metres.
#[derive(Debug, Clone, Copy)]
pub struct Storeys {
    /// Floor-to-floor height.
    pub storey: f64,
    /// Ceiling height above each floor.
    pub ceiling: f64,
    /// Clear height of doors and openings.
    pub door: f64,
}

/// A colour near `base`, varied by `key` so neighbouring instances can be told apart.
pub fn vary(base: [u8; 3], key: u64) -> [u8; 3] {
    // SplitMix64 of the key: a fixed, well-mixed offset per instance.
    let mut z = key.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    let jitter = |c: u8, shift: u32| {
        let d = ((z >> shift) & 0x1f) as i32 - 16;
        (c as i32 + d).clamp(0, 255) as u8
    };
    [jitter(base[0], 0), jitter(base[1], 8), jitter(base[2], 16)]
}

fn surface(category: Category, instance: u32, key: u64) -> Surface {
    Surface {
        category,
        instance,
        colour: vary(category.colour(), key),
    }
}

fn cm(v: i32) -> f64 {
    v as f64 / 100.0
}

/// Builds the mesh of a house.
pub fn build(plan: &Plan, objects: &[SceneObject], h: Storeys) -> TriMesh {
    let mut mesh = TriMesh::new();
    for f in 0..plan.floors {
        let z = f as f64 * h.storey;
        let holes = plan.holes(f);
        let flights_up: Vec<Rect> = plan.flights_from(f).map(|fl| fl.footprint).collect();
        for (i, room) in plan.rooms.iter().enumerate().filter(|(_, r)| r.floor == f) {
            let floor_cat = Category::FLOOR;
            let key = i as u64 * 7 + room_tint(room.room_type);
            for r in &room.rects {
                for piece in subtract_all(*r, &holes) {
                    push_horizontal(&mut mesh, piece, z, true, surface(floor_cat, 0, key));
                }
                for piece in subtract_all(*r, &flights_up) {
                    push_horizontal(
                        &mut mesh,
                        piece,
                        z + h.ceiling,
                        false,
                        surface(Category::CEILING, 0, 1000 + i as u64),
                    );
                }
            }
        }
        // The slab edges around each stairwell, between this floor's ceiling and the next floor.
        for r in &flights_up {
            let wall = surface(Category::CEILING, 0, 999);
            let lo = [cm(r.x0), cm(r.y0), z + h.ceiling];
            let hi = [cm(r.x1), cm(r.y1), z + h.storey];
            push_well(&mut mesh, lo, hi, wall);
        }
        // Walls, with gaps for doors and a lintel above each.
        for (k, (s, a, _)) in plan.boundaries(f).into_iter().enumerate() {
            let wall = surface(Category::WALL, 0, 5000 + a as u64 * 31 + k as u64 % 3);
            // Solid wall beside the gaps, a lintel above each gap, in order along the line.
            let gaps = plan.gaps_on(f, &s);
            let mut pieces: Vec<(i32, i32, f64)> = s
                .minus(&gaps, 0)
                .into_iter()
                .map(|p| (p.lo, p.hi, 0.0))
                .chain(
                    gaps.iter()
                        .map(|&(lo, hi)| (lo.max(s.lo), hi.min(s.hi), h.door))
                        .filter(|(lo, hi, _)| lo < hi),
                )
                .collect();
            pieces.sort_by_key(|p| p.0);
            for (lo, hi, bottom) in pieces {
                let (a0, a1) = (cm(lo), cm(hi));
                let t = cm(HALF_WALL);
                let at = cm(s.at);
                let (lo3, hi3) = if s.along_x {
                    ([a0, at - t, z + bottom], [a1, at + t, z + h.ceiling])
                } else {
                    ([at - t, a0, z + bottom], [at + t, a1, z + h.ceiling])
                };
                mesh.push_box(&Obb::from_corners(lo3, hi3), wall);
            }
        }
    }
    // Stairs: one solid block per step, so a walking agent meets each riser.
    let rise = h.storey / STEP_COUNT as f64;
    for (n, fl) in plan.flights.iter().enumerate() {
        let z = fl.from_floor as f64 * h.storey;
        let dir = (fl.y_top - fl.y_bottom).signum();
        let step_surface = surface(Category::STAIRS, 0, 7000 + n as u64);
        for k in 1..STEP_COUNT {
            let ya = fl.y_bottom + dir * (k - 1) * TREAD;
            let yb = ya + dir * TREAD;
            mesh.push_box(
                &Obb::from_corners(
                    [cm(fl.footprint.x0), cm(ya.min(yb)), z],
                    [cm(fl.footprint.x1), cm(ya.max(yb)), z + k as f64 * rise],
                ),
                step_surface,
            );
        }
        // A railing along the open side of the stairwell on the floor above, and across its foot.
        let rail = surface(Category::RAILING, 0, 8000 + n as u64);
        let top = z + h.storey;
        let r = fl.footprint;
        let (x_open, y_foot) = if fl.footprint.x0 <= 10 {
            (r.x1, r.y1)
        } else {
            (r.x0, r.y1)
        };
        mesh.push_box(
            &Obb::from_corners(
                [cm(x_open) - 0.03, cm(r.y0), top],
                [cm(x_open) + 0.03, cm(r.y1), top + 1.0],
            ),
            rail,
        );
        mesh.push_box(
            &Obb::from_corners(
                [cm(r.x0), cm(y_foot) - 0.03, top],
                [cm(r.x1), cm(y_foot) + 0.03, top + 1.0],
            ),
            rail,
        );
    }
    for o in objects {
        push_object(&mut mesh, o);
    }
    mesh
}

/// A per-room-type offset so that floors of different room types differ a little in tone.
fn room_tint(t: RoomType) -> u64 {
    t.label() as u64
}

fn subtract_all(r: Rect, holes: &[Rect]) -> Vec<Rect> {
    let mut parts = vec![r];
    for h in holes {
        parts = parts.into_iter().flat_map(|p| p.minus(h)).collect();
    }
    parts
}

/// A horizontal rectangle facing up (floor) or down (ceiling).
fn push_horizontal(mesh: &mut TriMesh, r: Rect, z: f64, up: bool, s: Surface) {
    let (x0, y0, x1, y1) = (cm(r.x0), cm(r.y0), cm(r.x1), cm(r.y1));
    let quad = if up {
        [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
    } else {
        [[x0, y0, z], [x0, y1, z], [x1, y1, z], [x1, y0, z]]
    };
    mesh.push_quad(quad, s);
}

/// The four inward-facing sides of a vertical shaft.
fn push_well(mesh: &mut TriMesh, lo: [f64; 3], hi: [f64; 3], s: Surface) {
    let (x0, y0, z0) = (lo[0], lo[1], lo[2]);
    let (x1, y1, z1) = (hi[0], hi[1], hi[2]);
    mesh.push_quad([[x0, y0, z0], [x0, y0, z1], [x1, y0, z1], [x1, y0, z0]], s);
    mesh.push_quad([[x1, y1, z0], [x1, y1, z1], [x0, y1, z1], [x0, y1, z0]], s);
    mesh.push_quad([[x0, y1, z0], [x0, y1, z1], [x0, y0, z1], [x0, y0, z0]], s);
    mesh.push_quad([[x1, y0, z0], [x1, y0, z1], [x1, y1, z1], [x1, y1, z0]], s);
}

/// An object as a box or a simple composite of boxes, all with its category and instance.
fn push_object(mesh: &mut TriMesh, o: &SceneObject) {
    let s = surface(o.category, o.id, o.id as u64);
    let b = o.obb;
    let [ru, rv, rz] = b.radii;
    // A part given in the object's own frame: centre offsets and half-extents along axis0,
    // axis1 and up.
    let part =
        |mesh: &mut TriMesh, du: f64, dv: f64, dz: f64, hu: f64, hv: f64, hz: f64, s: Surface| {
            let c = [
                b.center[0] + du * b.axis0[0] + dv * b.axis1[0],
                b.center[1] + du * b.axis0[1] + dv * b.axis1[1],
                b.center[2] + dz,
            ];
            mesh.push_box(
                &Obb {
                    center: c,
                    axis0: b.axis0,
                    axis1: b.axis1,
                    radii: [hu, hv, hz],
                },
                s,
            );
        };
    let leg = 0.025;
    match o.category.name() {
        "table" => {
            let top = 0.025_f64.min(rz);
            part(mesh, 0.0, 0.0, rz - top, ru, rv, top, s);
            for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                part(
                    mesh,
                    su * (ru - leg),
                    sv * (rv - leg),
                    -top,
                    leg,
                    leg,
                    rz - top,
                    s,
                );
            }
        }
        "chair" | "stool" => {
            let seat_z = -rz + 0.9 * rz;
            part(mesh, 0.0, 0.0, seat_z, ru, rv, 0.03, s);
            for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let h = (seat_z + rz) / 2.0;
                part(
                    mesh,
                    su * (ru - leg),
                    sv * (rv - leg),
                    -rz + h,
                    leg,
                    leg,
                    h,
                    s,
                );
            }
            if o.category.name() == "chair" {
                // The back stands on the side away from where the chair faces.
                let back_h = (rz - seat_z) / 2.0;
                part(mesh, 0.0, -rv + 0.03, seat_z + back_h, ru, 0.03, back_h, s);
            }
        }
        "sofa" => {
            part(
                mesh,
                0.0,
                0.1 * rv,
                -rz + 0.45 * rz,
                ru,
                0.9 * rv,
                0.45 * rz,
                s,
            );
            part(mesh, 0.0, -rv + 0.1 * rv, 0.0, ru, 0.1 * rv, rz, s);
            for su in [-1.0, 1.0] {
                part(
                    mesh,
                    su * (ru - 0.08),
                    0.1 * rv,
                    -rz + 0.6 * rz,
                    0.08,
                    0.9 * rv,
                    0.6 * rz,
                    s,
                );
            }
        }
        "bed" => {
            part(mesh, 0.0, 0.05, -0.1 * rz, ru, rv - 0.05, 0.9 * rz, s);
            part(mesh, 0.0, -rv + 0.03, 0.0, ru, 0.03, rz, s);
        }
        _ => mesh.push_box(&b, s),
    }
}
