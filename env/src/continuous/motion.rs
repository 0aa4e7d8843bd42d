//! Motion: the agent is a vertical capsule moved by rapier's
//! [`KinematicCharacterController`] against the scene's triangle mesh.
//!
//! Design:
//! - [`CollisionWorld`] is built once per scene: the mesh is checked and cleaned
//!   ([`MeshReport`]), turned into one fixed rapier trimesh collider, and the broad phase is
//!   filled once. A step only borrows a query pipeline from it (a struct of references) and
//!   rebuilds nothing.
//! - [`Mover`] holds the controller, tuned for this use: absolute lengths (not relative to the
//!   capsule), autostep up to [`AgentConfig::max_climb`] so stairs are climbed, snap to ground
//!   over the same height so they are walked down, and no dynamic bodies. The capsule keeps the
//!   controller's `offset` gap (1 cm) to every surface.
//! - An agent without sliding (RxR-CE): the controller still slides (else it stops on the
//!   floor it stands on and cannot climb a riser), but a move that did not go nearly straight
//!   ahead is cut back to where it first touched a wall.
//! - A capsule that starts exactly `offset` from a stair's riser can fail to step up it (the
//!   controller's upward test touches at once); a blocked move is retried once from 2 cm
//!   further back, and the better of the two kept.
//! - The same holds for the floor: a capsule resting on it is exactly the controller's gap
//!   above it, where the sweep counts the floor as a hit, slides along it and nudges off it,
//!   and ends up to 3 mm short or aside of a free step (and takes more iterations). The sweep
//!   is therefore made with the capsule lifted by [`SWEEP_LIFT`] (1 mm), out of reach of the
//!   floor; the controller's snap to the ground and the support check below put it back.
//! - A forward move is one `move_shape` call for the whole step (the controller sweeps the
//!   capsule, so a long step cannot tunnel). After it, the capsule must have a walkable
//!   surface within a step below it (a downward sweep whose contact normal is no steeper than
//!   `max_slope`, or an edge with such a surface under the capsule's axis within a step, like
//!   a stair's nosing; the edge of a ledge does not count, though the controller calls it
//!   ground);
//!   it is put down on it (on level floor exactly `offset` above it, measured with a ray:
//!   the shape casts stop only within about 1.5 mm of their target gap, so without this the
//!   height would wander by that much from step to step), and without one the move is
//!   undone: a drop higher than a step stops the agent as a wall does, as a navmesh would
//!   (there is no falling). Last, a
//!   safety net: if the capsule at the new place intersects the mesh (a numerical slip of the
//!   sweep), the move is undone and counted as a collision. So the agent never ends a step
//!   inside geometry, whatever the controller does.
//! - **Collision** (what [`MoveOutcome::collided`] counts, VLN-CE's "collisions" measure): a
//!   forward move whose displacement along the facing direction, on the floor plane, is less
//!   than 90 % of the step — blocked, or slid along a wall at more than about 25°. Climbing a
//!   stair step is not a collision (the riser is stepped over, not slid along). Contacts with
//!   non-ground surfaces are counted separately in [`MoveOutcome::wall_contacts`].
//! - The agent's position is the bottom of its capsule (its feet), which is `offset` above the
//!   floor it stands on.
//! - So on open level floor a forward move goes exactly `forward_step` along the heading and
//!   keeps the height: what [`super::ContinuousScene::forward`]'s fast path gives without
//!   the controller where the grid shows the whole corridor open (see [`super::navgrid`]).
//!   [`Mover::forward`] itself never takes the fast path: it is the reference the fast path
//!   is tested against (`tests/continuous_fast.rs`).
//! - [`naive_forward`] is the reference of the benchmark: the controller's default settings
//!   (but z up and autostep on, which the stairs need) and a fresh physics world, hence a fresh
//!   broad phase and query pipeline, for every step.

