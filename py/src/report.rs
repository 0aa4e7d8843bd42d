//! What a report of a run reads from Rust: the plans of a scan with an episode's paths on them
//! ([`EpisodeMaps`], over `spatialnav_env::episode_map`) and the decisions of a recorded
//! episode walked again ([`replay_episode`], over `spatialnav_policies::runner::replay`).

use std::collections::{BTreeSet, HashMap};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use spatialnav_env::episode_map::{EpisodePaths, PlanPoint, ScanPlans};
use spatialnav_env::observe::observer::{Image, Observer};
use spatialnav_policies::llm::ContentPart;
use spatialnav_policies::runner::{replay_episode as replay, viewing_observation, StoredEpisode};
use spatialnav_policies::{Needs, PromptTemplate, RolloutWorld};

use crate::errors::to_py;
use crate::llm::json_from_py;
use crate::rollout::Family;

/// The top-down plans of a world's scans (built once per scan) and its episodes' paths on them.
#[pyclass(module = "spatialnav._core", frozen)]
pub struct EpisodeMaps {
    family: Family,
    plans: Mutex<HashMap<String, Arc<ScanPlans>>>,
}

fn point<'py>(py: Python<'py>, p: &PlanPoint) -> PyResult<Bound<'py, PyAny>> {
    Ok((p.floor, p.x as f64, p.y as f64)
        .into_pyobject(py)?
        .into_any())
}

fn points<'py>(py: Python<'py>, ps: &[PlanPoint]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for p in ps {
        list.append(point(py, p)?)?;
    }
    Ok(list)
}

fn record_of(py: Python<'_>, record: &Bound<'_, PyAny>) -> PyResult<StoredEpisode> {
    serde_json::from_value(json_from_py(py, record)?)
        .map_err(|e| to_py(format!("episode record: {e}")))
}

impl EpisodeMaps {
    fn scan_plans(&self, py: Python<'_>, scan: &str) -> PyResult<Arc<ScanPlans>> {
        if let Some(p) = self
            .plans
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(scan)
        {
            return Ok(p.clone());
        }
        let built = py.detach(|| match &self.family {
            Family::Graph { scenes, world, .. } => {
                if world.graph(scan).is_none() {
                    return Err(format!("scan {scan}: not a scan of this split"));
                }
                ScanPlans::of_graph(scenes, scan).map_err(|e| e.to_string())
            }
            Family::Continuous { world, .. } => {
                let scene = world
                    .scene(scan)
                    .ok_or_else(|| format!("scan {scan}: not a scene of this split"))?;
                ScanPlans::of_continuous(&world.scene_source(), scan, scene.grid())
                    .map_err(|e| e.to_string())
            }
        });
        let built = Arc::new(built.map_err(to_py)?);
        self.plans
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(scan.to_string(), built.clone());
        Ok(built)
    }
}

#[pymethods]
impl EpisodeMaps {
    /// The maps of a `World` or a `ContinuousWorld`.
    #[new]
    fn new(world: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self {
            family: Family::of(world, false)?,
            plans: Mutex::new(HashMap::new()),
        })
    }

    /// One dict per floor of `scan`, lowest first: `{"floor", "png" (bytes), "width",
    /// "height", "kind", "title", "pixels_per_metre"}`.
    fn plans<'py>(&self, py: Python<'py>, scan: &str) -> PyResult<Bound<'py, PyList>> {
        let plans = self.scan_plans(py, scan)?;
        let list = PyList::empty(py);
        for p in &plans.plans {
            let d = PyDict::new(py);
            let (w, h) = p.frame.size();
            d.set_item("floor", p.floor)?;
            d.set_item("png", PyBytes::new(py, &p.png))?;
            d.set_item("width", w)?;
            d.set_item("height", h)?;
            d.set_item("kind", p.kind.as_str())?;
            d.set_item("title", &p.title)?;
            d.set_item("pixels_per_metre", p.frame.pixels_per_metre())?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// An episode record (a line of `episodes.jsonl`) on its scan's plans: `{"scan", "walked",
    /// "reference": [[floor, x, y], ...], "goal": [floor, x, y] | None, "goal_radius_px"}`.
    fn episode<'py>(
        &self,
        py: Python<'py>,
        record: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let record = record_of(py, record)?;
        let unknown = || to_py(format!("episode {}: not in this split", record.instr_id));
        let bad_pose = |k: usize| {
            to_py(format!(
                "episode {}: trajectory pose {k} is not this family's form",
                record.instr_id
            ))
        };
        let poses = record.trajectory.as_array().cloned().unwrap_or_default();
        let (scan, paths): (String, EpisodePaths) = match &self.family {
            Family::Graph { world, .. } => {
                let index = world.index_of(&record.instr_id).ok_or_else(unknown)?;
                let episode = world.episodes()[index].clone();
                let walked = poses
                    .iter()
                    .enumerate()
                    .map(|(k, p)| {
                        p.get(0)
                            .and_then(|v| v.as_str())
                            .map(str::to_string)
                            .ok_or_else(|| bad_pose(k))
                    })
                    .collect::<PyResult<Vec<_>>>()?;
                let plans = self.scan_plans(py, &episode.scan)?;
                let paths = plans
                    .graph_paths(
                        &walked,
                        &episode.path,
                        spatialnav_env::discrete::sim::SUCCESS_DISTANCE,
                    )
                    .map_err(to_py)?;
                (episode.scan.clone(), paths)
            }
            Family::Continuous { world, .. } => {
                let episode = world
                    .episodes()
                    .iter()
                    .find(|e| e.episode_id == record.instr_id)
                    .ok_or_else(unknown)?
                    .clone();
                let walked = poses
                    .iter()
                    .enumerate()
                    .map(|(k, p)| {
                        let xyz: Option<Vec<f64>> = p
                            .as_array()
                            .map(|a| a.iter().take(3).filter_map(|v| v.as_f64()).collect());
                        match xyz {
                            Some(v) if v.len() == 3 => Ok([v[0], v[1], v[2]]),
                            _ => Err(bad_pose(k)),
                        }
                    })
                    .collect::<PyResult<Vec<_>>>()?;
                let plans = self.scan_plans(py, &episode.scan)?;
                let paths = plans.continuous_paths(
                    &walked,
                    &episode.reference_path,
                    episode.goal,
                    episode.goal_radius,
                );
                (episode.scan.clone(), paths)
            }
        };
        let d = PyDict::new(py);
        d.set_item("scan", scan)?;
        d.set_item("walked", points(py, &paths.walked)?)?;
        d.set_item("reference", points(py, &paths.reference)?)?;
        match &paths.goal {
            Some(g) => d.set_item("goal", point(py, g)?)?,
            None => d.set_item("goal", py.None())?,
        }
        d.set_item("goal_radius_px", paths.goal_radius_px)?;
        Ok(d)
    }
}

