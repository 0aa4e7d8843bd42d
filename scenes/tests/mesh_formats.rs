//! The PLY and glTF modules on real files (habitat's test assets in the data directory) and
//! across each other; plus a timed 1M-point cloud (`--ignored`, meant for `--release`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use spatialnav_scenes::gltf::{glb_bytes, mesh_from_glb_bytes, read_glb};
use spatialnav_scenes::ply::{
    mesh_from_bytes, mesh_to_bytes, point_cloud_from_bytes, point_cloud_to_bytes, read_mesh,
    PlyEncoding,
};
use spatialnav_scenes::{data_dir_for_test, Category, PointCloud, TriMesh};

/// A habitat test asset, or `None` (with a note) when the data directory lacks it.
fn habitat_file(name: &str) -> Option<PathBuf> {
    let relative = format!("habitat/{name}");
    data_dir_for_test(&relative, &[&relative]).map(|dir| dir.join(relative))
}

/// The count of `element NAME N` in a PLY header, read independently of the reader.
fn header_count(path: &Path, element: &str) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes
        .windows(10)
        .position(|w| w == b"end_header")
        .expect("a PLY header");
    let header = String::from_utf8_lossy(&bytes[..end]).into_owned();
    header
        .lines()
        .find_map(|line| {
            let w: Vec<&str> = line.split_whitespace().collect();
            (w.len() == 3 && w[0] == "element" && w[1] == element).then(|| w[2].parse().unwrap())
        })
        .unwrap_or(0)
}

fn extents(mesh: &TriMesh) -> ([f32; 3], [f32; 3], [f32; 3]) {
    let (lo, hi) = mesh.bounds().expect("a non-empty mesh");
    (lo, hi, std::array::from_fn(|d| hi[d] - lo[d]))
}

#[test]
fn ply_habitat_receptacle_reads_as_a_mesh() {
    let Some(path) = habitat_file("receptacle_mesh_simple_room_table.ply") else {
        return;
    };
    let mesh = read_mesh(&path).unwrap();
    mesh.validate().unwrap();
    assert_eq!(mesh.positions.len(), header_count(&path, "vertex"));
    // Blender wrote triangles, so faces and triangles agree one to one.
    assert_eq!(mesh.len(), header_count(&path, "face"));
    let (lo, hi, size) = extents(&mesh);
    eprintln!(
        "{}: {} vertices, {} triangles, bounds {lo:?} .. {hi:?}",
        path.display(),
        mesh.positions.len(),
        mesh.len()
    );
    // A table top: flat along habitat's up axis (y, as PLY keeps coordinates as they are),
    // a metre or two across, about a metre above the floor.
    assert!(size[1] < 1e-3, "flat: {size:?}");
    assert!(
        size[0] > 0.5 && size[0] < 3.0 && size[2] > 0.5 && size[2] < 3.0,
        "{size:?}"
    );
    assert!(lo[1] > 0.5 && lo[1] < 1.5, "height {}", lo[1]);
    assert!(mesh.categories.iter().all(|c| *c == Category::UNLABELED));
    assert!(mesh.colours.iter().all(|c| *c == [128, 128, 128]));
    // And it survives our own writer in both encodings.
    for encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
        let bytes = mesh_to_bytes(&mesh, encoding).unwrap();
        assert_eq!(mesh_from_bytes(&bytes, &path).unwrap(), mesh);
    }
}

