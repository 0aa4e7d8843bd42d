//! Episodes of the discrete tasks, read from their own JSON formats.
//!
//! - R2R: one record per path (`distance, scan, path_id, path, heading, instructions[3]`), one
//!   episode per instruction with `instr_id = "<path_id>_<k>"`.
//! - REVERIE v1: one record per path and object (`id = "<path_id>_<objId>"`), one episode per
//!   instruction with `instr_id = "<id>_<k>"`; the target object's goal viewpoints are the
//!   viewpoints from which it is visible, read from the per-viewpoint visible-object files.
//!
//! The start pose is `path[0]` with the record's `heading` and elevation 0.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde_json::Value;
use spatialnav_scenes::data_dir::first_existing;
use spatialnav_scenes::NavGraphSet;

use spatialnav_scenes::sources::reverie_bbox::Sightings;

use crate::error::{read_json, EnvError, Result};
use crate::task::record::{top_array, Record};

/// The discrete tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Task {
    /// Room-to-Room: follow an instruction to a goal viewpoint.
    R2r,
    /// REVERIE: reach a place from which a described object is visible, and name the object.
    Reverie,
}

impl Task {
    /// The task's name on the command line (`r2r`, `reverie`).
    pub fn name(self) -> &'static str {
        match self {
            Task::R2r => "r2r",
            Task::Reverie => "reverie",
        }
    }

    /// Parses a task name (case-insensitive).
    pub fn parse(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "r2r" => Ok(Task::R2r),
            "reverie" => Ok(Task::Reverie),
            other => Err(EnvError::Config(format!(
                "unknown task {other:?}: expected r2r or reverie"
            ))),
        }
    }
}

/// An object an episode must find (REVERIE).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectGoal {
    /// The object id within its scan (`objId`).
    pub obj_id: String,
    /// The viewpoints from which the object is visible: the episode's goal viewpoints.
    pub viewpoints: Vec<String>,
}

/// One instruction to follow from a start pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The task the episode belongs to.
    pub task: Task,
    /// The id under which predictions are scored (`<path_id>_<k>`, or `<id>_<k>` for REVERIE).
    pub instr_id: String,
    /// The id of the record the episode came from (`path_id`, or `id` for REVERIE).
    pub path_id: String,
    /// The scan (house) id.
    pub scan: String,
    /// The reference path, start first.
    pub path: Vec<String>,
    /// The start heading in radians (0 = +y, clockwise positive).
    pub heading: f64,
    /// The natural-language instruction.
    pub instruction: String,
    /// The `distance` field of the record: the reference path's length.
    pub distance: f64,
    /// The target object, for REVERIE.
    pub target: Option<ObjectGoal>,
}

impl Episode {
    /// The start viewpoint.
    pub fn start(&self) -> &str {
        &self.path[0]
    }

    /// The viewpoints that end the episode successfully: the last reference viewpoint for R2R,
    /// the viewpoints that see the target for REVERIE.
    pub fn goal_viewpoints(&self) -> Vec<&str> {
        match &self.target {
            Some(goal) => goal.viewpoints.iter().map(String::as_str).collect(),
            None => vec![self.path.last().expect("paths are non-empty").as_str()],
        }
    }
}

/// An object visible from a viewpoint (REVERIE's per-viewpoint object lists).
#[derive(Debug, Clone, PartialEq)]
pub struct VisibleObject {
    /// The object id within its scan.
    pub obj_id: String,
    /// The object's name as an agent reads it: the annotated one with Matterport3D's `#`
    /// word separators as spaces (`ceiling light`, not the file's `ceiling#light`).
    pub name: String,
}

/// For each scan and viewpoint, the objects visible from it.
#[derive(Debug, Clone, Default)]
pub struct VisibleObjects {
    /// `(scan, viewpoint)` → objects, sorted by object id.
    by_viewpoint: HashMap<(String, String), Vec<VisibleObject>>,
    /// `(scan, objId)` → viewpoints that see it (a non-empty `visible_pos`), sorted.
    by_object: HashMap<(String, String), Vec<String>>,
}

