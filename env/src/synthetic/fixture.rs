//! A small hand-made two-floor house for tests: a hallway, an open-plan kitchen and dining
//! room, a bedroom and the foot of the stairs downstairs; a hallway, a bathroom and a second
//! bedroom upstairs. Uses only the public API of `spatialnav_scenes`, so the integration tests
//! include this file too.

use spatialnav_scenes::{
    Category, Door, DoorKind, Floor, GroundTruth, NavGraph, Obb, Room, RoomType, Scene,
    SceneObject, TriMesh, Viewpoint,
};

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// The fixture house, scan id `fixtureHouse01`.
pub fn house() -> Scene {
    let floors = vec![
        Floor {
            index: 0,
            z_min: -0.5,
            z_max: 2.9,
            ceiling: 2.7,
        },
        Floor {
            index: 1,
            z_min: 2.9,
            z_max: 6.5,
            ceiling: 2.7,
        },
    ];
    let room =
        |id: usize, floor: usize, t: RoomType, poly: Vec<[f64; 2]>, open_to: Vec<usize>| Room {
            id,
            floor,
            room_type: t,
            polygon: poly,
            open_to,
        };
    let rooms = vec![
        room(0, 0, RoomType::Hallway, rect(0.0, 0.0, 2.0, 10.0), vec![]),
        room(1, 0, RoomType::Kitchen, rect(2.0, 0.0, 7.0, 5.0), vec![2]),
        room(
            2,
            0,
            RoomType::DiningRoom,
            rect(2.0, 5.0, 7.0, 10.0),
            vec![1],
        ),
        room(3, 0, RoomType::Bedroom, rect(-5.0, 0.0, 0.0, 5.0), vec![]),
        room(4, 0, RoomType::Stairs, rect(-3.0, 6.0, 0.0, 10.0), vec![]),
        room(5, 1, RoomType::Hallway, rect(-3.0, 6.0, 2.0, 10.0), vec![]),
        room(6, 1, RoomType::Bathroom, rect(-3.0, 2.0, 2.0, 6.0), vec![]),
        room(7, 1, RoomType::Bedroom, rect(2.0, 6.0, 7.0, 10.0), vec![]),
    ];
    let door = |kind: DoorKind, a: usize, b: usize, s: [[f64; 2]; 2], z: f64| Door {
        kind,
        rooms: [a, b],
        segment: s,
        z,
        height: 2.1,
    };
    let doors = vec![
        door(DoorKind::Door, 0, 1, [[2.0, 2.0], [2.0, 3.0]], 0.0),
        door(DoorKind::Opening, 0, 2, [[2.0, 6.0], [2.0, 7.5]], 0.0),
        door(DoorKind::Door, 0, 3, [[0.0, 2.0], [0.0, 3.0]], 0.0),
        door(DoorKind::Stairs, 0, 4, [[0.0, 7.5], [0.0, 8.5]], 0.0),
        door(DoorKind::Stairs, 4, 5, [[-3.0, 9.0], [-1.0, 9.0]], 3.0),
        door(DoorKind::Door, 5, 6, [[-0.5, 6.0], [0.5, 6.0]], 3.0),
        door(DoorKind::Door, 5, 7, [[2.0, 7.0], [2.0, 8.0]], 3.0),
    ];
    let mut next_id = 0u32;
    let mut object = |name: &str, cat: &str, room: usize, c: [f64; 3], r: [f64; 3]| {
        next_id += 1;
        SceneObject {
            id: next_id,
            category: Category::from_name(cat).expect("an mpcat40 name"),
            name: name.to_string(),
            room,
            obb: Obb::upright(c, 0.0, r),
        }
    };
    let objects = vec![
        // Kitchen.
        object(
            "refrigerator",
            "appliances",
            1,
            [6.5, 0.5, 0.9],
            [0.4, 0.4, 0.9],
        ),
        object("counter", "counter", 1, [4.2, 0.3, 0.45], [1.5, 0.3, 0.45]),
        object("sink", "sink", 1, [4.2, 0.35, 0.85], [0.35, 0.25, 0.08]),
        object(
            "stove",
            "appliances",
            1,
            [6.6, 3.0, 0.45],
            [0.35, 0.35, 0.45],
        ),
        // Dining room.
        object(
            "dining table",
            "table",
            2,
            [4.5, 8.0, 0.38],
            [1.0, 0.6, 0.38],
        ),
        object("chair", "chair", 2, [4.5, 7.0, 0.45], [0.25, 0.25, 0.45]),
        object(
            "painting",
            "picture",
            2,
            [6.97, 8.0, 1.6],
            [0.02, 0.5, 0.35],
        ),
        // Hallway downstairs.
        object("plant", "plant", 0, [0.3, 9.6, 0.5], [0.25, 0.25, 0.5]),
        object(
            "coat rack",
            "furniture",
            0,
            [1.7, 0.4, 0.9],
            [0.2, 0.2, 0.9],
        ),
        object("door", "door", 0, [2.0, 2.5, 1.05], [0.05, 0.5, 1.05]),
        // Bedroom downstairs.
        object("bed", "bed", 3, [-3.2, 2.6, 0.3], [1.0, 0.8, 0.3]),
        object(
            "nightstand",
            "chest_of_drawers",
            3,
            [-4.6, 4.2, 0.3],
            [0.25, 0.25, 0.3],
        ),
        object("lamp", "lighting", 3, [-4.6, 4.2, 0.75], [0.1, 0.1, 0.15]),
        object("wardrobe", "cabinet", 3, [-0.6, 0.4, 1.0], [0.4, 0.3, 1.0]),
        // Upstairs hallway.
        object("plant", "plant", 5, [1.6, 9.6, 3.5], [0.25, 0.25, 0.5]),
        object(
            "bookshelf",
            "shelving",
            5,
            [-2.6, 7.0, 3.9],
            [0.3, 0.5, 0.9],
        ),
        // Bathroom.
        object("sink", "sink", 6, [-2.7, 4.0, 3.85], [0.25, 0.3, 0.08]),
        object("mirror", "mirror", 6, [-2.98, 4.0, 4.6], [0.02, 0.4, 0.4]),
        object("toilet", "toilet", 6, [-2.6, 2.6, 3.4], [0.3, 0.25, 0.4]),
        object("bathtub", "bathtub", 6, [0.6, 2.6, 3.3], [1.2, 0.45, 0.3]),
        object("towel", "towel", 6, [1.9, 4.5, 4.2], [0.05, 0.3, 0.4]),
        // Bedroom upstairs.
        object("bed", "bed", 7, [5.5, 8.8, 3.3], [1.0, 0.9, 0.3]),
        object("desk", "table", 7, [3.0, 9.5, 3.38], [0.6, 0.35, 0.38]),
        object("tv", "tv_monitor", 7, [6.9, 6.8, 4.3], [0.05, 0.6, 0.35]),
    ];
    let vp = |k: usize, x: f64, y: f64, floor: usize| Viewpoint {
        id: format!("{:032x}", 0x5eed_0000_u64 + k as u64 * 7919),
        position: [x, y, floor as f64 * 3.0 + 1.5],
        height: Some(1.5),
    };
    // (x, y, floor, room)
    let places: [(f64, f64, usize, usize); 27] = [
        (1.0, 1.0, 0, 0),  // 0 hallway
        (1.0, 3.5, 0, 0),  // 1
        (1.0, 6.0, 0, 0),  // 2
        (1.0, 8.5, 0, 0),  // 3
        (3.5, 2.5, 0, 1),  // 4 kitchen
        (5.5, 1.5, 0, 1),  // 5
        (5.5, 3.8, 0, 1),  // 6
        (3.5, 7.0, 0, 2),  // 7 dining room
        (5.5, 6.5, 0, 2),  // 8
        (5.5, 9.0, 0, 2),  // 9
        (-1.5, 2.5, 0, 3), // 10 bedroom
        (-3.5, 1.2, 0, 3), // 11
        (-3.5, 4.2, 0, 3), // 12
        (-1.0, 7.0, 0, 4), // 13 stairs foot
        (-2.0, 9.5, 1, 5), // 14 upstairs hallway
        (0.0, 8.0, 1, 5),  // 15
        (1.2, 6.8, 1, 5),  // 16
        (0.0, 5.0, 1, 6),  // 17 bathroom
        (-1.5, 3.2, 1, 6), // 18
        (3.5, 7.5, 1, 7),  // 19 upstairs bedroom
        (5.5, 7.0, 1, 7),  // 20
        (5.0, 9.4, 1, 7),  // 21
        (3.2, 4.5, 0, 1),  // 22 kitchen, near the dining room
        (6.5, 5.2, 0, 2),  // 23 dining room, by the kitchen
        (-4.2, 2.6, 0, 3), // 24 bedroom, far side
        (-0.5, 4.0, 1, 6), // 25 bathroom middle
        (6.2, 8.2, 1, 7),  // 26 upstairs bedroom, far corner
    ];
    let viewpoints = places
        .iter()
        .enumerate()
        .map(|(k, &(x, y, f, _))| vp(k, x, y, f))
        .collect();
    let edges = [
        (0, 1),
        (1, 2),
        (2, 3),
        (1, 4),
        (1, 10),
        (2, 7),
        (3, 13),
        (4, 5),
        (4, 6),
        (5, 6),
        (4, 22),
        (6, 22),
        (22, 7),
        (6, 23),
        (23, 8),
        (7, 8),
        (7, 9),
        (8, 9),
        (10, 11),
        (10, 12),
        (11, 12),
        (11, 24),
        (12, 24),
        (13, 14),
        (14, 15),
        (15, 16),
        (15, 17),
        (17, 18),
        (17, 25),
        (18, 25),
        (16, 19),
        (19, 20),
        (19, 21),
        (20, 21),
        (20, 26),
        (21, 26),
    ];
    let graph = NavGraph::new("fixtureHouse01", viewpoints, &edges);
    Scene {
        ground_truth: GroundTruth {
            schema: spatialnav_scenes::scene::GROUND_TRUTH_SCHEMA.to_string(),
            scene: "fixtureHouse01".to_string(),
            floors,
            rooms,
            doors,
            objects,
        },
        mesh: TriMesh::new(),
        graph,
        viewpoint_rooms: places.iter().map(|p| p.3).collect(),
    }
}

/// Sightings for the fixture: every object of the viewpoint's room or of an open-plan
/// neighbour within 6 m of the camera gets 10 ray hits.
pub fn visible(scene: &Scene) -> Vec<Vec<(u32, usize)>> {
    let gt = &scene.ground_truth;
    (0..scene.graph.len())
        .map(|v| {
            let room = scene.viewpoint_rooms[v];
            let p = scene.graph.viewpoint(v).position;
            gt.objects
                .iter()
                .filter(|o| o.room == room || gt.rooms[room].open_to.contains(&o.room))
                .filter(|o| {
                    let c = o.obb.center;
                    ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2)).sqrt()
                        <= 6.0
                })
                .map(|o| (o.id, 10))
                .collect()
        })
        .collect()
}
