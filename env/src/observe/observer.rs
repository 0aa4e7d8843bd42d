//! The observation builder: which SSG-derived components an agent sees, from which annotation
//! source, for an agent's place (see [`AgentPlace`]) in any simulator.
//!
//! These are the axes the SpatialNav paper's ablations vary: the spatial map {off, ground
//! truth, predicted}, the panorama {off, text, compass image, eight separate views}, remote
//! objects {off, ground truth, predicted}, the map radius and the image sizes; and, across all
//! the texts, one vocabulary for objects ([`ObjectNames`]). Each scene's
//! assets (ground-truth graph, graph built from the point cloud, rasteriser, maps) are built
//! once on first use; each viewpoint's eight views are rendered once (see [`super::panorama`]).

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use spatialnav_scenes::exploration::{self, ExplorationConfig};
use spatialnav_scenes::ssg::{Ssg, SsgBuilder};
use spatialnav_scenes::{gltf, house, ply, GroundTruth, NavGraph, PointCloud, TriMesh};

use crate::error::{EnvError, Result};
use crate::render::raster::Rasteriser;
use crate::synthetic::house_dataset::SceneFiles;

use spatialnav_scenes::sources::reverie_bbox::Sightings;
use spatialnav_scenes::ssg::mp3d_scan::{ScanGraph, ScanGraphConfig};
use spatialnav_scenes::ssg::room_types::NaiveBayesRooms;

use super::compass::{compose_compass, panorama_lines, pixmap_to_rgb, text_panorama, CompassSize};
use super::explored::ExploredScene;
use super::object_names::{ObjectNamer, ObjectNames};
use super::observation::AgentPlace;
use super::panorama::{turn_ring_channels, PanoramaCache, Ring};
use super::remote_objects::{remote_objects_text, RemoteObjectsConfig};
use super::sighted::ViewpointObjects;
use super::skybox::{self, ScanSkyboxes};
use super::spatial_map::{map_text, SpatialMap, SpatialMapConfig};

/// Which scene graph a component reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Annotation {
    /// The component is off.
    #[default]
    Off,
    /// The ground-truth graph of the scene.
    GroundTruth,
    /// The graph built from the scene's point cloud by [`SsgBuilder`].
    Predicted,
}

impl Annotation {
    /// `"off"`, `"gt"` (or `"ground_truth"`) or `"predicted"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "off" => Ok(Self::Off),
            "gt" | "ground_truth" => Ok(Self::GroundTruth),
            "predicted" => Ok(Self::Predicted),
            other => Err(EnvError::Config(format!(
                "annotation {other:?}: expected off, gt or predicted"
            ))),
        }
    }
}

/// How the surroundings are shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PanoramaKind {
    /// No panorama.
    #[default]
    Off,
    /// For each of the 8 directions, the visible objects with distances, as text.
    Text,
    /// The compass image: 8 views around a compass in a 3×3 grid.
    Compass,
    /// The 8 views as separate images ("seq").
    Seq,
}

impl PanoramaKind {
    /// `"off"`, `"text"`, `"compass"` or `"seq"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "off" => Ok(Self::Off),
            "text" => Ok(Self::Text),
            "compass" => Ok(Self::Compass),
            "seq" => Ok(Self::Seq),
            other => Err(EnvError::Config(format!(
                "panorama {other:?}: expected off, text, compass or seq"
            ))),
        }
    }
}

/// Where the views of the compass image and of "seq" come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ViewSource {
    /// The mesh where the scene has one, else the skyboxes where they are there.
    #[default]
    Auto,
    /// Rendered from the scene's mesh.
    Mesh,
    /// Sampled from the viewpoint's Matterport3D skybox (see [`super::skybox`]).
    Skybox,
}

impl ViewSource {
    /// `"auto"`, `"mesh"` or `"skybox"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Self::Auto),
            "mesh" => Ok(Self::Mesh),
            "skybox" => Ok(Self::Skybox),
            other => Err(EnvError::Config(format!(
                "views {other:?}: expected auto, mesh or skybox"
            ))),
        }
    }

    /// The name [`ViewSource::parse`] reads.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Mesh => "mesh",
            Self::Skybox => "skybox",
        }
    }
}

/// Which components an observation has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservationConfig {
    /// The spatial map (image and text form).
    pub spatial_map: Annotation,
    /// Whether the spatial map is also drawn as a picture (default true); false gives the map
    /// in words alone, as MapGPT reads it.
    pub map_image: bool,
    /// The panorama.
    pub panorama: PanoramaKind,
    /// Remote object localization for every candidate.
    pub remote_objects: Annotation,
    /// The whole pre-explored scene ([`ExploredScene`]: the scene graph and the navigation
    /// graph) for policies that plan over it; not a picture or a text, so no Gymnasium space.
    pub scene_graph: Annotation,
    /// How the map is drawn (radius, size, heading-up, …).
    pub map: SpatialMapConfig,
    /// The side of the compass image; the views are a third of it (also for "seq" and text).
    pub compass_size: CompassSize,
    /// Where the compass image's and "seq"'s views come from (the text panorama reads the
    /// mesh's labels, or REVERIE's boxes on a real scan, whatever this says).
    pub views: ViewSource,
    /// Remote-object parameters.
    pub remote: RemoteObjectsConfig,
    /// How every text (panorama, remote objects) names objects: by mpcat40 category (the
    /// default, the only vocabulary a predicted graph has) or by the scene's own names.
    pub object_names: ObjectNames,
    /// The memory the cached viewpoint panoramas may take (default 512 MiB).
    pub cache_bytes: usize,
}