impl VisibleObjects {
    /// Reads REVERIE visible-object lists: either one merged JSON file, or a folder of
    /// per-viewpoint files (`<scan>_<viewpoint>.json`, as in REVERIE's `BBoxes_v2`), through
    /// the one reader of that format ([`Sightings`]).
    pub fn read(path: &Path) -> Result<Self> {
        Ok(Self::from_sightings(&Sightings::read(path)?))
    }

    /// Builds the lists from one merged REVERIE object (`<scan>_<viewpoint>` → entries) already
    /// parsed (`path` names its source in errors).
    pub fn from_json(path: &Path, value: &Value) -> Result<Self> {
        Ok(Self::from_sightings(&Sightings::from_value(path, value)?))
    }

    /// The lists of every viewpoint, and the viewpoints that see each object. REVERIE's
    /// evaluator (and VLN-DUET's obj2vps) count a viewpoint as seeing an object only when it
    /// lists a view of it (a non-empty `visible_pos`); about a quarter of the listed objects
    /// have none.
    pub fn from_sightings(sightings: &Sightings) -> Self {
        let mut out = Self::default();
        for (scan, objects) in &sightings.scans {
            for o in objects.values() {
                for s in &o.sightings {
                    out.by_viewpoint
                        .entry((scan.clone(), s.viewpoint.clone()))
                        .or_default()
                        .push(VisibleObject {
                            obj_id: o.id.clone(),
                            name: o.name.clone(),
                        });
                    if !s.views.is_empty() {
                        out.by_object
                            .entry((scan.clone(), o.id.clone()))
                            .or_default()
                            .push(s.viewpoint.clone());
                    }
                }
            }
        }
        for list in out.by_viewpoint.values_mut() {
            list.sort_by(|a, b| natural(&a.obj_id).cmp(&natural(&b.obj_id)));
        }
        for list in out.by_object.values_mut() {
            list.sort();
        }
        out
    }

    /// The objects visible from a viewpoint (empty when none are listed).
    pub fn at(&self, scan: &str, viewpoint: &str) -> &[VisibleObject] {
        self.by_viewpoint
            .get(&(scan.to_string(), viewpoint.to_string()))
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }

    /// The viewpoints from which an object is visible (empty when none are listed).
    pub fn viewpoints_of(&self, scan: &str, obj_id: &str) -> &[String] {
        self.by_object
            .get(&(scan.to_string(), obj_id.to_string()))
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }

    /// The largest number of objects visible from one viewpoint.
    pub fn max_per_viewpoint(&self) -> usize {
        self.by_viewpoint.values().map(Vec::len).max().unwrap_or(0)
    }

    /// Whether no object is listed at all.
    pub fn is_empty(&self) -> bool {
        self.by_viewpoint.is_empty()
    }
}

/// Orders numeric ids by value and others as text.
fn natural(id: &str) -> (u64, &str) {
    (id.parse().unwrap_or(u64::MAX), id)
}

/// The episodes of one task and split, with what scoring them needs.
#[derive(Debug, Clone)]
pub struct EpisodeSet {
    /// The task.
    pub task: Task,
    /// The split name (`val_unseen`, …).
    pub split: String,
    /// The file the episodes were read from.
    pub source: PathBuf,
    /// The episodes, in file order (records, then instructions).
    pub episodes: Vec<Episode>,
    /// REVERIE's visible objects (empty for R2R).
    pub visible: Arc<VisibleObjects>,
    by_instr: HashMap<String, usize>,
}

impl EpisodeSet {
    /// Builds a set from episodes (ids must be unique).
    pub fn new(
        task: Task,
        split: impl Into<String>,
        source: PathBuf,
        episodes: Vec<Episode>,
        visible: Arc<VisibleObjects>,
    ) -> Result<Self> {
        let mut by_instr = HashMap::with_capacity(episodes.len());
        for (i, e) in episodes.iter().enumerate() {
            if by_instr.insert(e.instr_id.clone(), i).is_some() {
                return Err(EnvError::Format {
                    path: source.clone(),
                    record: format!("instr_id {}", e.instr_id),
                    message: "the same instr_id comes from two records".into(),
                });
            }
        }
        Ok(Self {
            task,
            split: split.into(),
            source,
            episodes,
            visible,
            by_instr,
        })
    }

