//! VLN-CE's continuous episode formats, read as their own tools write them: R2R-CE and RxR-CE
//! `<split>.json.gz` (`{"episodes": [{episode_id, trajectory_id, scene_id, start_position,
//! start_rotation, goals: [{position, radius}], reference_path, instruction: {instruction_text,
//! …}, info: {geodesic_distance}}]}`) and the dense ground truth `<split>_gt.json.gz`
//! (`{"<episode_id>": {locations, actions, forward_steps}}`).
//!
//! Habitat is y up; the world frame is z up (`(x, y, z)_habitat → (x, −z, y)_world`), converted
//! here, once, so nothing past this module sees y up. Positions are on the floor (habitat's
//! agent stands on the navmesh), not at camera height. The start rotation is a quaternion
//! `[x, y, z, w]` about habitat's up axis; its yaw (counter-clockwise seen from above) is minus
//! MatterSim's heading (clockwise), so R2R-CE starts face where their R2R paths start.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde_json::Value;
use spatialnav_scenes::error::json_kind as kind;

use crate::error::{EnvError, Result};

/// A habitat point in the world frame.
pub fn habitat_to_world(p: [f64; 3]) -> [f64; 3] {
    [p[0], -p[2], p[1]]
}

/// A world point in habitat's frame.
pub fn world_to_habitat(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[2], -p[1]]
}

/// MatterSim's heading (0 = +y, clockwise positive) of a habitat rotation `[x, y, z, w]`:
/// minus its yaw about habitat's up axis.
pub fn heading_of_rotation(q: [f64; 4]) -> f64 {
    let [x, y, z, w] = q;
    let yaw = (2.0 * (w * y + x * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    crate::task::metrics::continuous::wrap_angle(-yaw)
}

/// One continuous episode, in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousEpisode {
    /// The episode id (what predictions name).
    pub episode_id: String,
    /// The R2R path it was made from (R2R-CE's `trajectory_id`), if any.
    pub trajectory_id: Option<u64>,
    /// The scan (`mp3d/<scan>/<scan>.glb` → `<scan>`).
    pub scan: String,
    /// The start, on the floor.
    pub start: [f64; 3],
    /// The start heading (MatterSim's convention).
    pub heading: f64,
    /// The goal, on the floor.
    pub goal: [f64; 3],
    /// The success radius the file gives (3.0 m).
    pub goal_radius: f64,
    /// The instruction.
    pub instruction: String,
    /// The instruction's language (RxR-CE), if given.
    pub language: Option<String>,
    /// The reference path, on the floor.
    pub reference_path: Vec<[f64; 3]>,
    /// The geodesic start-goal distance the file gives, if any.
    pub geodesic_distance: Option<f64>,
}

/// One episode's dense ground truth: the positions of the reference walk, step by step.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseTruth {
    /// The positions, on the floor, in the world frame.
    pub locations: Vec<[f64; 3]>,
    /// The actions (0 STOP, 1 FORWARD, 2 LEFT, 3 RIGHT).
    pub actions: Vec<u8>,
    /// How many of them are forward steps.
    pub forward_steps: usize,
}

/// Reads a JSON file that may be gzipped (`.gz`).
pub fn read_json_maybe_gz(path: &Path) -> Result<Value> {
    let io = |source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(path).map_err(io)?;
    let text = if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut out = String::new();
        flate2::read::GzDecoder::new(bytes.as_slice())
            .read_to_string(&mut out)
            .map_err(io)?;
        out
    } else {
        String::from_utf8(bytes).map_err(|e| EnvError::Format {
            path: path.to_path_buf(),
            record: "file".into(),
            message: format!("not UTF-8 text: {e}"),
        })?
    };
    serde_json::from_str(&text).map_err(|source| EnvError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// Field readers that name the file, the record and the field.
struct Fields<'a> {
    path: &'a Path,
    record: String,
}