impl Default for ObservationConfig {
    /// Everything off; the paper's sizes.
    fn default() -> Self {
        Self {
            spatial_map: Annotation::Off,
            map_image: true,
            panorama: PanoramaKind::Off,
            remote_objects: Annotation::Off,
            scene_graph: Annotation::Off,
            map: SpatialMapConfig::default(),
            compass_size: CompassSize::default(),
            views: ViewSource::default(),
            remote: RemoteObjectsConfig::default(),
            object_names: ObjectNames::default(),
            cache_bytes: 512 << 20,
        }
    }
}

impl ObservationConfig {
    /// The full SpatialNav agent's observation: ground-truth map, compass image, ground-truth
    /// remote objects.
    pub fn spatialnav() -> Self {
        Self {
            spatial_map: Annotation::GroundTruth,
            panorama: PanoramaKind::Compass,
            remote_objects: Annotation::GroundTruth,
            ..Self::default()
        }
    }

    /// Whether any component reads the graph built from the point cloud.
    pub fn wants_predicted(&self) -> bool {
        [self.spatial_map, self.remote_objects, self.scene_graph].contains(&Annotation::Predicted)
    }
}

/// Where the scenes' files are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SceneSource {
    /// The built-in procedural houses (`houseNNNNN`, generated from the number), explored in
    /// memory for the predicted graph.
    Builtin,
    /// A dataset written by `spatialnav generate`: `scenes/<scan>/{ground_truth.json,
    /// mesh.glb, pointcloud.ply}`.
    Dataset(PathBuf),
}

impl SceneSource {
    /// Whether `scan` is a house here, with a mesh and ground truth (a built-in house, or a
    /// scene folder of the dataset); a real Matterport3D scan has only its graph and REVERIE's
    /// object boxes.
    pub fn has_scene(&self, scan: &str) -> bool {
        match self {
            SceneSource::Builtin => true,
            SceneSource::Dataset(dir) => SceneFiles::of(dir, scan).folder.is_dir(),
        }
    }
}

/// An RGB picture, rows top first.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height · 3` bytes.
    pub rgb: Vec<u8>,
}

/// The scene-graph components of one observation; a component that is off is `None`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Components {
    /// The agent-centric map.
    pub spatial_map: Option<Image>,
    /// The map in words.
    pub map_text: Option<String>,
    /// The compass image.
    pub compass: Option<Image>,
    /// The 8 views, front first, turning right.
    pub views: Option<Vec<Image>>,
    /// The text panorama.
    pub panorama_text: Option<String>,
    /// One line per candidate: its room and the objects there.
    pub remote_objects: Option<String>,
    /// The pre-explored scene, shared by every observation in the scan.
    pub scene: Option<Arc<ExploredScene>>,
}

impl Image {
    /// The picture as PNG bytes, RGB, compressed with the `png` crate's fast mode (fdeflate):
    /// an LLM step sends a map and a compass image, and the default compression spent two
    /// thirds of a step's CPU time for files about a fifth smaller.
    pub fn png(&self) -> Result<Vec<u8>> {
        // Its bytes are part of every LLM request (and so of cache keys): they must not change.
        self.encode(|e| e.set_compression(png::Compression::Fast))
    }

    /// The picture as a PNG to keep (a report's step images): zlib level 3, 4–5 times slower
    /// than [`Image::png`] for files about 40 % smaller (measured on a report's step images;
    /// the default level 6 is twice as slow again for 8 % less). The same picture always gives
    /// the same bytes.
    pub fn png_compact(&self) -> Result<Vec<u8>> {
        self.encode(|e| e.set_deflate_compression(png::DeflateCompression::Level(3)))
    }

