//! Synthetic episodes on procedural houses: paths, instructions and datasets in the real
//! R2R, REVERIE and RxR formats.
//!
//! [`house_episodes`] samples paths on one scene ([`paths`]), writes instructions for them
//! from the ground truth ([`instructions`]) and packs them into records ([`records`]) that the
//! loaders of this crate ([`EpisodeSet::read_r2r`](crate::EpisodeSet::read_r2r),
//! [`EpisodeSet::read_reverie`](crate::EpisodeSet::read_reverie)) read back. Every instruction
//! keeps the structured list of what it mentions, which
//! [`check_faithful`] verifies against the scene. Everything is
//! deterministic: the same scene, sightings, counts and seed give byte-identical JSON.
//!
//! [`house_dataset`] writes whole datasets of procedural houses with these episodes (and the
//! houses' meshes, clouds and plans) in the layout the loaders read, and builds the built-in
//! world from them in memory.
//!
//! The sightings (`visible`) are, for each viewpoint of the scene's graph, the objects its
//! rays hit and how often, as the pre-exploration computes them; an object counts as seen
//! with [`MIN_HITS`](visibility::MIN_HITS) hits or more.
//!
//! Scan ids must not contain `_`: REVERIE's visible-object keys are `<scan>_<viewpoint>` and
//! readers split them at the first `_`.

pub mod faithfulness;
pub mod house_dataset;
pub mod instructions;
pub mod paths;
pub mod records;
pub mod relations;
pub mod route;
pub mod visibility;

#[cfg(test)]
mod fixture;

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use spatialnav_scenes::Scene;

pub use faithfulness::check_faithful;
pub use instructions::{GeneratedInstruction, Mention};
pub use paths::SampledPath;
pub use records::{BBoxObject, R2rRecord, ReverieRecord, ReverieVisible, RxrRecord};

use crate::error::Result;

/// How many paths of each kind to sample in one house (fewer come back when the house cannot
/// supply them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct EpisodeCounts {
    /// R2R paths (three instructions each).
    pub r2r: usize,
    /// REVERIE paths (one target object each, three short and three long instructions).
    pub reverie: usize,
    /// RxR paths (one instruction each).
    pub rxr: usize,
}

/// Where a record came from: its path as viewpoint indices and its instructions with their
/// mentions (for checking them against the scene).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeSource {
    /// Viewpoint indices of the scene's graph, start first.
    pub path: Vec<usize>,
    /// The start heading.
    pub heading: f64,
    /// The target object (REVERIE).
    pub target: Option<u32>,
    /// The record's instructions, in record order (`instructions`, or the RxR `instruction`).
    pub instructions: Vec<GeneratedInstruction>,
    /// REVERIE's long instructions (`instructions_l`); empty otherwise.
    pub long_instructions: Vec<GeneratedInstruction>,
}

/// The synthetic episodes of one house.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct HouseEpisodes {
    /// R2R records.
    pub r2r: Vec<R2rRecord>,
    /// REVERIE records.
    pub reverie: Vec<ReverieRecord>,
    /// REVERIE's visible-object entries of every viewpoint of the house.
    pub reverie_visible: ReverieVisible,
    /// RxR guide records.
    pub rxr: Vec<RxrRecord>,
    /// The source of each R2R record, same order.
    pub r2r_sources: Vec<EpisodeSource>,
    /// The source of each REVERIE record, same order.
    pub reverie_sources: Vec<EpisodeSource>,
    /// The source of each RxR record, same order.
    pub rxr_sources: Vec<EpisodeSource>,
    /// The first path id not used (to continue numbering in the next house).
    pub next_path_id: u64,
}

/// The files [`HouseEpisodes::write`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DatasetFiles {
    /// `R2R_<split>.json`.
    pub r2r: PathBuf,
    /// `REVERIE_<split>.json`.
    pub reverie: PathBuf,
    /// `BBox_<split>_scans.json` (merged visible objects).
    pub reverie_visible: PathBuf,
    /// `rxr_<split>_guide.jsonl`.
    pub rxr: PathBuf,
}

impl HouseEpisodes {
    /// Appends another house's episodes (path ids are kept as they are; number houses with
    /// [`HouseEpisodes::next_path_id`]).
    pub fn extend(&mut self, other: HouseEpisodes) {
        self.r2r.extend(other.r2r);
        self.reverie.extend(other.reverie);
        self.reverie_visible.extend(other.reverie_visible);
        self.rxr.extend(other.rxr);
        self.r2r_sources.extend(other.r2r_sources);
        self.reverie_sources.extend(other.reverie_sources);
        self.rxr_sources.extend(other.rxr_sources);
        self.next_path_id = self.next_path_id.max(other.next_path_id);
    }

    /// Writes the records into a folder under the names the loaders look for
    /// ([`EpisodeSet::open`](crate::EpisodeSet::open) reads them from there), setting every
    /// RxR record's `split`.
    pub fn write(&self, dir: &Path, split: &str) -> Result<DatasetFiles> {
        let files = DatasetFiles {
            r2r: dir.join(format!("R2R_{split}.json")),
            reverie: dir.join(format!("REVERIE_{split}.json")),
            reverie_visible: dir.join(format!("BBox_{split}_scans.json")),
            rxr: dir.join(format!("rxr_{split}_guide.jsonl")),
        };
        records::write_json(&files.r2r, &self.r2r)?;
        records::write_json(&files.reverie, &self.reverie)?;
        records::write_json(&files.reverie_visible, &self.reverie_visible)?;
        let rxr: Vec<RxrRecord> = self
            .rxr
            .iter()
            .map(|r| RxrRecord {
                split: split.to_string(),
                ..r.clone()
            })
            .collect();
        records::write_jsonl(&files.rxr, &rxr)?;
        Ok(files)
    }
}