impl Fields<'_> {
    fn err(&self, message: String) -> EnvError {
        EnvError::Format {
            path: self.path.to_path_buf(),
            record: self.record.clone(),
            message,
        }
    }

    fn get<'v>(&self, v: &'v Value, key: &str) -> Result<&'v Value> {
        v.get(key)
            .ok_or_else(|| self.err(format!("missing field `{key}`")))
    }

    fn number(&self, v: &Value, what: &str) -> Result<f64> {
        let x = v
            .as_f64()
            .ok_or_else(|| self.err(format!("`{what}`: expected a number, found {}", kind(v))))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(format!("`{what}`: not a finite number")))
        }
    }

    fn point(&self, v: &Value, what: &str) -> Result<[f64; 3]> {
        let a = v
            .as_array()
            .filter(|a| a.len() == 3)
            .ok_or_else(|| self.err(format!("`{what}`: expected [x, y, z], found {}", kind(v))))?;
        let mut p = [0.0; 3];
        for (k, x) in a.iter().enumerate() {
            p[k] = self.number(x, &format!("{what}[{k}]"))?;
        }
        Ok(habitat_to_world(p))
    }

    fn points(&self, v: &Value, what: &str) -> Result<Vec<[f64; 3]>> {
        v.as_array()
            .ok_or_else(|| {
                self.err(format!(
                    "`{what}`: expected a list of points, found {}",
                    kind(v)
                ))
            })?
            .iter()
            .enumerate()
            .map(|(i, p)| self.point(p, &format!("{what}[{i}]")))
            .collect()
    }
}

/// The scan of a habitat `scene_id` (`mp3d/<scan>/<scan>.glb`, or a bare id).
pub fn scan_of_scene_id(scene_id: &str) -> String {
    Path::new(scene_id)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(scene_id)
        .to_string()
}

/// The episodes of a VLN-CE file.
pub fn read_episodes(path: &Path) -> Result<Vec<ContinuousEpisode>> {
    let value = read_json_maybe_gz(path)?;
    let top = Fields {
        path,
        record: "top level".into(),
    };
    let list = top
        .get(&value, "episodes")?
        .as_array()
        .ok_or_else(|| top.err("`episodes`: expected a list".into()))?;
    list.iter()
        .enumerate()
        .map(|(i, e)| {
            let id = e
                .get("episode_id")
                .map(|v| v.as_str().map_or_else(|| v.to_string(), str::to_string))
                .unwrap_or_default();
            let f = Fields {
                path,
                record: format!("episode {i} (episode_id {id})"),
            };
            if id.is_empty() {
                return Err(f.err("missing field `episode_id`".into()));
            }
            let scene_id = f
                .get(e, "scene_id")?
                .as_str()
                .ok_or_else(|| f.err("`scene_id`: expected a string".into()))?;
            let rotation = f.get(e, "start_rotation")?;
            let q = rotation
                .as_array()
                .filter(|q| q.len() == 4)
                .ok_or_else(|| {
                    f.err(format!(
                        "`start_rotation`: expected [x, y, z, w], found {}",
                        kind(rotation)
                    ))
                })?;
            let mut quat = [0.0; 4];
            for (k, x) in q.iter().enumerate() {
                quat[k] = f.number(x, &format!("start_rotation[{k}]"))?;
            }
            let goals = f
                .get(e, "goals")?
                .as_array()
                .filter(|g| !g.is_empty())
                .ok_or_else(|| f.err("`goals`: expected a non-empty list".into()))?;
            let goal = f.point(f.get(&goals[0], "position")?, "goals[0].position")?;
            let goal_radius = match goals[0].get("radius") {
                Some(r) if !r.is_null() => f.number(r, "goals[0].radius")?,
                _ => 3.0,
            };
            let instruction = f.get(e, "instruction")?;
            let text = f
                .get(instruction, "instruction_text")?
                .as_str()
                .ok_or_else(|| f.err("`instruction.instruction_text`: expected a string".into()))?;
            let reference_path = match e.get("reference_path") {
                Some(p) => f.points(p, "reference_path")?,
                None => Vec::new(),
            };
            let geodesic_distance = match e.get("info").and_then(|i| i.get("geodesic_distance")) {
                Some(d) if !d.is_null() => Some(f.number(d, "info.geodesic_distance")?),
                _ => None,
            };
            Ok(ContinuousEpisode {
                episode_id: id,
                trajectory_id: e.get("trajectory_id").and_then(Value::as_u64),
                scan: scan_of_scene_id(scene_id),
                start: f.point(f.get(e, "start_position")?, "start_position")?,
                heading: heading_of_rotation(quat),
                goal,
                goal_radius,
                instruction: text.to_string(),
                language: instruction
                    .get("language")
                    .and_then(Value::as_str)
                    .map(str::to_string),
                reference_path,
                geodesic_distance,
            })
        })
        .collect()
}