use rapier3d::control::{CharacterAutostep, CharacterLength, KinematicCharacterController};
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::query::{Ray, RayCast, ShapeCastOptions};
use rapier3d::parry::shape::{Capsule, SharedShape, TriMesh as ParryTriMesh};
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, QueryPipeline};

use spatialnav_scenes::{SceneError, TriMesh};

use super::frame::{finite3, from_vec3, heading_direction, to_vec3};
use crate::error::{EnvError, Result};

/// The gap the controller keeps between the capsule and every surface (m).
pub const OFFSET: f64 = 0.01;

/// How far (m) the capsule is lifted off its floor for the controller's sweep. Resting on a
/// floor, the capsule is exactly the controller's gap above it, where the sweep counts the
/// floor as a hit, slides along it and nudges off it, and ends up to 3 mm short or aside of a
/// free step; lifted, a level sweep does not reach the floor, and the snap to the ground and
/// the support check put the feet back on it.
pub const SWEEP_LIFT: f64 = 0.001;

/// The share of the step a forward move must make along the facing direction not to count as
/// a collision.
pub const COLLISION_FRACTION: f64 = 0.9;

/// The agent's body and its action space: one of VLN-CE's two presets or a variant.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentConfig {
    /// The preset's name (`"R2R-CE"`, `"RxR-CE"`, or any label of a variant).
    pub name: String,
    /// Capsule radius (m).
    pub radius: f64,
    /// Capsule height, feet to top of head (m).
    pub height: f64,
    /// Length of one MOVE_FORWARD (m).
    pub forward_step: f64,
    /// Angle of one TURN_LEFT / TURN_RIGHT (radians).
    pub turn_angle: f64,
    /// Angle of one LOOK_UP / LOOK_DOWN (radians); `None` when the preset has no such actions.
    pub tilt_angle: Option<f64>,
    /// The most low-level actions of an episode (STOP included).
    pub max_steps: usize,
    /// Whether a move that hits a wall slides along it (R2R-CE) or stops at the contact
    /// (RxR-CE).
    pub sliding: bool,
    /// The tallest step climbed automatically (m).
    pub max_climb: f64,
    /// The steepest slope walked up (radians).
    pub max_slope: f64,
}

impl AgentConfig {
    /// R2R-CE: radius 0.1 m, height 1.5 m, forward 0.25 m, turns 15°, at most 500 steps,
    /// sliding on.
    pub fn r2r_ce() -> Self {
        Self {
            name: "R2R-CE".into(),
            radius: 0.1,
            height: 1.5,
            forward_step: 0.25,
            turn_angle: 15f64.to_radians(),
            tilt_angle: None,
            max_steps: 500,
            sliding: true,
            max_climb: 0.2,
            max_slope: 45f64.to_radians(),
        }
    }

    /// RxR-CE: radius 0.18 m, height 0.88 m, forward 0.25 m, turns 30°, LOOK_UP/LOOK_DOWN 30°,
    /// at most 500 steps, sliding off.
    pub fn rxr_ce() -> Self {
        Self {
            name: "RxR-CE".into(),
            radius: 0.18,
            height: 0.88,
            forward_step: 0.25,
            turn_angle: 30f64.to_radians(),
            tilt_angle: Some(30f64.to_radians()),
            max_steps: 500,
            sliding: false,
            max_climb: 0.2,
            max_slope: 45f64.to_radians(),
        }
    }

    /// Checks that every length and angle is usable, naming the first that is not.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(EnvError::Config(format!("agent {:?}: {m}", self.name)));
        let positive = [
            ("radius", self.radius),
            ("height", self.height),
            ("forward_step", self.forward_step),
            ("turn_angle", self.turn_angle),
            ("max_climb", self.max_climb),
            ("max_slope", self.max_slope),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{field} must be a positive finite number, not {v}"));
            }
        }
        if self.height < 2.0 * self.radius + 0.01 {
            return bad(format!(
                "height {} m must exceed the capsule's diameter {} m",
                self.height,
                2.0 * self.radius
            ));
        }
        if let Some(t) = self.tilt_angle {
            if !(t.is_finite() && t > 0.0) {
                return bad(format!(
                    "tilt_angle must be a positive finite number, not {t}"
                ));
            }
        }
        if self.max_slope >= std::f64::consts::FRAC_PI_2 {
            return bad(format!(
                "max_slope {} rad must be below 90°",
                self.max_slope
            ));
        }
        if self.max_steps == 0 {
            return bad("max_steps must be at least 1".into());
        }
        Ok(())
    }
}

