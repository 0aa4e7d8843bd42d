//! Shared helpers of the continuous simulator's tests: an independent check that an agent is
//! neither inside geometry nor below a floor, built straight from the scene's mesh with parry
//! (not through the simulator's collision world).

#![allow(dead_code)]

use rapier3d::math::{Pose, Vector};
use rapier3d::parry::query::{intersection_test, Ray, RayCast};
use rapier3d::parry::shape::{Capsule, TriMesh as ParryTriMesh};
use spatialnav_scenes::TriMesh;

/// The raw mesh as a parry trimesh (degenerate triangles only dropped, nothing else cleaned).
pub struct Referee {
    mesh: ParryTriMesh,
}

impl Referee {
    /// The referee of a scene mesh.
    pub fn new(mesh: &TriMesh) -> Self {
        let vertices: Vec<Vector> = mesh
            .positions
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]))
            .collect();
        let triangles: Vec<[u32; 3]> = mesh
            .triangles
            .iter()
            .copied()
            .filter(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                (b - a).cross(c - a).length() > 1e-9
            })
            .collect();
        Self {
            mesh: ParryTriMesh::new(vertices, triangles).expect("a usable mesh"),
        }
    }

    /// Why an agent (capsule of `radius`, `height`, feet at `feet`) is in a bad place, if it
    /// is: its capsule, 3 mm thinner, crosses a surface; or the first surface straight below
    /// its feet is not a floor-like one within 0.35 m; or the first surface straight above its
    /// feet faces up (it stands under a floor or inside a closed box).
    pub fn fault(&self, feet: [f64; 3], radius: f64, height: f64) -> Option<String> {
        let s = 0.003;
        let capsule = Capsule::new_z((height / 2.0 - radius) as f32, (radius - s) as f32);
        let centre = Vector::new(
            feet[0] as f32,
            feet[1] as f32,
            (feet[2] + height / 2.0) as f32,
        );
        let hit = intersection_test(
            &Pose::from_translation(centre),
            &capsule,
            &Pose::IDENTITY,
            &self.mesh,
        )
        .map(|h| h.intersecting)
        .unwrap_or(true);
        if hit {
            return Some(format!("capsule at {feet:?} intersects the mesh"));
        }
        // The capsule's round bottom may rest on an edge with its axis past it (a stair's open
        // side): some point of its footprint must have a floor-like surface just below.
        let origin = Vector::new(feet[0] as f32, feet[1] as f32, (feet[2] + 0.05) as f32);
        let footprint = (0..17).map(|k| {
            if k == 0 {
                origin
            } else {
                let a = k as f32 * std::f32::consts::FRAC_PI_8;
                let r = radius as f32;
                origin + Vector::new(r * a.cos(), r * a.sin(), 0.0)
            }
        });
        let mut below = None;
        for o in footprint {
            let down =
                self.mesh
                    .cast_local_ray_and_get_normal(&Ray::new(o, -Vector::Z), 0.4, false);
            match down {
                Some(h) if self.face_up(h.subshape) => {
                    below = None;
                    break;
                }
                Some(h) => {
                    below = Some(format!(
                        "below the feet at {feet:?} is a surface with normal {:?} at {:.3} m",
                        h.normal, h.time_of_impact
                    ))
                }
                None => {
                    below.get_or_insert(format!(
                        "no floor within 0.35 m below the capsule at {feet:?}"
                    ));
                }
            }
        }
        if let Some(why) = below {
            return Some(why);
        }
        let up =
            self.mesh
                .cast_local_ray_and_get_normal(&Ray::new(origin, Vector::Z), 100.0, false);
        if let Some(h) = up {
            if self.face_up(h.subshape) {
                return Some(format!(
                    "the first surface above {feet:?} faces up ({:.3} m): under a floor or inside a box",
                    h.time_of_impact
                ));
            }
        }
        None
    }

    fn face_up(&self, triangle: u32) -> bool {
        self.mesh
            .triangle(triangle)
            .normal()
            .is_some_and(|n| n.z > 0.7)
    }
}

/// The floor-level position of a viewpoint (its camera is `height` above the floor).
pub fn floor_of(v: &spatialnav_scenes::Viewpoint) -> [f64; 3] {
    let h = v.height.unwrap_or(1.5);
    [v.position[0], v.position[1], v.position[2] - h]
}