    /// Reads the episodes of a task and split from a data directory (`r2r/R2R_<split>.json`,
    /// `reverie/REVERIE_<split>.json` with `reverie/BBox_<split>_scans.json` or `reverie/BBoxes_v2/`).
    pub fn open(data_dir: &Path, task: Task, split: &str) -> Result<Self> {
        let path = Self::episode_file(data_dir, task, split)?;
        match task {
            Task::R2r => Self::read_r2r(&path, split),
            Task::Reverie => {
                let bbox = spatialnav_scenes::sources::reverie_bbox::box_file(data_dir, split)
                    .map_err(|e| {
                        EnvError::Config(format!("REVERIE {split}: no visible-object lists: {e}"))
                    })?;
                let visible = Arc::new(VisibleObjects::read(&bbox)?);
                Self::read_reverie(&path, split, visible)
            }
        }
    }

    /// The splits whose episode files a data directory holds (`<PREFIX>_<split>.json` in the
    /// task's folder or at the top), sorted.
    pub fn splits(data_dir: &Path, task: Task) -> Vec<String> {
        let (folder, prefix) = Self::episode_file_stem(task);
        let mut splits: Vec<String> = [data_dir.join(folder), data_dir.to_path_buf()]
            .iter()
            .filter_map(|d| std::fs::read_dir(d).ok())
            .flatten()
            .filter_map(|entry| {
                let name = entry.ok()?.file_name().into_string().ok()?;
                let split = name.strip_prefix(prefix)?.strip_prefix('_')?;
                Some(split.strip_suffix(".json")?.to_string())
            })
            .filter(|s| !s.is_empty())
            .collect();
        splits.sort();
        splits.dedup();
        splits
    }

    /// The folder and file prefix of a task's episode files (`r2r/R2R_<split>.json`).
    fn episode_file_stem(task: Task) -> (&'static str, &'static str) {
        match task {
            Task::R2r => ("r2r", "R2R"),
            Task::Reverie => ("reverie", "REVERIE"),
        }
    }

    /// The episode file of a split (`r2r/R2R_<split>.json`, else `R2R_<split>.json`); fails
    /// with the splits the directory has when there is neither.
    fn episode_file(data_dir: &Path, task: Task, split: &str) -> Result<PathBuf> {
        let (folder, prefix) = Self::episode_file_stem(task);
        let file = format!("{prefix}_{split}.json");
        let path = first_existing(data_dir, &[format!("{folder}/{file}"), file.clone()]);
        if path.exists() {
            return Ok(path);
        }
        if !data_dir.is_dir() {
            // Not a split missing from a folder: there is no folder.
            return Err(EnvError::Config(format!(
                "the data directory {} does not exist (or is not a folder)",
                data_dir.display()
            )));
        }
        Err(EnvError::UnknownSplit {
            task: prefix.to_string(),
            split: split.to_string(),
            dir: data_dir.to_path_buf(),
            expected: format!("{folder}/{file}"),
            available: Self::splits(data_dir, task),
        })
    }

    /// Reads an R2R file.
    pub fn read_r2r(path: &Path, split: &str) -> Result<Self> {
        Self::from_r2r_json(path, &read_json(path)?, split)
    }