#[test]
fn gltf_habitat_scenes_read_with_plausible_bounds() {
    // The largest extent each scene may plausibly have, in metres.
    for (name, largest) in [
        ("simple_room.glb", 20.0),
        ("stage_floor1.glb", 30.0),
        ("plane.glb", 300.0),
    ] {
        let Some(path) = habitat_file(name) else {
            continue;
        };
        let mesh = read_glb(&path).unwrap();
        mesh.validate().unwrap();
        assert!(!mesh.is_empty(), "{name}");
        let (lo, hi, size) = extents(&mesh);
        eprintln!(
            "{name}: {} vertices, {} triangles, world bounds {lo:?} .. {hi:?}",
            mesh.positions.len(),
            mesh.len()
        );
        assert!(size.iter().all(|s| *s <= largest), "{name}: {size:?}");
        assert!(
            size.iter().filter(|s| **s > 0.1).count() >= 2,
            "{name}: {size:?}"
        );
        // Through our writer and back: the same triangles and labels.
        let back = mesh_from_glb_bytes(&glb_bytes(&mesh).unwrap(), &path).unwrap();
        assert_eq!(back.len(), mesh.len());
        assert_eq!(back.colours, mesh.colours);
        for i in 0..mesh.len() {
            let (a, b) = (mesh.triangle(i), back.triangle(i));
            for (p, q) in a.iter().zip(&b) {
                assert!((0..3).all(|d| (p[d] - q[d]).abs() <= 1e-5), "{name} {i}");
            }
        }
    }
}

#[test]
fn gltf_habitat_floor_is_converted_to_z_up() {
    let Some(path) = habitat_file("stage_floor1.glb") else {
        return;
    };
    let mesh = read_glb(&path).unwrap();
    let (lo, hi, _) = extents(&mesh);
    // The file's POSITION accessor spans y (up) from −0.793 to 1.078 and x, z within ±10,
    // with no node transform: in the world frame that height range is z.
    assert!(
        (lo[2] + 0.7931).abs() < 1e-3 && (hi[2] - 1.0780).abs() < 1e-3,
        "{lo:?} {hi:?}"
    );
    for d in 0..2 {
        assert!(
            lo[d] > -10.0 && lo[d] < -9.9 && hi[d] > 9.9 && hi[d] < 10.0,
            "{lo:?} {hi:?}"
        );
    }
    // Its material's base colour, (0.425, 0.8, 0.531) × 255.
    assert_eq!(mesh.colours[0], [108, 204, 135]);
    // The floor mostly faces up.
    let up = (0..mesh.len()).filter(|&i| mesh.normal(i)[2] > 0.5).count();
    assert!(up * 10 > mesh.len() * 9, "{up} of {} face up", mesh.len());
}