    /// A picture from a PNG of 8-bit RGB or RGBA (alpha dropped), such as [`Image::png`] writes;
    /// `what` names it in errors.
    pub fn from_png(bytes: &[u8], what: &str) -> Result<Self> {
        let bad = |why: String| EnvError::Config(format!("{what}: not a PNG this reads ({why})"));
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .map_err(|e| bad(e.to_string()))?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| bad("too large".into()))?;
        let mut buf = vec![0; size];
        let info = reader
            .next_frame(&mut buf)
            .map_err(|e| bad(e.to_string()))?;
        buf.truncate(info.buffer_size());
        let rgb = match (info.color_type, info.bit_depth) {
            (png::ColorType::Rgb, png::BitDepth::Eight) => buf,
            (png::ColorType::Rgba, png::BitDepth::Eight) => buf
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect(),
            (c, d) => return Err(bad(format!("{c:?} at {d:?}"))),
        };
        Ok(Self {
            width: info.width,
            height: info.height,
            rgb,
        })
    }

    fn encode(&self, compress: impl FnOnce(&mut png::Encoder<&mut Vec<u8>>)) -> Result<Vec<u8>> {
        let bad = |why: String| {
            EnvError::Config(format!(
                "image {}×{}: not a valid picture ({why})",
                self.width, self.height
            ))
        };
        if self.width == 0
            || self.height == 0
            || self.rgb.len() != (self.width as usize) * (self.height as usize) * 3
        {
            return Err(bad(format!("{} bytes", self.rgb.len())));
        }
        let mut out = Vec::with_capacity(self.rgb.len() / 4);
        let mut encoder = png::Encoder::new(&mut out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        compress(&mut encoder);
        encoder
            .write_header()
            .and_then(|mut w| w.write_image_data(&self.rgb))
            .map_err(|e| bad(e.to_string()))?;
        Ok(out)
    }
}

impl Components {
    /// Writes the components into `dir` (created when missing): `<stem>_map.png`,
    /// `<stem>_compass.png`, `<stem>_view<k>.png` and one `<stem>.txt` with the texts, each
    /// under its name; returns the paths written.
    pub fn write(&self, dir: &std::path::Path, stem: &str, header: &str) -> Result<Vec<PathBuf>> {
        let io = |path: &std::path::Path, e: std::io::Error| EnvError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let mut written = Vec::new();
        let mut images: Vec<(String, &Image)> = Vec::new();
        if let Some(m) = &self.spatial_map {
            images.push((format!("{stem}_map.png"), m));
        }
        if let Some(c) = &self.compass {
            images.push((format!("{stem}_compass.png"), c));
        }
        for (k, v) in self.views.iter().flatten().enumerate() {
            images.push((format!("{stem}_view{k}.png"), v));
        }
        for (name, im) in images {
            let path = dir.join(name);
            std::fs::write(&path, im.png()?).map_err(|e| io(&path, e))?;
            written.push(path);
        }
        let mut text = String::from(header);
        for (name, t) in self.texts() {
            text.push_str(&format!("\n## {name}\n{}\n", t.trim_end()));
        }
        let path = dir.join(format!("{stem}.txt"));
        std::fs::write(&path, text).map_err(|e| io(&path, e))?;
        written.push(path);
        Ok(written)
    }

    /// The text components that are on, each under its name: the spatial map's words, the
    /// text panorama and the remote objects, in that order.
    pub fn texts(&self) -> Vec<(&'static str, &str)> {
        [
            ("spatial map", &self.map_text),
            ("panorama", &self.panorama_text),
            ("remote objects", &self.remote_objects),
        ]
        .into_iter()
        .filter_map(|(name, t)| t.as_deref().map(|t| (name, t)))
        .collect()
    }

    /// Adds the components another observation has and this one lacks.
    pub fn merge(&mut self, other: Components) {
        self.spatial_map = self.spatial_map.take().or(other.spatial_map);
        self.map_text = self.map_text.take().or(other.map_text);
        self.compass = self.compass.take().or(other.compass);
        self.views = self.views.take().or(other.views);
        self.panorama_text = self.panorama_text.take().or(other.panorama_text);
        self.remote_objects = self.remote_objects.take().or(other.remote_objects);
        self.scene = self.scene.take().or(other.scene);
    }
}

/// What one scene needs for observations, built once.
struct SceneAssets {
    truth: SpatialMap,
    predicted: Option<SpatialMap>,
    /// The pre-explored scene of the `scene_graph` setting, when it is on.
    explored: Option<Arc<ExploredScene>>,
    views: SceneViews,
    /// The scan's skyboxes, when its pictures come from them.
    skyboxes: Option<ScanSkyboxes>,
    /// The names of the ground truth's objects (the mesh's instances, or the scan's annotated
    /// objects) under the setting.
    names: ObjectNamer,
}

/// Where a scene's panorama comes from.
enum SceneViews {
    /// Views rendered from the scene's mesh.
    Mesh(Rasteriser),
    /// A real Matterport3D scan without its mesh: what each viewpoint saw, from the object
    /// boxes.
    Sighted(ViewpointObjects),
}

impl SceneAssets {
    /// The map (and graph) of an annotation that is on.
    fn map(&self, scan: &str, a: Annotation) -> Result<&SpatialMap> {
        match a {
            Annotation::Predicted => self.predicted.as_ref().ok_or_else(|| match self.views {
                SceneViews::Sighted(_) => no_point_cloud(scan),
                SceneViews::Mesh(_) => {
                    EnvError::Config(format!("scan {scan}: no predicted scene graph"))
                }
            }),
            _ => Ok(&self.truth),
        }
    }
}

/// The error of a panorama that shows views on a real scan that has neither its mesh nor its
/// skyboxes here.
fn no_mesh(scan: &str, panorama: PanoramaKind) -> EnvError {
    EnvError::Config(format!(
        "scan {scan}: panorama {:?} needs views of the scene: this Matterport3D scan has no mesh here (scenes/{scan}/mesh.glb) and no skybox images ({}); add the licensed skyboxes (observation setting views=skybox), or use the observation preset spatialnav-text (the text panorama from REVERIE's object boxes)",
        panorama.as_str(),
        skybox::scan_folder_name(scan),
    ))
}