/// What cleaning a scene mesh for collision found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MeshReport {
    /// Triangles in the scene's mesh.
    pub triangles: usize,
    /// Triangles kept in the collider.
    pub kept: usize,
    /// Dropped: a repeated corner or (nearly) zero area.
    pub degenerate: usize,
    /// Dropped: the same three corners as an earlier triangle.
    pub duplicates: usize,
    /// Edges shared by more than two kept triangles (kept: a collider needs no manifold, and
    /// walls meeting floors make such edges in ordinary scenes).
    pub non_manifold_edges: usize,
}

impl MeshReport {
    /// A sentence on what was dropped, or `None` when no triangle was degenerate. Duplicates
    /// and non-manifold edges alone are ordinary (boxes sharing a face, walls meeting floors:
    /// the procedural houses have both), so they are only mentioned beside degenerate ones.
    pub fn note(&self) -> Option<String> {
        (self.degenerate > 0).then(|| {
            format!(
                "of its {} triangles, {} degenerate and {} duplicate ones were dropped from the collision mesh ({} kept; {} non-manifold edges kept)",
                self.triangles, self.degenerate, self.duplicates, self.kept, self.non_manifold_edges
            )
        })
    }
}

/// The scene's geometry for collision: one fixed trimesh collider in a rapier world whose
/// broad phase is filled once, plus the same trimesh for direct parry queries.
pub struct CollisionWorld {
    world: PhysicsWorld,
    shape: SharedShape,
    /// For each collider triangle, its index in the scene's mesh.
    source: Vec<u32>,
    report: MeshReport,
}

impl std::fmt::Debug for CollisionWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionWorld")
            .field("report", &self.report)
            .finish_non_exhaustive()
    }
}

/// A ray's first hit on the mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance along the (unit) direction.
    pub distance: f64,
    /// The hit triangle's unit normal, as wound in the mesh (not flipped toward the ray).
    pub normal: [f64; 3],
    /// The hit triangle's index in the scene's mesh.
    pub triangle: usize,
}