#[test]
fn habitat_stages_are_placed_by_their_stage_configs() {
    use spatialnav_scenes::sources::habitat_stage::read_stage;
    let (Some(room), Some(floor)) = (
        habitat_file("simple_room.glb"),
        habitat_file("stage_floor1.glb"),
    ) else {
        return;
    };
    // simple_room is authored z up: its floor is flat in our z, the room about 3 m high.
    let mesh = read_stage(&room).unwrap();
    let (lo, hi, size) = extents(&mesh);
    eprintln!("simple_room as a stage: {lo:?} .. {hi:?}");
    let up = (0..mesh.len()).filter(|&i| mesh.normal(i)[2] > 0.9).count();
    assert!(up > 0 && size[2] < size[0] && size[2] < size[1], "{size:?}");
    // The same mesh through its config file.
    let config = spatialnav_scenes::sources::habitat_stage::stage_config_of(&room);
    assert_eq!(read_stage(&config).unwrap(), mesh);
    // stage_floor1 is y up with scale 2: twice read_glb's extents.
    let (plain, staged) = (
        extents(&read_glb(&floor).unwrap()),
        extents(&read_stage(&floor).unwrap()),
    );
    for d in 0..3 {
        assert!(
            (staged.2[d] - 2.0 * plain.2[d]).abs() < 1e-3,
            "{:?} {:?}",
            staged.2,
            plain.2
        );
    }
    // A config that names an axis we do not support, or a bad scale, fails naming the field.
    let dir = std::env::temp_dir().join(format!("spatialnav-stage-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(&floor, dir.join("s.glb")).unwrap();
    for (body, field) in [
        (r#"{"render_asset": "s.glb", "up": [1, 0, 0]}"#, "up"),
        (r#"{"render_asset": "s.glb", "scale": [1, -1, 1]}"#, "scale"),
        (r#"{"render_asset": "s.glb", "scale": "big"}"#, "scale"),
        (r#"{"up": [0, 1, 0]}"#, "render_asset"),
    ] {
        let config = dir.join("s.stage_config.json");
        std::fs::write(&config, body).unwrap();
        let err = read_stage(&config).unwrap_err().to_string();
        assert!(
            err.contains(field) && err.contains("s.stage_config.json"),
            "{err}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn meshes_cross_between_ply_and_glb() {
    let mut mesh = TriMesh::new();
    let surface = spatialnav_scenes::Surface {
        category: Category::WALL,
        instance: 3,
        colour: [9, 8, 7],
    };
    mesh.push_box(
        &spatialnav_scenes::Obb::from_corners([0.0, 0.0, 0.0], [4.0, 0.2, 2.5]),
        surface,
    );
    let ply = mesh_to_bytes(&mesh, PlyEncoding::BinaryLittleEndian).unwrap();
    let from_ply = mesh_from_bytes(&ply, Path::new("wall.ply")).unwrap();
    let glb = glb_bytes(&from_ply).unwrap();
    let from_glb = mesh_from_glb_bytes(&glb, Path::new("wall.glb")).unwrap();
    assert_eq!(from_glb.categories, mesh.categories);
    assert_eq!(from_glb.instances, mesh.instances);
    assert_eq!(from_glb.colours, mesh.colours);
    assert_eq!(from_glb.bounds(), mesh.bounds());
}

/// Write and read a 1M-point cloud in both encodings and print the times. Run with
/// `cargo test --release -p spatialnav-scenes --test mesh_formats -- --ignored --nocapture`.
#[test]
#[ignore = "timing; run in release"]
fn ply_a_million_points_time() {
    let n = 1_000_000;
    let mut cloud = PointCloud::with_capacity(n);
    for i in 0..n {
        let f = i as f32;
        cloud.push(
            [f * 1e-3, (f * 0.7).sin() * 5.0, (i % 300) as f32 * 0.01],
            [(i % 256) as u8, (i / 256 % 256) as u8, 7],
            Category::from_index((i % 42) as u8).unwrap(),
            i as u32,
        );
    }
    for encoding in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
        let start = Instant::now();
        let bytes = point_cloud_to_bytes(&cloud, encoding).unwrap();
        let write = start.elapsed();
        let start = Instant::now();
        let back = point_cloud_from_bytes(&bytes, Path::new("million.ply")).unwrap();
        let read = start.elapsed();
        assert_eq!(back, cloud);
        eprintln!(
            "{encoding:?}: {n} points, {:.1} MB, encode {:.1} ms, parse {:.1} ms",
            bytes.len() as f64 / 1e6,
            write.as_secs_f64() * 1e3,
            read.as_secs_f64() * 1e3
        );
    }
    // And the file round trip, including the disk.
    let path = std::env::temp_dir().join(format!("spatialnav-million-{}.ply", std::process::id()));
    let start = Instant::now();
    spatialnav_scenes::ply::write_point_cloud(&path, &cloud, PlyEncoding::BinaryLittleEndian)
        .unwrap();
    let write = start.elapsed();
    let start = Instant::now();
    let back = spatialnav_scenes::ply::read_point_cloud(&path).unwrap();
    let read = start.elapsed();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(back.len(), n);
    eprintln!(
        "binary file: write {:.1} ms, read {:.1} ms",
        write.as_secs_f64() * 1e3,
        read.as_secs_f64() * 1e3
    );
}

/// Random corruption (seeded, so failures reproduce) of valid files of both formats gives
/// errors, never a panic. `SPATIALNAV_FUZZ_ROUNDS` raises the number of rounds.
#[test]
fn random_corruption_never_panics() {
    let rounds: usize = std::env::var("SPATIALNAV_FUZZ_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(300);
    let mut mesh = TriMesh::new();
    let surface = spatialnav_scenes::Surface {
        category: Category::FLOOR,
        instance: 1,
        colour: [1, 2, 3],
    };
    mesh.push_box(
        &spatialnav_scenes::Obb::from_corners([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
        surface,
    );
    let mut cloud = PointCloud::new();
    for p in &mesh.positions {
        cloud.push(*p, [4, 5, 6], Category::WALL, 2);
    }
    let ply_files = [
        mesh_to_bytes(&mesh, PlyEncoding::Ascii).unwrap(),
        mesh_to_bytes(&mesh, PlyEncoding::BinaryLittleEndian).unwrap(),
        point_cloud_to_bytes(&cloud, PlyEncoding::Ascii).unwrap(),
        point_cloud_to_bytes(&cloud, PlyEncoding::BinaryLittleEndian).unwrap(),
    ];
    let glb = glb_bytes(&mesh).unwrap();
    // xorshift64*: a fixed sequence without a dependency.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move |bound: usize| {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 33) as usize % bound.max(1)
    };
    const BYTES: &[u8] = b"0123456789 -.e\n{}[]\":,\0\xff";
    let corrupt = |file: &[u8], next: &mut dyn FnMut(usize) -> usize| {
        let mut f = file.to_vec();
        for _ in 0..1 + next(4) {
            let at = next(f.len());
            match next(3) {
                0 => f[at] = BYTES[next(BYTES.len())],
                1 => f[at] = next(256) as u8,
                _ => f.truncate(at),
            }
            if f.is_empty() {
                break;
            }
        }
        f
    };
    for _ in 0..rounds {
        for file in &ply_files {
            let f = corrupt(file, &mut next);
            let _ = mesh_from_bytes(&f, Path::new("fuzz.ply"));
            let _ = point_cloud_from_bytes(&f, Path::new("fuzz.ply"));
        }
        let f = corrupt(&glb, &mut next);
        let _ = mesh_from_glb_bytes(&f, Path::new("fuzz.glb"));
        // Well-formed JSON with one number changed: offsets, counts, strides and indices
        // that point anywhere.
        let f = with_number_changed(&glb, &mut next);
        let _ = mesh_from_glb_bytes(&f, Path::new("fuzz.glb"));
    }
}

/// A GLB file with one number of its JSON document replaced by an awkward value.
fn with_number_changed(glb: &[u8], next: &mut dyn FnMut(usize) -> usize) -> Vec<u8> {
    // JSON pointers to every number of the document.
    fn numbers(v: &serde_json::Value, at: String, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Number(_) => out.push(at),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    numbers(x, format!("{at}/{i}"), out);
                }
            }
            serde_json::Value::Object(o) => {
                for (k, x) in o {
                    let k = k.replace('~', "~0").replace('/', "~1");
                    numbers(x, format!("{at}/{k}"), out);
                }
            }
            _ => {}
        }
    }
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let mut doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    let bin = &glb[20 + json_len + 8..];
    let values = [
        serde_json::json!(0),
        serde_json::json!(1),
        serde_json::json!(3),
        serde_json::json!(4),
        serde_json::json!(255),
        serde_json::json!(4_294_967_295u64),
        serde_json::json!(u64::MAX),
        serde_json::json!(-1),
        serde_json::json!(1e300),
        serde_json::json!(0.5),
    ];
    let mut found = Vec::new();
    numbers(&doc, String::new(), &mut found);
    let target = &found[next(found.len())];
    *doc.pointer_mut(target).unwrap() = values[next(values.len())].clone();
    let json = serde_json::to_vec(&doc).unwrap();
    let mut out = Vec::new();
    let padded = json.len().div_ceil(4) * 4;
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + padded + 8 + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(padded as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.resize(20 + padded, b' ');
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(bin);
    out
}