/// The error of views=skybox on a scan without skybox images.
fn no_skyboxes(source: &SceneSource, scan: &str) -> EnvError {
    let place = match source {
        SceneSource::Dataset(dir) => skybox::scan_folder(dir, scan).display().to_string(),
        SceneSource::Builtin => "the built-in houses have none".to_string(),
    };
    EnvError::Config(format!(
        "scan {scan}: observation setting views=skybox, but there are no skybox images ({place}); Matterport3D's are licensed (matterport_skybox_images), and spatialnav generate --skyboxes writes them for generated houses"
    ))
}

/// Whether a configuration reads a real scan's object boxes (its pictures and the explored
/// scene's graph can do without them).
fn needs_object_boxes(c: &ObservationConfig) -> bool {
    c.spatial_map != Annotation::Off
        || c.remote_objects != Annotation::Off
        || c.panorama == PanoramaKind::Text
}

/// Whether a configuration shows views (the compass image or "seq").
fn shows_views(c: &ObservationConfig) -> bool {
    matches!(c.panorama, PanoramaKind::Compass | PanoramaKind::Seq)
}

/// The error of a scan with neither a scene folder nor object boxes.
fn no_scene(dir: &std::path::Path, scan: &str, e: &dyn std::fmt::Display) -> EnvError {
    EnvError::Config(format!(
        "scan {scan}: observations need either the scene folder {} (mesh, ground truth) or REVERIE's object boxes for the scan: {e}",
        SceneFiles::of(dir, scan).folder.display()
    ))
}

/// The error of a predicted graph on a real scan, which has no point cloud here.
fn no_point_cloud(scan: &str) -> EnvError {
    EnvError::Config(format!(
        "scan {scan}: no predicted scene graph (\"predicted\" spatial_map, remote_objects or scene_graph): this real Matterport3D scan has no point cloud or mesh here to build one from (no scenes/{scan}/); \"gt\" is its graph built from REVERIE's object boxes"
    ))
}

/// A scene's assets, once loaded; locked while they load.
type SceneSlot = Arc<Mutex<Option<Arc<SceneAssets>>>>;

/// At most this many scenes' assets are kept for the observers made with
/// [`Observer::shared`] (the oldest go first); a sweep's cells over one split need a few dozen.
const SHARED_SCENES: usize = 256;

/// What the observers made with [`Observer::shared`] share across the process: each scene's
/// assets, by source, settings and scan, and the viewpoints' rings, by source and view size.
#[derive(Default)]
struct SharedCaches {
    scenes: HashMap<String, SceneSlot>,
    order: std::collections::VecDeque<String>,
    rings: HashMap<String, Arc<PanoramaCache>>,
}

fn shared_caches() -> &'static Mutex<SharedCaches> {
    static SHARED: std::sync::OnceLock<Mutex<SharedCaches>> = std::sync::OnceLock::new();
    SHARED.get_or_init(Mutex::default)
}

/// The process's shared slot of one scene's assets, made empty on first use.
fn shared_slot(key: &str) -> std::result::Result<SceneSlot, ()> {
    let mut shared = shared_caches().lock().map_err(|_| ())?;
    if let Some(slot) = shared.scenes.get(key) {
        return Ok(slot.clone());
    }
    if shared.order.len() >= SHARED_SCENES {
        if let Some(old) = shared.order.pop_front() {
            shared.scenes.remove(&old);
        }
    }
    let slot = SceneSlot::default();
    shared.scenes.insert(key.to_string(), slot.clone());
    shared.order.push_back(key.to_string());
    Ok(slot)
}

/// Builds the scene-graph components of what agents see, over one [`SceneSource`].
pub struct Observer {
    config: ObservationConfig,
    source: SceneSource,
    /// One slot per scene, locked while it loads: concurrent agents in the same scene wait
    /// for one load instead of each building the same assets.
    scenes: Mutex<HashMap<String, SceneSlot>>,
    /// The viewpoints' rings, rendered from meshes or sampled from skyboxes, under one
    /// memory bound.
    cache: Arc<PanoramaCache>,
    /// For an observer made with [`Observer::shared`], the key of its scenes in the process's
    /// shared caches: the source and every setting the assets depend on.
    shared_key: Option<String>,
}

impl Observer {
    /// An observer; fails on an invalid map configuration.
    pub fn new(config: ObservationConfig, source: SceneSource) -> Result<Self> {
        config.map.validate()?;
        Ok(Self {
            cache: Arc::new(PanoramaCache::new(
                config.compass_size.view_side(),
                config.cache_bytes,
            )),
            config,
            source,
            scenes: Mutex::new(HashMap::new()),
            shared_key: None,
        })
    }

