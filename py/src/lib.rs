//! Python bindings of spatialnav: this crate only converts types; all behaviour lives in the
//! Rust crates.

use pyo3::prelude::*;

mod bench;
mod continuous;
mod depth;
mod discrete;
mod errors;
mod evaluate;
mod house;
mod llm;
mod observe;
mod report;
mod rollout;
mod ssg;
mod vector;

pub use errors::{InvalidActionError, SpatialNavError};

/// The compiled core of the `spatialnav` package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SpatialNavError", m.py().get_type::<SpatialNavError>())?;
    m.add(
        "InvalidActionError",
        m.py().get_type::<InvalidActionError>(),
    )?;
    m.add_function(wrap_pyfunction!(default_data_dir, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate_world, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::rollout, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::sample_episodes, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::estimate_run, m)?)?;
    m.add_function(wrap_pyfunction!(llm::prompt_template, m)?)?;
    m.add_class::<rollout::RunStop>()?;
    m.add_class::<report::EpisodeMaps>()?;
    m.add_function(wrap_pyfunction!(report::replay_episode, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::policy_names, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::policy_observation, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::policy_settings, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::resolve_policy_settings, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::write_prompt, m)?)?;
    m.add_function(wrap_pyfunction!(observe::observation_settings, m)?)?;
    m.add_function(wrap_pyfunction!(observe::observation_shapes, m)?)?;
    m.add_function(wrap_pyfunction!(observe::observation_presets, m)?)?;
    m.add_function(wrap_pyfunction!(observe::resolve_observation, m)?)?;
    m.add_function(wrap_pyfunction!(observe::observation_help, m)?)?;
    m.add_class::<llm::LlmClient>()?;
    m.add_function(wrap_pyfunction!(llm::policy_max_tokens, m)?)?;
    m.add_class::<continuous::ContinuousWorld>()?;
    m.add_class::<continuous::ContinuousEnv>()?;
    m.add_class::<continuous::ContinuousVecEnv>()?;
    m.add_class::<depth::DepthCamera>()?;
    m.add_function(wrap_pyfunction!(continuous::bench_continuous, m)?)?;
    m.add_function(wrap_pyfunction!(bench::bench_vec_steps, m)?)?;
    m.add_function(wrap_pyfunction!(bench::load_all_graphs, m)?)?;
    m.add_function(wrap_pyfunction!(house::generate_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(house::bench_house, m)?)?;
    m.add_function(wrap_pyfunction!(ssg::ssg_build, m)?)?;
    m.add_function(wrap_pyfunction!(ssg::ssg_build_scan, m)?)?;
    m.add_function(wrap_pyfunction!(ssg::ssg_render, m)?)?;
    m.add_function(wrap_pyfunction!(ssg::ssg_eval, m)?)?;
    m.add_function(wrap_pyfunction!(ssg::bench_ssg, m)?)?;
    m.add_function(wrap_pyfunction!(observe::bench_observations, m)?)?;
    m.add_function(wrap_pyfunction!(observe::render_episode, m)?)?;
    m.add_class::<observe::Observer>()?;
    m.add_class::<ssg::SceneGraph>()?;
    m.add_class::<discrete::World>()?;
    m.add_class::<discrete::DiscreteEnv>()?;
    m.add_class::<vector::VecEnv>()?;
    m.add(
        "DEFAULT_MAX_CANDIDATES",
        spatialnav_env::discrete::vector::DEFAULT_MAX_CANDIDATES,
    )?;
    m.add(
        "BUILTIN_SPLIT",
        spatialnav_env::synthetic::house_dataset::BUILTIN_SPLIT,
    )?;
    m.add(
        "DEFAULT_MAX_STEPS",
        spatialnav_env::discrete::sim::DEFAULT_MAX_STEPS,
    )?;
    m.add(
        "CONTINUOUS_SUCCESS_DISTANCE",
        spatialnav_env::task::metrics::continuous::SUCCESS_DISTANCE,
    )?;
    m.add(
        "MAX_WAYPOINTS",
        spatialnav_env::continuous::WaypointConfig::default().max_waypoints,
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

/// The data directory: `SPATIALNAV_DATA`, else a `shared/data` folder found from the current
/// directory; `None` when there is none.
#[pyfunction]
fn default_data_dir() -> Option<String> {
    spatialnav_scenes::default_data_dir().map(|p| p.to_string_lossy().into_owned())
}
