//! A task split ready to simulate: its episodes with the graphs of their scans loaded,
//! validated and with shortest paths computed once.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use spatialnav_scenes::{NavGraph, NavGraphSet};

use crate::discrete::sim::{DiscreteConfig, DiscreteSim};
use crate::error::{EnvError, Result};
use crate::task::episode::{Episode, EpisodeSet, Task, VisibleObjects};

/// Episodes and graphs of one split, shared by every simulator that runs them.
#[derive(Debug)]
pub struct DiscreteWorld {
    set: EpisodeSet,
    episodes: Vec<Arc<Episode>>,
    graphs: HashMap<String, Arc<NavGraph>>,
    config: DiscreteConfig,
}

impl DiscreteWorld {
    /// Loads a task split from a data directory, reads the graphs of its scans, validates every
    /// episode against them and computes their shortest paths.
    pub fn open(data_dir: &Path, task: Task, split: &str, config: DiscreteConfig) -> Result<Self> {
        let set = EpisodeSet::open(data_dir, task, split)?;
        let graphs = NavGraphSet::in_data_dir(data_dir);
        Self::new(set, &graphs, config)
    }

    /// Builds a world from episodes and a graph set (graphs are read as needed).
    pub fn new(set: EpisodeSet, graphs: &NavGraphSet, config: DiscreteConfig) -> Result<Self> {
        if config.max_steps == 0 {
            return Err(EnvError::Config("max_steps must be at least 1".into()));
        }
        if set.is_empty() {
            return Err(EnvError::Config(format!(
                "{}: the split has no episode",
                set.source.display()
            )));
        }
        let scans = set.scans();
        let loaded = graphs.load(&scans)?;
        set.validate(graphs)?;
        let graphs = scans.into_iter().zip(loaded).collect();
        let episodes = set.episodes.iter().cloned().map(Arc::new).collect();
        Ok(Self {
            set,
            episodes,
            graphs,
            config,
        })
    }

    /// The task.
    pub fn task(&self) -> Task {
        self.set.task
    }

    /// The episode set.
    pub fn episode_set(&self) -> &EpisodeSet {
        &self.set
    }

    /// The episodes, in file order.
    pub fn episodes(&self) -> &[Arc<Episode>] {
        &self.episodes
    }

    /// The number of episodes.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Whether there is no episode (never true for a world that was built).
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// The index of an episode by instr_id.
    pub fn index_of(&self, instr_id: &str) -> Option<usize> {
        // `episodes` is `set.episodes` in the same order, so the set's id map serves both.
        self.set.index_of(instr_id)
    }

    /// The graph of a scan of this split.
    pub fn graph(&self, scan: &str) -> Option<&Arc<NavGraph>> {
        self.graphs.get(scan)
    }

    /// The visible-object lists (REVERIE).
    pub fn visible(&self) -> &Arc<VisibleObjects> {
        &self.set.visible
    }

    /// The simulator configuration.
    pub fn config(&self) -> DiscreteConfig {
        self.config
    }

    /// The largest number of candidates any viewpoint of the split's scans offers.
    pub fn max_degree(&self) -> usize {
        self.graphs
            .values()
            .map(|g| g.max_degree())
            .max()
            .unwrap_or(0)
    }

    /// The largest number of objects visible from one viewpoint (0 for R2R).
    pub fn max_visible_objects(&self) -> usize {
        self.set.visible.max_per_viewpoint()
    }

    /// Scores leaderboard predictions against this world's episodes with the official
    /// metrics, as [`crate::evaluate`] does for files: this also serves the built-in houses,
    /// which have no file.
    pub fn evaluate(
        &self,
        predictions: &crate::PredictionSet,
        options: &crate::EvalOptions,
    ) -> Result<crate::EvalReport> {
        let graphs = NavGraphSet::new(self.set.source.clone());
        for graph in self.graphs.values() {
            graphs.insert(graph.clone());
        }
        crate::evaluate(&self.set, &graphs, predictions, options)
    }

    /// A simulator at the start of episode `index`.
    pub fn start(&self, index: usize) -> Result<DiscreteSim> {
        let episode = self.episodes.get(index).ok_or_else(|| {
            EnvError::Config(format!(
                "episode index {index} out of range ({} episodes)",
                self.len()
            ))
        })?;
        let graph = self.graphs[&episode.scan].clone();
        DiscreteSim::new(
            graph,
            episode.clone(),
            self.set.visible.clone(),
            self.config,
        )
    }
}