    /// Builds a set from R2R records already parsed (`path` names their source in errors).
    pub fn from_r2r_json(path: &Path, value: &Value, split: &str) -> Result<Self> {
        let items = top_array(path, value, "R2R path records")?;
        let mut episodes = Vec::new();
        for (i, item) in items.iter().enumerate() {
            let r = Record::new(path, i, item)?;
            let path_id = r.id("path_id")?;
            let r = r.named("path_id", &path_id);
            let (scan, route, heading, distance, instructions) = common_fields(&r)?;
            for (k, instruction) in instructions.into_iter().enumerate() {
                episodes.push(Episode {
                    task: Task::R2r,
                    instr_id: format!("{path_id}_{k}"),
                    path_id: path_id.clone(),
                    scan: scan.clone(),
                    path: route.clone(),
                    heading,
                    instruction,
                    distance,
                    target: None,
                });
            }
        }
        Self::new(
            Task::R2r,
            split,
            path.to_path_buf(),
            episodes,
            Arc::default(),
        )
    }

    /// Reads a REVERIE v1 file; goal viewpoints come from `visible`.
    pub fn read_reverie(path: &Path, split: &str, visible: Arc<VisibleObjects>) -> Result<Self> {
        Self::from_reverie_json(path, &read_json(path)?, split, visible)
    }

    /// Builds a set from REVERIE records already parsed (`path` names their source in errors).
    pub fn from_reverie_json(
        path: &Path,
        value: &Value,
        split: &str,
        visible: Arc<VisibleObjects>,
    ) -> Result<Self> {
        let items = top_array(path, value, "REVERIE records")?;
        let mut episodes = Vec::new();
        for (i, item) in items.iter().enumerate() {
            let r = Record::new(path, i, item)?;
            let id = r.id("id")?;
            let r = r.named("id", &id);
            let (scan, route, heading, distance, instructions) = common_fields(&r)?;
            let obj_id = r.id("objId")?;
            let viewpoints = visible.viewpoints_of(&scan, &obj_id).to_vec();
            if viewpoints.is_empty() {
                return Err(r.error(format!(
                    "objId {obj_id}: no viewpoint of scan {scan} sees this object in the visible-object lists"
                )));
            }
            for (k, instruction) in instructions.into_iter().enumerate() {
                episodes.push(Episode {
                    task: Task::Reverie,
                    instr_id: format!("{id}_{k}"),
                    path_id: id.clone(),
                    scan: scan.clone(),
                    path: route.clone(),
                    heading,
                    instruction,
                    distance,
                    target: Some(ObjectGoal {
                        obj_id: obj_id.clone(),
                        viewpoints: viewpoints.clone(),
                    }),
                });
            }
        }
        Self::new(Task::Reverie, split, path.to_path_buf(), episodes, visible)
    }

    /// The episode with an instr_id.
    pub fn get(&self, instr_id: &str) -> Option<&Episode> {
        self.index_of(instr_id).map(|i| &self.episodes[i])
    }

    /// The position of the episode with an instr_id in [`EpisodeSet::episodes`].
    pub fn index_of(&self, instr_id: &str) -> Option<usize> {
        self.by_instr.get(instr_id).copied()
    }

    /// The number of episodes.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Whether there is no episode.
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// The scans the episodes use, sorted.
    pub fn scans(&self) -> Vec<String> {
        let set: BTreeMap<&str, ()> = self
            .episodes
            .iter()
            .map(|e| (e.scan.as_str(), ()))
            .collect();
        set.into_keys().map(str::to_string).collect()
    }

    /// Checks that every scan exists and every path viewpoint (and goal viewpoint) is a viewpoint
    /// of its scan's graph, and that consecutive path viewpoints are joined by an edge.
    pub fn validate(&self, graphs: &NavGraphSet) -> Result<()> {
        for e in &self.episodes {
            let err = |message: String| EnvError::Format {
                path: self.source.clone(),
                record: format!("instr_id {}", e.instr_id),
                message,
            };
            let g = graphs.get(&e.scan).map_err(|x| err(x.to_string()))?;
            for (k, vp) in e.path.iter().enumerate() {
                g.require(vp)
                    .map_err(|x| err(format!("field \"path\"[{k}]: {x}")))?;
            }
            for w in e.path.windows(2) {
                let (a, b) = (g.require(&w[0])?, g.require(&w[1])?);
                if a != b && !g.is_edge(a, b) {
                    return Err(err(format!(
                        "field \"path\": {} → {} is not an edge of the navigation graph",
                        w[0], w[1]
                    )));
                }
            }
            if let Some(t) = &e.target {
                for vp in &t.viewpoints {
                    g.require(vp)
                        .map_err(|x| err(format!("goal viewpoint of object {}: {x}", t.obj_id)))?;
                }
            }
        }
        Ok(())
    }
}