    /// An observer whose scenes' assets (scene graphs, explored scenes, maps) and rendered
    /// rings are shared with every other observer made this way over the same source and
    /// settings, for the life of the process: the runs of a sweep's cells load and render each
    /// scene once. Its [`Self::panorama_renders`] counts the shared cache's renders.
    pub fn shared(config: ObservationConfig, source: SceneSource) -> Result<Self> {
        let mut observer = Self::new(config, source)?;
        let mut settings = observer.config.settings();
        // The memory bound decides what is kept, not what is built.
        settings.remove("cache_mb");
        let source_key = format!("{:?}", observer.source);
        let rings_key = format!("{source_key}|{}", observer.config.compass_size.view_side());
        let mut shared = shared_caches()
            .lock()
            .map_err(|_| EnvError::Config("observer: the shared caches are poisoned".into()))?;
        observer.cache = shared
            .rings
            .entry(rings_key)
            .or_insert_with(|| observer.cache.clone())
            .clone();
        observer.shared_key = Some(format!(
            "{source_key}|{}",
            serde_json::Value::Object(settings)
        ));
        Ok(observer)
    }

    /// The configuration.
    pub fn config(&self) -> &ObservationConfig {
        &self.config
    }

    /// Checks, without building anything, that every scan in `scans` can give this
    /// observer's components: views need the scene's mesh or its skybox folder (as `views`
    /// says); a scan without a scene folder (a real Matterport3D scan) needs REVERIE's object
    /// boxes for its map and texts, and can give no predicted graph.
    pub fn check(&self, scans: &[String]) -> Result<()> {
        let c = &self.config;
        let SceneSource::Dataset(dir) = &self.source else {
            if shows_views(c) && c.views == ViewSource::Skybox {
                let scan = scans.first().map_or("(none)", String::as_str);
                return Err(no_skyboxes(&self.source, scan));
            }
            return Ok(());
        };
        if !c.any() {
            return Ok(());
        }
        for scan in scans {
            let has_scene = self.source.has_scene(scan);
            if shows_views(c) {
                let has_skyboxes = skybox::scan_folder(dir, scan).is_dir();
                match c.views {
                    ViewSource::Skybox if !has_skyboxes => {
                        return Err(no_skyboxes(&self.source, scan))
                    }
                    ViewSource::Mesh if !has_scene => return Err(no_mesh(scan, c.panorama)),
                    ViewSource::Auto if !has_scene && !has_skyboxes => {
                        return Err(no_mesh(scan, c.panorama))
                    }
                    _ => {}
                }
            }
            if has_scene {
                continue;
            }
            if c.wants_predicted() {
                return Err(no_point_cloud(scan));
            }
            if needs_object_boxes(c) {
                Sightings::covering(dir, scan).map_err(|e| no_scene(dir, scan, &e))?;
            }
        }
        Ok(())
    }

    /// How many viewpoint panoramas were rendered (from meshes) or read (from skyboxes) so
    /// far.
    pub fn panorama_renders(&self) -> usize {
        self.cache.renders()
    }

    /// The components of what an agent at `at` sees.
    pub fn observe(&self, at: &AgentPlace) -> Result<Components> {
        let c = &self.config;
        let scan = at.scan.as_str();
        let agent = at.position;
        let heading = at.heading;
        // Candidates carry the number of the action that moves there (0 is STOP).
        let candidates: Vec<(usize, [f64; 3])> = at
            .candidates
            .iter()
            .enumerate()
            .map(|(i, &p)| (i + 1, p))
            .collect();
        let trail = &at.trail;
        let mut out = Components::default();
        if !c.any() {
            return Ok(out);
        }
        let assets = self.assets(scan)?;
        if c.spatial_map != Annotation::Off {
            let map = assets.map(scan, c.spatial_map)?;
            if c.map_image {
                let (width, height, rgb) =
                    map.render_rgb(agent, heading, &candidates, trail, &c.map)?;
                out.spatial_map = Some(Image { width, height, rgb });
            }
            out.map_text = Some(map_text(map.ssg(), agent, heading, &candidates, &c.map));
        }
        if c.panorama != PanoramaKind::Off {
            let ring = match &assets.views {
                _ if shows_views(c) => self.view_ring(at, &assets)?,
                SceneViews::Mesh(r) => self.cache.ring(scan, at.place, agent, r)?,
                SceneViews::Sighted(seen) => {
                    let v = at.place.ok_or_else(|| {
                        EnvError::Config(format!(
                            "scan {scan}: the text panorama of a real scan lists what a viewpoint saw, but the agent is not at a viewpoint"
                        ))
                    })?;
                    let ssg = assets.truth.ssg();
                    out.panorama_text = Some(panorama_lines(&seen.panorama(
                        ssg,
                        v,
                        agent,
                        heading,
                        &assets.names,
                    )));
                    return self.finish(out, at, &assets, &candidates);
                }
            };
            let views = turn_ring_channels(&ring, heading, c.panorama == PanoramaKind::Text)?;
            match c.panorama {
                PanoramaKind::Compass => {
                    let (width, height, rgb) =
                        pixmap_to_rgb(&compose_compass(&views, heading, c.compass_size)?);
                    out.compass = Some(Image { width, height, rgb });
                }
                PanoramaKind::Seq => {
                    out.views = Some(
                        views
                            .into_iter()
                            .map(|f| Image {
                                width: f.width,
                                height: f.height,
                                rgb: f.rgb,
                            })
                            .collect(),
                    );
                }
                PanoramaKind::Text => {
                    out.panorama_text =
                        Some(text_panorama(&views, &assets.names, PANORAMA_MIN_PIXELS)?);
                }
                PanoramaKind::Off => {}
            }
        }
        self.finish(out, at, &assets, &candidates)
    }