impl CollisionWorld {
    /// Builds the collision world of a mesh: rejects non-finite coordinates and corner indices
    /// out of range, drops degenerate and duplicate triangles (see [`MeshReport`]) and fails
    /// when no triangle is left.
    pub fn from_mesh(mesh: &TriMesh) -> Result<Self> {
        let invalid =
            |m: String| EnvError::Scene(SceneError::Invalid(format!("collision mesh: {m}")));
        for (i, p) in mesh.positions.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(invalid(format!(
                    "vertex {i} has a non-finite coordinate {p:?}; every position must be a finite number of metres"
                )));
            }
        }
        let n = mesh.positions.len();
        let mut report = MeshReport {
            triangles: mesh.triangles.len(),
            ..MeshReport::default()
        };
        let mut seen = std::collections::HashSet::new();
        let mut edges: std::collections::HashMap<(u32, u32), u32> = Default::default();
        let mut indices = Vec::with_capacity(mesh.triangles.len());
        let mut source = Vec::with_capacity(mesh.triangles.len());
        // Corners are merged by exact position so that duplicates and shared edges are found
        // across separately pushed quads.
        let mut vertex_id: std::collections::HashMap<[u32; 3], u32> = Default::default();
        let mut vertices: Vec<Vector> = Vec::new();
        let mut id_of = |p: [f32; 3]| -> u32 {
            let key = p.map(|v| (v + 0.0).to_bits());
            *vertex_id.entry(key).or_insert_with(|| {
                vertices.push(Vector::new(p[0], p[1], p[2]));
                vertices.len() as u32 - 1
            })
        };
        for (t, tri) in mesh.triangles.iter().enumerate() {
            if let Some(&bad) = tri.iter().find(|&&c| c as usize >= n) {
                return Err(invalid(format!(
                    "triangle {t} names vertex {bad}, but the mesh has {n} vertices"
                )));
            }
            let c = tri.map(|i| mesh.positions[i as usize]);
            let ids = c.map(&mut id_of);
            let [a, b, cc] = c.map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [cc[0] - a[0], cc[1] - a[1], cc[2] - a[2]];
            let cross = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let area2 = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
            if ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] || area2 < 1e-10 {
                report.degenerate += 1;
                continue;
            }
            let mut key = ids;
            key.sort_unstable();
            if !seen.insert(key) {
                report.duplicates += 1;
                continue;
            }
            for k in 0..3 {
                let (p, q) = (ids[k], ids[(k + 1) % 3]);
                *edges.entry((p.min(q), p.max(q))).or_default() += 1;
            }
            indices.push(ids);
            source.push(t as u32);
        }
        report.kept = indices.len();
        report.non_manifold_edges = edges.values().filter(|&&k| k > 2).count();
        if indices.is_empty() {
            return Err(invalid(format!(
                "none of its {} triangles has an area ({} degenerate, {} duplicates): nothing to collide with",
                report.triangles, report.degenerate, report.duplicates
            )));
        }
        let trimesh = ParryTriMesh::new(vertices, indices)
            .map_err(|e| invalid(format!("rapier refused the triangles: {e}")))?;
        let shape = SharedShape::new(trimesh);
        let mut world = PhysicsWorld::new();
        world.insert_collider(ColliderBuilder::new(shape.clone()).build(), None);
        // Fills the broad phase once; nothing moves afterwards.
        world.step();
        Ok(Self {
            world,
            shape,
            source,
            report,
        })
    }

    /// What cleaning the mesh found.
    pub fn report(&self) -> &MeshReport {
        &self.report
    }

    /// A query pipeline over the scene (references only: cheap to make).
    pub(crate) fn query(&self) -> QueryPipeline<'_> {
        self.world.query_pipeline()
    }

    fn trimesh(&self) -> &ParryTriMesh {
        self.shape
            .as_trimesh()
            .expect("the collision shape is built as a trimesh")
    }

    /// The first hit of a ray from `origin` along the unit `direction` within `max_distance`,
    /// surfaces seen from either side.
    pub fn cast_ray(
        &self,
        origin: [f64; 3],
        direction: [f64; 3],
        max_distance: f64,
    ) -> Option<RayHit> {
        let ray = Ray::new(to_vec3(origin), to_vec3(direction));
        let mesh = self.trimesh();
        let hit = mesh.cast_local_ray_and_get_normal(&ray, max_distance as f32, false)?;
        let t = hit.subshape as usize;
        let tri = mesh.triangle(t as u32);
        let normal = tri.normal().map(from_vec3).unwrap_or([0.0, 0.0, 0.0]);
        Some(RayHit {
            distance: hit.time_of_impact as f64,
            normal,
            triangle: self.source[t] as usize,
        })
    }

    /// Whether a vertical capsule with its bottom at `feet` touches or crosses the mesh.
    pub fn capsule_intersects(&self, feet: [f64; 3], radius: f64, height: f64) -> bool {
        let half = (height / 2.0 - radius).max(0.0);
        let capsule = Capsule::new_z(half as f32, radius as f32);
        let pose = Pose::from_translation(to_vec3([feet[0], feet[1], feet[2] + height / 2.0]));
        rapier3d::parry::query::intersection_test(&pose, &capsule, &Pose::IDENTITY, self.trimesh())
            .map(|h| h.intersecting)
            .unwrap_or(true)
    }
}