/// The dense ground truth of a VLN-CE `_gt` file, by episode id.
pub fn read_dense_truth(path: &Path) -> Result<BTreeMap<String, DenseTruth>> {
    let value = read_json_maybe_gz(path)?;
    let entries = value.as_object().ok_or_else(|| EnvError::Format {
        path: path.to_path_buf(),
        record: "top level".into(),
        message: format!(
            "expected an object keyed by episode id, found {}",
            kind(&value)
        ),
    })?;
    entries
        .iter()
        .map(|(id, t)| {
            let f = Fields {
                path,
                record: format!("episode {id}"),
            };
            let locations = f.points(f.get(t, "locations")?, "locations")?;
            let actions = f
                .get(t, "actions")?
                .as_array()
                .ok_or_else(|| f.err("`actions`: expected a list".into()))?
                .iter()
                .map(|a| {
                    a.as_u64()
                        .and_then(|a| u8::try_from(a).ok())
                        .filter(|&a| a <= 3)
                        .ok_or_else(|| f.err(format!("`actions`: {a} is not 0–3")))
                })
                .collect::<Result<Vec<u8>>>()?;
            let forward_steps =
                t.get("forward_steps").and_then(Value::as_u64).unwrap_or(0) as usize;
            Ok((
                id.clone(),
                DenseTruth {
                    locations,
                    actions,
                    forward_steps,
                },
            ))
        })
        .collect()
}

/// The episodes of a split and their dense ground truth, from a VLN-CE data folder (the
/// layout of [`VlnceDataset`]).
#[derive(Debug, Clone)]
pub struct ContinuousEpisodeSet {
    /// The episode file.
    pub source: PathBuf,
    /// The episodes, in file order.
    pub episodes: Vec<ContinuousEpisode>,
    /// The dense ground truth by episode id (empty when the split has none, as `test`).
    pub truth: BTreeMap<String, DenseTruth>,
}

impl ContinuousEpisodeSet {
    /// Reads an episode file and, when given, its dense ground truth; every episode of the
    /// ground truth must be an episode of the file.
    pub fn read(episodes: &Path, truth: Option<&Path>) -> Result<Self> {
        let list = read_episodes(episodes)?;
        let truth = truth.map(read_dense_truth).transpose()?.unwrap_or_default();
        if let Some(id) = truth
            .keys()
            .find(|id| !list.iter().any(|e| &e.episode_id == *id))
        {
            return Err(EnvError::Format {
                path: episodes.to_path_buf(),
                record: format!("episode {id}"),
                message: "the dense ground truth names an episode this file does not have".into(),
            });
        }
        Ok(Self {
            source: episodes.to_path_buf(),
            episodes: list,
            truth,
        })
    }

    /// A dataset's files of a split in a data directory ([`VlnceDataset::episodes_file`],
    /// with its dense ground truth when there is one).
    pub fn open(data_dir: &Path, dataset: VlnceDataset, split: &str) -> Result<Self> {
        let episodes = dataset.episodes_file(data_dir, split);
        if !episodes.exists() {
            return Err(EnvError::Config(format!(
                "{} {split}: no episode file {} (VLN-CE's {} release, or a dataset from spatialnav generate)",
                dataset.name(),
                episodes.display(),
                dataset.release()
            )));
        }
        let truth = dataset.truth_file(data_dir, split);
        Self::read(&episodes, truth.exists().then_some(truth.as_path()))
    }
}

/// VLN-CE's two datasets, as their releases lay out their files under a data directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VlnceDataset {
    /// R2R-CE: `r2r_ce/R2R_VLNCE_v1-3/<split>/<split>.json.gz`, the dense ground truth in
    /// `r2r_ce/R2R_VLNCE_v1-3_preprocessed/<split>/<split>_gt.json.gz`.
    R2rCe,
    /// RxR-CE (the guide role): `rxr_ce/RxR_VLNCE_v0/<split>/<split>_guide.json.gz` and
    /// `<split>_guide_gt.json.gz` beside it.
    RxrCe,
}