    /// The ring of views at `at` for the compass image and "seq": from the mesh or the
    /// skyboxes, as the `views` setting and the scene have them.
    fn view_ring(&self, at: &AgentPlace, assets: &SceneAssets) -> Result<Ring> {
        let c = &self.config;
        let scan = at.scan.as_str();
        let mesh = match &assets.views {
            SceneViews::Mesh(r) => Some(r),
            SceneViews::Sighted(_) => None,
        };
        match (c.views, mesh, &assets.skyboxes) {
            (ViewSource::Mesh | ViewSource::Auto, Some(r), _) => {
                self.cache.ring(scan, at.place, at.position, r)
            }
            (ViewSource::Skybox | ViewSource::Auto, _, Some(skyboxes)) => {
                // A skybox is what the viewpoint's camera saw: it shows no other position.
                let v = at.place.ok_or_else(|| {
                    EnvError::Config(format!(
                        "scan {scan}: views from skyboxes are seen from a viewpoint's camera, but the agent is not at a viewpoint (at {:?}); views=mesh renders any pose where the scene has a mesh",
                        at.position
                    ))
                })?;
                let side = self.cache.side();
                self.cache.cached(scan, v, skybox::ring_bytes(side), || {
                    Ok(Arc::new(skyboxes.ring(v, side)?))
                })
            }
            (ViewSource::Skybox, _, None) => Err(no_skyboxes(&self.source, scan)),
            _ => Err(no_mesh(scan, c.panorama)),
        }
    }

    /// Adds the remote objects and the explored scene, when on, to the components built so
    /// far.
    fn finish(
        &self,
        mut out: Components,
        at: &AgentPlace,
        assets: &SceneAssets,
        candidates: &[(usize, [f64; 3])],
    ) -> Result<Components> {
        let c = &self.config;
        if c.remote_objects != Annotation::Off {
            let ssg = assets.map(&at.scan, c.remote_objects)?.ssg();
            // A predicted graph's objects are detections, not the annotated objects, so
            // only their category can name them.
            let categories = ObjectNamer::categories();
            let names = match c.remote_objects {
                Annotation::Predicted => &categories,
                _ => &assets.names,
            };
            out.remote_objects = Some(remote_objects_text(ssg, names, candidates, &c.remote));
        }
        out.scene = assets.explored.clone();
        Ok(out)
    }

    /// The components of many agents (a vector env's sub-envs), in parallel.
    pub fn observe_all(&self, places: &[AgentPlace]) -> Result<Vec<Components>> {
        use rayon::prelude::*;
        spatialnav_scenes::worker_pool::install(|| {
            places.par_iter().map(|p| self.observe(p)).collect()
        })
    }

    fn assets(&self, scan: &str) -> Result<Arc<SceneAssets>> {
        let poisoned = || EnvError::Config("observer: a loader thread panicked".into());
        let slot = {
            let mut mine = self.scenes.lock().map_err(|_| poisoned())?;
            match (mine.get(scan), &self.shared_key) {
                (Some(slot), _) => slot.clone(),
                (None, None) => mine.entry(scan.to_string()).or_default().clone(),
                (None, Some(key)) => {
                    let slot = shared_slot(&format!("{key}|{scan}")).map_err(|_| poisoned())?;
                    mine.insert(scan.to_string(), slot.clone());
                    slot
                }
            }
        };
        // A thread of a worker pool never waits for a slot: the load it would wait for may
        // need that very thread (the load runs parallel jobs on the pool, and a waiting worker
        // steals them), so it builds its own copy instead. Other threads (a runner's episode
        // workers) wait, and sixteen agents in one house cost one load.
        let mut slot = if rayon::current_thread_index().is_some() {
            match slot.try_lock() {
                Ok(guard) => guard,
                Err(std::sync::TryLockError::WouldBlock) => {
                    return Ok(Arc::new(self.build_assets(scan)?));
                }
                Err(std::sync::TryLockError::Poisoned(_)) => return Err(poisoned()),
            }
        } else {
            slot.lock().map_err(|_| poisoned())?
        };
        if let Some(a) = slot.as_ref() {
            return Ok(a.clone());
        }
        let assets = Arc::new(self.build_assets(scan)?);
        *slot = Some(assets.clone());
        Ok(assets)
    }