type CommonFields = (String, Vec<String>, f64, f64, Vec<String>);

fn common_fields(r: &Record) -> Result<CommonFields> {
    let scan = r.str("scan")?.to_string();
    let route = r.str_array("path")?;
    let heading = r.f64("heading")?;
    let distance = r.f64("distance")?;
    let instructions = r.str_array("instructions")?;
    Ok((scan, route, heading, distance, instructions))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn a_missing_split_names_the_splits_the_directory_has() {
        let dir = std::env::temp_dir().join(format!("spatialnav-splits-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("r2r")).unwrap();
        write(&dir.join("r2r"), "R2R_train.json", "[]");
        write(&dir.join("r2r"), "R2R_val_unseen.json", "[]");
        write(&dir, "R2R_val_seen.json", "[]");
        write(&dir.join("r2r"), "notes.txt", "");
        let e = EpisodeSet::open(&dir, Task::R2r, "val_unsen").unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("r2r/R2R_val_unsen.json")
                && text.ends_with("the splits there are train, val_seen, val_unseen"),
            "{text}"
        );
        let none = EpisodeSet::open(&dir, Task::Reverie, "val_unseen").unwrap_err();
        assert!(
            none.to_string().contains("no episode file at all"),
            "{none}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn r2r_episodes_get_one_id_per_instruction() {
        let dir = std::env::temp_dir().join(format!("spatialnav-ep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = write(
            &dir,
            "R2R_x.json",
            r#"[{"distance":1.5,"scan":"s","path_id":7,"path":["a","b"],"heading":0.5,"instructions":["go","walk"]}]"#,
        );
        let set = EpisodeSet::read_r2r(&p, "x").unwrap();
        assert_eq!(set.len(), 2);
        assert_eq!(set.get("7_1").unwrap().instruction, "walk");
        assert_eq!(set.get("7_0").unwrap().goal_viewpoints(), vec!["b"]);
    }

    #[test]
    fn malformed_r2r_names_record_and_field() {
        let dir = std::env::temp_dir().join(format!("spatialnav-ep-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = write(
            &dir,
            "R2R_bad.json",
            r#"[{"distance":1.5,"scan":"s","path_id":7,"path":"a","heading":0.5,"instructions":["go"]}]"#,
        );
        let e = EpisodeSet::read_r2r(&p, "bad").unwrap_err().to_string();
        assert!(
            e.contains("record 0 (path_id 7)") && e.contains("\"path\""),
            "{e}"
        );
        let p = write(&dir, "R2R_bad2.json", r#"[{"scan":"s","path_id":7}]"#);
        let e = EpisodeSet::read_r2r(&p, "bad2").unwrap_err().to_string();
        assert!(e.contains("missing field \"path\""), "{e}");
        let p = write(&dir, "R2R_bad3.json", r#"{"a":1}"#);
        let e = EpisodeSet::read_r2r(&p, "bad3").unwrap_err().to_string();
        assert!(e.contains("top level"), "{e}");
    }

    #[test]
    fn visible_objects_are_named_with_spaces_not_matterports_hashes() {
        let file = serde_json::json!({
            "s_vp1": {"vp1": {"3": {"name": "ceiling#light", "visible_pos": [12], "bbox2d": [[0, 0, 4, 4]]}}}
        });
        let visible = VisibleObjects::from_json(Path::new("BBox.json"), &file).unwrap();
        let names: Vec<&str> = visible
            .at("s", "vp1")
            .iter()
            .map(|o| o.name.as_str())
            .collect();
        assert_eq!(names, ["ceiling light"]);
    }
}
