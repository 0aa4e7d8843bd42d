//! The report's plans (`episode_map`): one picture per floor, viewpoints and points landing on
//! their floor's picture where it draws them, the navigable grid over a continuous plan, and
//! real scans' scene-graph plans.

use spatialnav_env::continuous::navgrid::{NavGrid, NavGridConfig};
use spatialnav_env::continuous::AgentConfig;
use spatialnav_env::episode_map::{PlanKind, ScanPlans};
use spatialnav_env::observe::observer::SceneSource;
use spatialnav_env::{DiscreteConfig, DiscreteWorld, Task};
use spatialnav_scenes::{data_dir_for_test, house};

/// The RGBA pixels of a PNG and its width.
fn decode(png: &[u8]) -> (Vec<u8>, u32, u32) {
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    buf.truncate(info.buffer_size());
    (buf, info.width, info.height)
}

fn pixel(image: &(Vec<u8>, u32, u32), x: f32, y: f32) -> [u8; 4] {
    let (buf, w, _) = image;
    let i = ((y as usize) * (*w as usize) + x as usize) * 4;
    [buf[i], buf[i + 1], buf[i + 2], buf[i + 3]]
}

#[test]
fn a_house_has_a_plan_per_floor_and_each_viewpoint_is_drawn_where_it_lands() {
    let scene = house::generate(1, &house::HouseConfig::default()).unwrap();
    let plans = ScanPlans::of_graph(&SceneSource::Builtin, "house00001").unwrap();
    let floors = &scene.ground_truth.floors;
    assert!(floors.len() >= 2, "house 1 has two storeys");
    assert_eq!(plans.plans.len(), floors.len());
    let images: Vec<_> = plans.plans.iter().map(|p| decode(&p.png)).collect();
    for (p, im) in plans.plans.iter().zip(&images) {
        assert_eq!(p.kind, PlanKind::HousePlan);
        assert_eq!((im.1, im.2), p.frame.size());
        assert!(p.title.contains("house00001") && p.title.contains(&format!("floor {}", p.floor)));
    }
    for i in 0..scene.graph.len() {
        let v = scene.graph.viewpoint(i);
        let at = plans.viewpoint(&v.id).unwrap();
        assert_eq!(
            Some(at.floor),
            scene.ground_truth.floor_at(v.position[2]),
            "{}",
            v.id
        );
        // The plan draws a viewpoint as a dot with a white rim: its centre is not white.
        let c = pixel(&images[at.floor], at.x, at.y);
        assert_ne!(
            &c[..3],
            &[255, 255, 255],
            "viewpoint {} at {:?}",
            v.id,
            (at.x, at.y)
        );
        // A point is placed by its height as the viewpoint is by its floor.
        assert_eq!(plans.point(v.position), Some(at));
    }
    let e = plans.viewpoint("nowhere").unwrap_err().to_string();
    assert!(e.contains("house00001") && e.contains("nowhere"), "{e}");
}

#[test]
fn an_episode_on_the_graph_is_its_walk_and_its_reference_with_the_goal_radius() {
    let world = spatialnav_env::synthetic::house_dataset::builtin_world(
        Task::R2r,
        DiscreteConfig::default(),
    )
    .unwrap();
    let episode = &world.episodes()[0];
    let plans = ScanPlans::of_graph(&SceneSource::Builtin, &episode.scan).unwrap();
    let walked = vec![episode.path[0].clone()];
    let paths = plans.graph_paths(&walked, &episode.path, 3.0).unwrap();
    assert_eq!(paths.reference.len(), episode.path.len());
    assert_eq!(paths.walked[0], paths.reference[0]);
    assert_eq!(paths.goal, paths.reference.last().copied());
    let ppm = plans
        .plan(paths.goal.unwrap().floor)
        .unwrap()
        .frame
        .pixels_per_metre();
    assert!((paths.goal_radius_px - 3.0 * ppm).abs() < 1e-9);
    let bad = plans.graph_paths(&["elsewhere".to_string()], &episode.path, 3.0);
    assert!(bad.unwrap_err().to_string().contains("elsewhere"));
}

#[test]
fn a_continuous_plan_draws_the_navigable_places_in_green_over_the_house() {
    let scene = house::generate(1, &house::HouseConfig::default()).unwrap();
    let grid = NavGrid::build(
        &scene.mesh,
        &NavGridConfig::for_agent(&AgentConfig::r2r_ce()),
    )
    .unwrap();
    let plans = ScanPlans::of_continuous(&SceneSource::Builtin, "house00001", &grid).unwrap();
    let bare = ScanPlans::of_graph(&SceneSource::Builtin, "house00001").unwrap();
    assert_eq!(plans.plans.len(), scene.ground_truth.floors.len());
    let (mut greener, mut nodes) = (0, 0);
    for p in &plans.plans {
        assert_eq!(p.kind, PlanKind::NavigableGrid);
        // The same frame as the house plan: the grid is drawn over it, not beside it.
        assert_eq!(p.frame.size(), bare.plan(p.floor).unwrap().frame.size());
    }
    let images: Vec<_> = plans.plans.iter().map(|p| decode(&p.png)).collect();
    let unders: Vec<_> = bare.plans.iter().map(|p| decode(&p.png)).collect();
    for n in (0..grid.len() as u32).step_by(7) {
        let Some(at) = plans.point(grid.position(n)) else {
            continue;
        };
        let (c, u) = (
            pixel(&images[at.floor], at.x, at.y),
            pixel(&unders[at.floor], at.x, at.y),
        );
        nodes += 1;
        // Green tint: green gains on red against the plan without the grid.
        if (c[1] as i32 - c[0] as i32) > (u[1] as i32 - u[0] as i32) {
            greener += 1;
        }
    }
    assert!(nodes > 100, "{nodes}");
    assert!(
        greener * 10 >= nodes * 9,
        "{greener} of {nodes} places tinted"
    );
    let paths = plans.continuous_paths(
        &[grid.position(0)],
        &[grid.position(0)],
        grid.position(0),
        3.0,
    );
    assert_eq!(paths.walked, paths.reference);
    assert_eq!(paths.goal, Some(paths.walked[0]));
}

#[test]
fn a_real_scan_is_drawn_as_its_scene_graph_under_its_navigation_graph() {
    let Some(dir) = data_dir_for_test("R2R val_unseen scan plans", &[]) else {
        return;
    };
    let world =
        DiscreteWorld::open(&dir, Task::R2r, "val_unseen", DiscreteConfig::default()).unwrap();
    let episode = &world.episodes()[0];
    let plans = ScanPlans::of_graph(&SceneSource::Dataset(dir.clone()), &episode.scan).unwrap();
    assert!(!plans.plans.is_empty());
    let images: Vec<_> = plans.plans.iter().map(|p| decode(&p.png)).collect();
    let paths = plans
        .graph_paths(&episode.path, &episode.path, 3.0)
        .unwrap();
    for at in &paths.walked {
        let p = plans.plan(at.floor).unwrap();
        assert_eq!(p.kind, PlanKind::SceneGraph);
        let (w, h) = p.frame.size();
        assert!(at.x >= 0.0 && at.y >= 0.0 && at.x < w as f32 && at.y < h as f32);
        // The viewpoint's dot is drawn dark.
        let c = pixel(
            &images[plans
                .plans
                .iter()
                .position(|q| q.floor == at.floor)
                .unwrap()],
            at.x,
            at.y,
        );
        assert!(c[0] < 120 && c[1] < 120 && c[2] < 120, "{c:?}");
    }
}