    fn build_assets(&self, scan: &str) -> Result<SceneAssets> {
        if let SceneSource::Dataset(dir) = &self.source {
            if !self.source.has_scene(scan) {
                return self.scan_assets(dir, scan);
            }
        }
        let wants_predicted = self.config.wants_predicted();
        // The cloud draws the map's walls and is what a predicted graph is built from; without
        // either, it is neither read nor explored.
        let wants_cloud = wants_predicted || self.config.spatial_map != Annotation::Off;
        let (truth, mesh, cloud, graph) = self.load(scan, wants_cloud)?;
        let viewpoints = graph.positions();
        let truth_ssg = Ssg::from_ground_truth(&truth);
        let built = match (&cloud, wants_predicted) {
            (Some(cloud), true) => Some(SsgBuilder::default().build(scan, cloud, &viewpoints)?),
            _ => None,
        };
        let predicted = built
            .as_ref()
            .map(|b| SpatialMap::with_band(b, cloud.as_ref(), MAP_BAND.0, MAP_BAND.1))
            .transpose()?;
        // A scene with a mesh shows skyboxes only when asked to.
        let skyboxes = match &self.source {
            SceneSource::Dataset(dir)
                if shows_views(&self.config) && self.config.views == ViewSource::Skybox =>
            {
                ScanSkyboxes::find(dir, &graph)
            }
            _ => None,
        };
        let graph = Arc::new(graph);
        let explored = match self.config.scene_graph {
            Annotation::Off => None,
            Annotation::GroundTruth => {
                let seen = crate::synthetic::house_dataset::sightings_in(&mesh, &viewpoints)?;
                Some(ExploredScene::new(graph, Arc::new(truth_ssg.clone())).with_sightings(&seen))
            }
            // The detections' ids are the builder's own: REVERIE answers name the env's
            // objects, so the scene names a detection through the ground truth at STOP.
            Annotation::Predicted => built.map(|ssg| {
                ExploredScene::new(graph, Arc::new(ssg)).answered_by(Arc::new(truth_ssg.clone()))
            }),
        }
        .map(Arc::new);
        Ok(SceneAssets {
            truth: SpatialMap::with_band(&truth_ssg, cloud.as_ref(), MAP_BAND.0, MAP_BAND.1)?,
            predicted,
            explored,
            views: SceneViews::Mesh(Rasteriser::new(&mesh)?),
            skyboxes,
            names: ObjectNamer::of_ground_truth(self.config.object_names, &truth),
        })
    }

    /// The assets of a real Matterport3D scan, which has a navigation graph and object boxes
    /// but no scene folder: its graph built from the boxes ([`ScanGraph`]), drawn with the
    /// navigation graph's edges and the objects as dots where a point cloud would show walls
    /// and furniture.
    fn scan_assets(&self, dir: &std::path::Path, scan: &str) -> Result<SceneAssets> {
        // No component may fall back to the boxes' graph when a predicted one was asked for:
        // the run would give the ground truth's results under the predicted graph's name.
        if self.config.wants_predicted() {
            return Err(no_point_cloud(scan));
        }
        // The explored scene and the views can do without objects: the navigation graph is
        // knowledge enough for a graph-only plan (the splits whose scans have no boxes here).
        let (graph, sightings, built) = scan_graph(dir, scan, needs_object_boxes(&self.config))?;
        let routes: Vec<(usize, [f64; 2], [f64; 2])> = (0..graph.len())
            .flat_map(|a| {
                let built = &built;
                let graph = &graph;
                graph.neighbours(a).iter().filter_map(move |e| {
                    let (fa, fb) = (built.viewpoint_floor[a], built.viewpoint_floor[e.to]);
                    let (p, q) = (graph.viewpoint(a).position, graph.viewpoint(e.to).position);
                    (a < e.to && fa == fb).then_some((fa, [p[0], p[1]], [q[0], q[1]]))
                })
            })
            .collect();
        let names = ObjectNamer::new(
            self.config.object_names,
            built
                .ssg
                .objects
                .iter()
                .map(|o| (o.id, o.display_name().to_string())),
        );
        let explored = (self.config.scene_graph != Annotation::Off).then(|| {
            Arc::new(ExploredScene::of_scan(
                graph.clone(),
                &built,
                sightings.is_some(),
            ))
        });
        Ok(SceneAssets {
            truth: SpatialMap::with_band(&built.ssg, None, MAP_BAND.0, MAP_BAND.1)?
                .with_routes(routes)
                .with_object_marks(),
            predicted: None,
            explored,
            views: SceneViews::Sighted(ViewpointObjects::of(&built, &graph)),
            skyboxes: (shows_views(&self.config) && self.config.views != ViewSource::Mesh)
                .then(|| ScanSkyboxes::find(dir, &graph))
                .flatten(),
            names,
        })
    }