/// The result of one forward move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveOutcome {
    /// The agent's feet after the move.
    pub position: [f64; 3],
    /// Whether the move counts as a collision (see the module notes).
    pub collided: bool,
    /// Contacts with non-ground surfaces (walls, risers, furniture) during the move.
    pub wall_contacts: usize,
    /// Whether the move was undone because the capsule would have ended inside geometry or
    /// with no walkable surface within a step below it.
    pub undone: bool,
    /// Whether the move took the open-floor fast path
    /// ([`super::ContinuousScene::forward`]) instead of the controller.
    pub fast_path: bool,
}

/// Moves an agent's capsule with a character controller tuned for the agent.
#[derive(Debug, Clone)]
pub struct Mover {
    config: AgentConfig,
    controller: KinematicCharacterController,
    capsule: Capsule,
}

impl Mover {
    /// A mover for an agent (checked with [`AgentConfig::validate`]).
    pub fn new(config: &AgentConfig) -> Result<Self> {
        config.validate()?;
        let controller = KinematicCharacterController {
            up: Vector::Z,
            offset: CharacterLength::Absolute(OFFSET as f32),
            // Always on: without it the controller stops at the floor it stands on; an agent
            // without sliding is handled after the move (see `forward_with`).
            slide: true,
            autostep: Some(CharacterAutostep {
                max_height: CharacterLength::Absolute(config.max_climb as f32),
                min_width: CharacterLength::Absolute(config.radius as f32),
                include_dynamic_bodies: false,
            }),
            max_slope_climb_angle: config.max_slope as f32,
            min_slope_slide_angle: config.max_slope as f32,
            snap_to_ground: Some(CharacterLength::Absolute((config.max_climb + 0.05) as f32)),
            ..KinematicCharacterController::default()
        };
        Ok(Self {
            config: config.clone(),
            controller,
            capsule: capsule_of(config),
        })
    }