impl VlnceDataset {
    /// Its name (`R2R-CE`, `RxR-CE`).
    pub fn name(self) -> &'static str {
        match self {
            Self::R2rCe => "R2R-CE",
            Self::RxrCe => "RxR-CE",
        }
    }

    /// The release folder its files come in.
    pub fn release(self) -> &'static str {
        match self {
            Self::R2rCe => "R2R_VLNCE_v1-3",
            Self::RxrCe => "RxR_VLNCE_v0",
        }
    }

    /// The episode file of `split`.
    pub fn episodes_file(self, data_dir: &Path, split: &str) -> PathBuf {
        match self {
            Self::R2rCe => data_dir.join(format!("r2r_ce/R2R_VLNCE_v1-3/{split}/{split}.json.gz")),
            Self::RxrCe => {
                data_dir.join(format!("rxr_ce/RxR_VLNCE_v0/{split}/{split}_guide.json.gz"))
            }
        }
    }

    /// The dense ground-truth file of `split`.
    pub fn truth_file(self, data_dir: &Path, split: &str) -> PathBuf {
        match self {
            Self::R2rCe => data_dir.join(format!(
                "r2r_ce/R2R_VLNCE_v1-3_preprocessed/{split}/{split}_gt.json.gz"
            )),
            Self::RxrCe => data_dir.join(format!(
                "rxr_ce/RxR_VLNCE_v0/{split}/{split}_guide_gt.json.gz"
            )),
        }
    }
}

/// The habitat rotation `[x, y, z, w]` of a MatterSim heading (the inverse of
/// [`heading_of_rotation`]).
pub fn rotation_of_heading(heading: f64) -> [f64; 4] {
    let yaw = -heading;
    [0.0, (yaw / 2.0).sin(), 0.0, (yaw / 2.0).cos()]
}

/// Writes episodes and their dense ground truth as `dataset`'s files of `split` under `dir`
/// (habitat frame, gzipped; see [`VlnceDataset`]); returns the two paths.
pub fn write_split(
    dir: &Path,
    dataset: VlnceDataset,
    split: &str,
    episodes: &[ContinuousEpisode],
    truth: &BTreeMap<String, DenseTruth>,
) -> Result<Vec<PathBuf>> {
    use serde_json::json;
    use std::io::Write;
    let h = |p: &[f64; 3]| world_to_habitat(*p);
    let list: Vec<Value> = episodes
        .iter()
        .map(|e| {
            let mut instruction = json!({"instruction_text": e.instruction});
            if let Some(language) = &e.language {
                instruction["language"] = json!(language);
            }
            json!({
                "episode_id": e.episode_id,
                "trajectory_id": e.trajectory_id,
                "scene_id": format!("spatialnav/{0}/{0}.glb", e.scan),
                "start_position": h(&e.start),
                "start_rotation": rotation_of_heading(e.heading),
                "info": {"geodesic_distance": e.geodesic_distance},
                "goals": [{"position": h(&e.goal), "radius": e.goal_radius}],
                "instruction": instruction,
                "reference_path": e.reference_path.iter().map(h).collect::<Vec<_>>(),
            })
        })
        .collect();
    let gt: serde_json::Map<String, Value> = truth
        .iter()
        .map(|(id, t)| {
            (
                id.clone(),
                json!({
                    "locations": t.locations.iter().map(h).collect::<Vec<_>>(),
                    "actions": t.actions,
                    "forward_steps": t.forward_steps,
                }),
            )
        })
        .collect();
    let files = [
        (dataset.episodes_file(dir, split), json!({"episodes": list})),
        (dataset.truth_file(dir, split), Value::Object(gt)),
    ];
    let mut written = Vec::new();
    for (path, value) in files {
        let io = |source| EnvError::Io {
            path: path.clone(),
            source,
        };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let file = std::fs::File::create(&path).map_err(io)?;
        let mut gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
        gz.write_all(value.to_string().as_bytes()).map_err(io)?;
        gz.finish().map_err(io)?;
        written.push(path);
    }
    Ok(written)
}
