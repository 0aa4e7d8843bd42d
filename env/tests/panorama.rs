//! The panorama cache: views turned from a viewpoint's cached ring match views rendered at
//! that heading directly.

use spatialnav_env::observe::compass::{view_options, VIEW_COUNT};
use spatialnav_env::observe::panorama::{ring_bytes, turn_ring, PanoramaCache};
use spatialnav_env::render::raster::Rasteriser;
use spatialnav_scenes::house::{generate, HouseConfig};

#[test]
fn turned_views_match_direct_renders() {
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let raster = Rasteriser::new(&scene.mesh).unwrap();
    let cache = PanoramaCache::new(128, 64 << 20);
    for (vp, heading) in [(0usize, 0.0f64), (1, 0.3), (2, -2.0), (3, 1.234), (4, 3.1)] {
        let p = scene.graph.viewpoints()[vp].position;
        let ring = cache.ring(scene.id(), Some(vp), p, &raster).unwrap();
        let turned = turn_ring(&ring, heading).unwrap();
        let direct = raster
            .render_views(p, heading, 0.0, VIEW_COUNT, 128, &view_options())
            .unwrap();
        let (mut same, mut total, mut depth_err) = (0usize, 0usize, Vec::new());
        for (a, b) in turned.iter().zip(&direct) {
            let (sa, sb) = (a.semantic.as_ref().unwrap(), b.semantic.as_ref().unwrap());
            same += sa.iter().zip(sb).filter(|(x, y)| x == y).count();
            total += sa.len();
            for (da, db) in a
                .depth
                .as_ref()
                .unwrap()
                .iter()
                .zip(b.depth.as_ref().unwrap())
            {
                if da.is_finite() && db.is_finite() {
                    depth_err.push(((da - db) / db).abs());
                }
            }
        }
        depth_err.sort_by(f32::total_cmp);
        let median = depth_err[depth_err.len() / 2];
        // Nearest-pixel resampling differs from a direct render only along edges.
        assert!(
            same as f64 / total as f64 > 0.95,
            "viewpoint {vp}: {same}/{total} labels agree"
        );
        assert!(
            median < 0.01,
            "viewpoint {vp}: median relative depth error {median}"
        );
    }
    assert_eq!(cache.renders(), 5);
    // At heading 0 the columns within 22.5° of each view's axis come from that view itself,
    // pixel for pixel (the rest from its neighbours).
    let p = scene.graph.viewpoints()[0].position;
    let ring = cache.ring(scene.id(), Some(0), p, &raster).unwrap();
    assert_eq!(cache.renders(), 5, "a cached ring is not rendered again");
    let turned = turn_ring(&ring, 0.0).unwrap();
    let (w, band) = (
        128usize,
        (64.0 * (std::f64::consts::PI / 8.0).tan()) as usize,
    );
    for (a, b) in turned.iter().zip(ring.iter()) {
        for y in 0..128 {
            for x in 64 - band + 1..64 + band - 1 {
                assert_eq!(a.rgb[(y * w + x) * 3], b.rgb[(y * w + x) * 3]);
            }
        }
    }
}

#[test]
fn the_cache_keeps_to_its_budget_and_rejects_bad_input() {
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let raster = Rasteriser::new(&scene.mesh).unwrap();
    let cache = PanoramaCache::new(32, 2 * ring_bytes(32));
    for vp in 0..4 {
        let p = scene.graph.viewpoints()[vp].position;
        cache.ring(scene.id(), Some(vp), p, &raster).unwrap();
    }
    assert_eq!(cache.renders(), 4);
    // Viewpoint 0 was evicted (oldest first), viewpoint 3 was not.
    let p = |vp: usize| scene.graph.viewpoints()[vp].position;
    cache.ring(scene.id(), Some(3), p(3), &raster).unwrap();
    assert_eq!(cache.renders(), 4);
    cache.ring(scene.id(), Some(0), p(0), &raster).unwrap();
    assert_eq!(cache.renders(), 5);
    let ring = cache.ring(scene.id(), Some(0), p(0), &raster).unwrap();
    assert!(turn_ring(&ring[..7], 0.0).is_err());
    assert!(turn_ring(&ring, f64::NAN).is_err());
}

#[test]
fn rings_of_every_source_share_one_budget() {
    use std::sync::Arc;
    let scene = generate(3, &HouseConfig::default()).unwrap();
    let raster = Rasteriser::new(&scene.mesh).unwrap();
    let side = 32;
    let cache = PanoramaCache::new(side, 2 * ring_bytes(side));
    let p = |vp: usize| scene.graph.viewpoints()[vp].position;
    let mesh_ring = cache.ring("mesh-scan", Some(0), p(0), &raster).unwrap();
    // A colour-only ring (as skyboxes give) of a quarter the size, made once per viewpoint.
    let colour = ring_bytes(side) / 4;
    let make = || Ok(Arc::new(mesh_ring.to_vec()));
    for vp in 0..4 {
        cache.cached("skybox-scan", vp, colour, make).unwrap();
        cache
            .cached("skybox-scan", vp, colour, || panic!("cached"))
            .unwrap();
    }
    // One mesh ring and four quarter rings fill the two-ring budget exactly: all kept.
    assert_eq!(cache.renders(), 5);
    cache.ring("mesh-scan", Some(0), p(0), &raster).unwrap();
    assert_eq!(cache.renders(), 5);
    // One more quarter ring goes over: the oldest, the mesh ring, is evicted for it.
    cache.cached("skybox-scan", 4, colour, make).unwrap();
    cache.ring("mesh-scan", Some(0), p(0), &raster).unwrap();
    assert_eq!(cache.renders(), 7);
}