    /// The agent this mover moves.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    fn centre(&self, feet: [f64; 3]) -> Pose {
        Pose::from_translation(to_vec3([
            feet[0],
            feet[1],
            feet[2] + self.config.height / 2.0,
        ]))
    }

    /// Whether the agent standing with its feet at `feet` overlaps geometry.
    pub fn intersects(&self, world: &CollisionWorld, feet: [f64; 3]) -> bool {
        world.capsule_intersects(feet, self.config.radius, self.config.height)
    }

    /// The agent dropped from `feet` straight down onto the first surface within `max_drop`
    /// (kept `offset` above it), or `None` when there is none or the capsule overlaps geometry
    /// where it is.
    pub fn settle(
        &self,
        world: &CollisionWorld,
        feet: [f64; 3],
        max_drop: f64,
    ) -> Option<[f64; 3]> {
        if !finite3(feet) || self.intersects(world, feet) {
            return None;
        }
        let q = world.query();
        let hit = q.cast_shape(
            &self.centre(feet),
            -Vector::Z,
            &self.capsule,
            ShapeCastOptions {
                target_distance: OFFSET as f32,
                stop_at_penetration: false,
                max_time_of_impact: max_drop as f32,
                compute_impact_geometry_on_penetration: true,
            },
        )?;
        let drop = hit.1.time_of_impact as f64;
        Some([feet[0], feet[1], feet[2] - drop])
    }

    /// One MOVE_FORWARD from `feet` facing `heading`.
    pub fn forward(&self, world: &CollisionWorld, feet: [f64; 3], heading: f64) -> MoveOutcome {
        let q = world.query();
        self.forward_with(&self.controller, &q, world, feet, heading)
    }

    fn forward_with(
        &self,
        controller: &KinematicCharacterController,
        q: &QueryPipeline<'_>,
        world: &CollisionWorld,
        feet: [f64; 3],
        heading: f64,
    ) -> MoveOutcome {
        let step = self.config.forward_step;
        let [dx, dy] = heading_direction(heading);
        let along_of = |t: Vector| t.x as f64 * dx + t.y as f64 * dy;
        let mut sweep = self.sweep(controller, q, feet, to_vec3([dx * step, dy * step, 0.0]));
        if along_of(sweep.translation) < COLLISION_FRACTION * step && sweep.wall_contacts > 0 {
            // A capsule that starts exactly `offset` from a riser may fail to step up it (the
            // controller's upward test touches at once): retry from a little further back.
            let back = 2.0 * OFFSET;
            let from = [feet[0] - dx * back, feet[1] - dy * back, feet[2]];
            if !self.intersects_shrunk(world, from) {
                let mut retry = self.sweep(
                    controller,
                    q,
                    from,
                    to_vec3([dx * (step + back), dy * (step + back), 0.0]),
                );
                retry.translation += to_vec3([-dx * back, -dy * back, 0.0]);
                retry.first_wall = retry
                    .first_wall
                    .map(|w| w + to_vec3([-dx * back, -dy * back, 0.0]));
                retry.wall_contacts += sweep.wall_contacts;
                if along_of(retry.translation) > along_of(sweep.translation) {
                    sweep = retry;
                }
            }
        }
        let wall_contacts = sweep.wall_contacts;
        let mut translation = sweep.translation;
        if !self.config.sliding {
            // No sliding: a move that did not go (nearly) straight ahead stops where it first
            // touched a wall. (The controller itself slides, so that floors and the risers it
            // steps over do not stop it.)
            let t = from_vec3(sweep.translation);
            let along = t[0] * dx + t[1] * dy;
            let lateral = (t[0] * dy - t[1] * dx).abs();
            if along < COLLISION_FRACTION * step || lateral > 0.1 * step {
                translation = sweep.first_wall.unwrap_or(Vector::ZERO);
            }
        }
        let t = from_vec3(translation);
        let mut next = [feet[0] + t[0], feet[1] + t[1], feet[2] + t[2]];
        let mut undone = false;
        // Support: within the snap range below the capsule there must be a walkable surface
        // (not just the edge of a ledge, which the controller counts as ground); the agent is
        // put down on it. Without one the move is undone: a ledge higher than a step stops
        // the agent as a wall does (VLN-CE's agents cannot leave the navmesh either).
        let support = q.cast_shape(
            &self.centre(next),
            -Vector::Z,
            &self.capsule,
            ShapeCastOptions {
                target_distance: OFFSET as f32,
                stop_at_penetration: false,
                max_time_of_impact: (self.config.max_climb + 0.05) as f32,
                compute_impact_geometry_on_penetration: true,
            },
        );
        let cos_slope = self.config.max_slope.cos() as f32;
        match support {
            Some((_, hit)) => {
                // Touching an edge: still supported when the floor under the capsule's axis
                // is within a step (the nosing of a stair), not past a ledge.
                let under_axis = || {
                    world
                        .cast_ray(
                            [next[0], next[1], next[2] + 0.02],
                            [0.0, 0.0, -1.0],
                            self.config.max_climb + 0.1,
                        )
                        .is_some_and(|h| h.normal[2] >= cos_slope as f64)
                };
                if hit.normal1.z >= cos_slope || under_axis() {
                    next[2] -= hit.time_of_impact as f64;
                    // Resting on level floor (the first surface under the axis, where the cast
                    // put the feet to within its error), the feet go exactly `offset` above
                    // it: the cast stops only within about 1.5 mm of that gap, a ray is exact.
                    // (The cast's contact normal is no test: near an edge it tilts a little.)
                    if let Some(z) = level_floor_below(world, next) {
                        if (z + OFFSET - next[2]).abs() <= LEVEL_SNAP {
                            next[2] = z + OFFSET;
                        }
                    }
                } else {
                    undone = true;
                }
            }
            None => undone = true,
        }
        if !undone && (!finite3(next) || self.intersects_shrunk(world, next)) {
            undone = true;
        }
        if undone {
            next = feet;
        }
        let along = (next[0] - feet[0]) * dx + (next[1] - feet[1]) * dy;
        MoveOutcome {
            position: next,
            collided: along < COLLISION_FRACTION * step,
            wall_contacts,
            undone,
            fast_path: false,
        }
    }

    /// One `move_shape` of the capsule with its feet at `feet`, lifted by [`SWEEP_LIFT`] (the
    /// translations returned are from `feet`).
    fn sweep(
        &self,
        controller: &KinematicCharacterController,
        q: &QueryPipeline<'_>,
        feet: [f64; 3],
        desired: Vector,
    ) -> Sweep {
        let cos_slope = self.config.max_slope.cos() as f32;
        let mut wall_contacts = 0;
        let mut first_wall: Option<Vector> = None;
        let lift = Vector::new(0.0, 0.0, SWEEP_LIFT as f32);
        let lifted = [feet[0], feet[1], feet[2] + SWEEP_LIFT];
        let movement =
            controller.move_shape(1.0, q, &self.capsule, &self.centre(lifted), desired, |c| {
                if c.hit.normal1.z < cos_slope {
                    wall_contacts += 1;
                    first_wall.get_or_insert(c.translation_applied + lift);
                }
            });
        Sweep {
            translation: movement.translation + lift,
            wall_contacts,
            first_wall,
        }
    }

    /// The safety net's test: the capsule, thinner by half the offset, against the mesh (the
    /// controller keeps the full offset, so a capsule resting on a floor does not count).
    fn intersects_shrunk(&self, world: &CollisionWorld, feet: [f64; 3]) -> bool {
        let shrink = OFFSET / 2.0;
        world.capsule_intersects(
            [feet[0], feet[1], feet[2] + shrink],
            self.config.radius - shrink,
            self.config.height - 2.0 * shrink,
        )
    }
}