/// The split written into RxR records by [`house_episodes`] (synthetic data trains).
pub const DEFAULT_RXR_SPLIT: &str = "train";

/// A generator for one purpose (`stream`) of one seed, independent of the others, so that
/// asking for more paths of one kind does not change the paths of another.
fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Samples paths, writes instructions and builds the records of one house.
///
/// Path ids run from `first_path_id`: the R2R records first, then REVERIE, then RxR (whose
/// instruction ids equal their path ids). Each kind has its own random stream, so the R2R
/// records of a seed do not depend on how many REVERIE or RxR paths are asked for. A house
/// that cannot supply the counts gives fewer records (see [`paths`]).
pub fn house_episodes(
    scene: &Scene,
    visible: &[Vec<(u32, usize)>],
    counts: EpisodeCounts,
    seed: u64,
    first_path_id: u64,
) -> HouseEpisodes {
    let graph = &scene.graph;
    let scan = scene.id().to_string();
    let ids = |path: &[usize]| -> Vec<String> {
        path.iter()
            .map(|&v| graph.viewpoint(v).id.clone())
            .collect()
    };
    let texts = |ins: &[GeneratedInstruction]| ins.iter().map(|i| i.text.clone()).collect();
    let mut out = HouseEpisodes {
        next_path_id: first_path_id,
        ..HouseEpisodes::default()
    };

    let mut rng = rng_for(seed, 1);
    for p in paths::sample_r2r(scene, counts.r2r, &mut rng) {
        let ins =
            instructions::r2r_instructions(scene, visible, &p.viewpoints, p.heading, 3, &mut rng);
        out.r2r.push(R2rRecord {
            distance: records::round_to(p.length(graph), 2),
            scan: scan.clone(),
            path_id: out.next_path_id,
            path: ids(&p.viewpoints),
            heading: p.heading,
            instructions: texts(&ins),
        });
        out.r2r_sources.push(EpisodeSource {
            path: p.viewpoints,
            heading: p.heading,
            target: None,
            instructions: ins,
            long_instructions: Vec::new(),
        });
        out.next_path_id += 1;
    }

    let mut rng = rng_for(seed, 2);
    let reverie_paths = paths::sample_reverie(scene, visible, counts.reverie, &mut rng);
    if !reverie_paths.is_empty() {
        out.reverie_visible = records::reverie_visible(scene, visible);
    }
    for (ix, op) in reverie_paths.into_iter().enumerate() {
        let p = op.path;
        let short = instructions::reverie_instructions(
            scene,
            visible,
            &p.viewpoints,
            p.heading,
            op.object,
            3,
            &mut rng,
        );
        let long = instructions::reverie_long_instructions(
            scene,
            visible,
            &p.viewpoints,
            p.heading,
            op.object,
            3,
            &mut rng,
        );
        let path_id = out.next_path_id;
        out.reverie.push(ReverieRecord {
            distance: records::round_to(p.length(graph), 2),
            ix: ix as u64,
            scan: scan.clone(),
            heading: p.heading,
            instructions_l: texts(&long),
            path_id,
            obj_id: op.object,
            path: ids(&p.viewpoints),
            id: format!("{path_id}_{}", op.object),
            instructions: texts(&short),
        });
        out.reverie_sources.push(EpisodeSource {
            path: p.viewpoints,
            heading: p.heading,
            target: Some(op.object),
            instructions: short,
            long_instructions: long,
        });
        out.next_path_id += 1;
    }

    let mut rng = rng_for(seed, 3);
    for p in paths::sample_rxr(scene, counts.rxr, &mut rng) {
        let ins = instructions::rxr_instruction(scene, visible, &p.viewpoints, p.heading, &mut rng);
        let path_id = out.next_path_id;
        out.rxr.push(RxrRecord {
            instruction_id: path_id,
            path_id,
            split: DEFAULT_RXR_SPLIT.to_string(),
            scan: scan.clone(),
            path: ids(&p.viewpoints),
            heading: p.heading,
            instruction: ins.text.clone(),
            language: "en-US".to_string(),
            annotator_id: 0,
            edit_distance: 0.0,
        });
        out.rxr_sources.push(EpisodeSource {
            path: p.viewpoints,
            heading: p.heading,
            target: None,
            instructions: vec![ins],
            long_instructions: Vec::new(),
        });
        out.next_path_id += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn house_episodes_are_deterministic_and_independent_per_kind() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        let counts = EpisodeCounts {
            r2r: 5,
            reverie: 4,
            rxr: 3,
        };
        let a = house_episodes(&scene, &visible, counts, 11, 100);
        let b = house_episodes(&scene, &visible, counts, 11, 100);
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        assert_eq!((a.r2r.len(), a.reverie.len(), a.rxr.len()), (5, 4, 3));
        assert_eq!(a.next_path_id, 112);
        assert_eq!(a.reverie[0].path_id, 105);
        let more = house_episodes(
            &scene,
            &visible,
            EpisodeCounts {
                reverie: 9,
                ..counts
            },
            11,
            100,
        );
        assert_eq!(more.r2r, a.r2r);
        let other = house_episodes(&scene, &visible, counts, 12, 100);
        assert_ne!(other.r2r, a.r2r);
    }
}