    /// Ground truth, mesh, point cloud (when `with_cloud`) and viewpoints of a scan.
    fn load(
        &self,
        scan: &str,
        with_cloud: bool,
    ) -> Result<(GroundTruth, TriMesh, Option<PointCloud>, NavGraph)> {
        match &self.source {
            SceneSource::Builtin => {
                let seed = builtin_seed(scan)?;
                let scene = house::generate(seed, &house::HouseConfig::default())?;
                let viewpoints: Vec<[f64; 3]> = scene.graph.positions();
                let cloud = with_cloud
                    .then(|| {
                        exploration::explore(
                            &scene.mesh,
                            &viewpoints,
                            &ExplorationConfig {
                                seed,
                                ..ExplorationConfig::default()
                            },
                        )
                    })
                    .transpose()?;
                Ok((scene.ground_truth, scene.mesh, cloud, scene.graph))
            }
            SceneSource::Dataset(dir) => {
                let files = SceneFiles::of(dir, scan);
                if !files.folder.is_dir() {
                    return Err(EnvError::Config(format!(
                        "scan {scan}: no scene folder {} (observations need the built-in houses or a dataset from spatialnav generate)",
                        files.folder.display()
                    )));
                }
                let (truth, mesh, graph) = read_house(&files, scan)?;
                let cloud = with_cloud
                    .then(|| ply::read_point_cloud(&files.point_cloud))
                    .transpose()?;
                Ok((truth, mesh, cloud, graph))
            }
        }
    }
}

/// A dataset house's ground truth, mesh and navigation graph, from its scene folder's files.
pub(crate) fn read_house(
    files: &SceneFiles,
    scan: &str,
) -> Result<(GroundTruth, TriMesh, NavGraph)> {
    Ok((
        GroundTruth::read_json(&files.ground_truth)?,
        gltf::read_glb(&files.mesh)?,
        NavGraph::from_connectivity_file(scan, &files.connectivity)?,
    ))
}

/// The seed a built-in house's scan id (`houseNNNNN`) names.
fn builtin_seed(scan: &str) -> Result<u64> {
    scan.strip_prefix("house")
        .and_then(|s| s.parse::<u64>().ok())
        .ok_or_else(|| {
            EnvError::Config(format!(
                "scan {scan}: not a built-in procedural house (houseNNNNN)"
            ))
        })
}

/// The built-in house a scan id (`houseNNNNN`) names, generated.
pub(crate) fn builtin_house(scan: &str) -> Result<spatialnav_scenes::Scene> {
    Ok(house::generate(
        builtin_seed(scan)?,
        &house::HouseConfig::default(),
    )?)
}

/// A real Matterport3D scan's navigation graph, REVERIE's object boxes that cover it (none
/// when the data has no boxes for it and `needs_objects` is false) and its scene graph built
/// from the two ([`ScanGraph`]).
pub(crate) fn scan_graph(
    dir: &std::path::Path,
    scan: &str,
    needs_objects: bool,
) -> Result<(Arc<NavGraph>, Option<Sightings>, ScanGraph)> {
    let sightings = match Sightings::covering(dir, scan) {
        Ok(s) => Some(s),
        Err(_) if !needs_objects => None,
        Err(e) => return Err(no_scene(dir, scan, &e)),
    };
    let graph = spatialnav_scenes::NavGraphSet::in_data_dir(dir).get(scan)?;
    let no_objects = Default::default();
    let built = ScanGraph::build(
        &graph,
        match &sightings {
            Some(s) => s.scan(scan)?,
            None => &no_objects,
        },
        NaiveBayesRooms::default_model(),
        &ScanGraphConfig::default(),
    )?;
    Ok((graph, sightings, built))
}

/// The height band (above the floor, m) whose points the map draws as walls: below door
/// lintels, so doorways show as gaps.
const MAP_BAND: (f64, f64) = (0.3, 1.8);

/// An object must cover this many pixels of a direction's band to be listed in the text
/// panorama.
const PANORAMA_MIN_PIXELS: usize = 20;

/// Walks episode `index` of `world` with the shortest-path expert and writes what the agent
/// observes at every step (see [`Observation::write`]) into `dir`: the components of `config`,
/// plus the text panorama when `config` shows another panorama. Returns the paths written.
pub fn render_episode(
    world: &crate::discrete::world::DiscreteWorld,
    source: SceneSource,
    index: usize,
    config: ObservationConfig,
    dir: &std::path::Path,
) -> Result<Vec<PathBuf>> {
    let main = Observer::new(config, source.clone())?;
    let text = (config.panorama != PanoramaKind::Text)
        .then(|| {
            Observer::new(
                ObservationConfig {
                    panorama: PanoramaKind::Text,
                    spatial_map: Annotation::Off,
                    remote_objects: Annotation::Off,
                    ..config
                },
                source,
            )
        })
        .transpose()?;
    let mut sim = world.start(index)?;
    let episode = sim.episode().clone();
    let mut written = Vec::new();
    for step in 0.. {
        let place = sim.place();
        let mut obs = main.observe(&place)?;
        if let Some(t) = &text {
            obs.merge(t.observe(&place)?);
        }
        let header = format!(
            "# {} step {step}: viewpoint {} of {}, heading {:.1}°\n\n{}\n",
            episode.instr_id,
            sim.viewpoint_id(),
            sim.graph().scan(),
            sim.state().heading.to_degrees(),
            episode.instruction
        );
        written.extend(obs.write(dir, &format!("step{step:02}"), &header)?);
        if sim.is_done() {
            break;
        }
        let action = sim.oracle_action();
        sim.step(&action)?;
    }
    Ok(written)
}