/// Walks a recorded episode again (see `spatialnav_policies::runner::replay`) and returns the
/// decisions in `steps`: `[{"step", "spatial_map", "compass" (PNG bytes or None), "texts":
/// {name: text}, "prompt": [{"role", "parts": [str | bytes (a PNG)]}] | None (images as the
/// model saw them, compressed harder),
/// "prompt_sha256", "prompt_matches", "reply" (from the cache of `llm`, a client over the
/// run's response cache, or None)}]`. `policy`, `observation` (the settings `run.json`
/// records), `template_dir` and `waypoints` (a `-Waypoint` id) are the run's; a person's
/// spatial map and compass image (a text panorama on a real scan) are added where the run's
/// policy had none.
#[pyfunction]
#[pyo3(signature = (world, record, steps, policy, observation, template_dir=None, waypoints=false, llm=None))]
#[allow(clippy::too_many_arguments)]
pub fn replay_episode<'py>(
    py: Python<'py>,
    world: &Bound<'py, PyAny>,
    record: &Bound<'py, PyAny>,
    steps: Vec<usize>,
    policy: &str,
    observation: &Bound<'py, PyAny>,
    template_dir: Option<PathBuf>,
    waypoints: bool,
    llm: Option<&crate::llm::LlmClient>,
) -> PyResult<Bound<'py, PyList>> {
    let cache = llm.map(|c| c.inner.clone());
    let record = record_of(py, record)?;
    let family = Family::of(world, waypoints)?;
    let run_config = crate::observe::parse_config(py, observation)?;
    let template = match template_dir.is_some() || PromptTemplate::embedded(policy).is_some() {
        true => Some(Arc::new(crate::rollout::llm_template(
            py,
            policy,
            template_dir,
            Some(observation),
        )?)),
        false => None,
    };
    let wanted: BTreeSet<usize> = steps.into_iter().collect();
    let replayed = family.with_runner(policy, |runner: &dyn RolloutWorld, scenes| {
        let index = runner
            .index_of(&record.instr_id)
            .ok_or_else(|| format!("episode {}: not in this split", record.instr_id))?;
        let scenes = scenes
            .or_else(|| runner.scenes())
            .ok_or_else(|| "the world has no scenes to observe".to_string())?;
        let config = viewing_observation(run_config, &scenes, runner.episode_scan(index));
        let observer = Observer::shared(config, scenes).map_err(|e| e.to_string())?;
        let needs = Needs {
            observation: config,
            privileged: false,
        };
        py.detach(|| {
            replay(
                runner,
                index,
                &record,
                &wanted,
                &observer,
                &needs,
                template,
                cache.as_deref(),
            )
        })
        .map_err(|e| e.to_string())
    });
    let replayed = replayed.map_err(to_py)?;
    let list = PyList::empty(py);
    for r in replayed {
        let d = PyDict::new(py);
        d.set_item("step", r.step)?;
        let c = &r.observation.components;
        // Kept images are compressed hard; a prompt's copy of the same picture then has the
        // same bytes, so a report writes it once.
        let png = |im: &Option<Image>| -> PyResult<Option<Bound<'py, PyBytes>>> {
            im.as_ref()
                .map(|im| Ok(PyBytes::new(py, &im.png_compact().map_err(to_py)?)))
                .transpose()
        };
        d.set_item("spatial_map", png(&c.spatial_map)?)?;
        d.set_item("compass", png(&c.compass)?)?;
        let texts = PyDict::new(py);
        for (name, text) in c.texts() {
            texts.set_item(name, text)?;
        }
        d.set_item("texts", texts)?;
        match &r.prompt {
            Some(messages) => {
                let list = PyList::empty(py);
                for m in messages {
                    let md = PyDict::new(py);
                    md.set_item("role", m.role.as_str())?;
                    let parts = PyList::empty(py);
                    for part in &m.content {
                        match part {
                            ContentPart::Text(t) => parts.append(t)?,
                            ContentPart::Image { png, .. } => {
                                let kept = Image::from_png(png, "a prompt's image")
                                    .and_then(|im| im.png_compact())
                                    .map_err(to_py)?;
                                parts.append(PyBytes::new(py, &kept))?
                            }
                        }
                    }
                    md.set_item("parts", parts)?;
                    list.append(md)?;
                }
                d.set_item("prompt", list)?;
            }
            None => d.set_item("prompt", py.None())?,
        }
        d.set_item("prompt_sha256", r.prompt_sha256)?;
        d.set_item("prompt_matches", r.prompt_matches)?;
        d.set_item("reply", r.reply)?;
        list.append(d)?;
    }
    Ok(list)
}