/// How far (m) from the support cast's height the ray's level floor may be for the feet to be
/// put on it: more than the cast's error, less than any riser.
const LEVEL_SNAP: f64 = 3e-3;

/// The height of the floor straight below `feet` when it is level (a horizontal triangle just
/// under the capsule's axis), computed from the ray's own single-precision origin so that
/// the same floor always gives the same height.
pub(crate) fn level_floor_below(world: &CollisionWorld, feet: [f64; 3]) -> Option<f64> {
    let origin = [feet[0], feet[1], ((feet[2] + 0.02) as f32) as f64];
    let hit = world.cast_ray(origin, [0.0, 0.0, -1.0], 0.05)?;
    (hit.normal[2].abs() >= 1.0 - 1e-6).then(|| origin[2] - hit.distance)
}

/// What one `move_shape` did.
struct Sweep {
    translation: Vector,
    wall_contacts: usize,
    /// The translation applied when a wall was first touched.
    first_wall: Option<Vector>,
}

fn capsule_of(config: &AgentConfig) -> Capsule {
    Capsule::new_z(
        (config.height / 2.0 - config.radius) as f32,
        config.radius as f32,
    )
}

/// The benchmark's reference: one MOVE_FORWARD as a first implementation would do it, with
/// the controller's default settings (but z up and autostep on, which stairs need) and a fresh
/// physics world (collider inserted, broad phase built, query pipeline made) for the step.
pub fn naive_forward(
    mover: &Mover,
    world: &CollisionWorld,
    feet: [f64; 3],
    heading: f64,
) -> MoveOutcome {
    let mut fresh = PhysicsWorld::new();
    fresh.insert_collider(ColliderBuilder::new(world.shape.clone()).build(), None);
    fresh.step();
    let controller = KinematicCharacterController {
        up: Vector::Z,
        autostep: Some(CharacterAutostep::default()),
        ..KinematicCharacterController::default()
    };
    let q = fresh.query_pipeline();
    mover.forward_with(&controller, &q, world, feet, heading)
}
