"""Type stubs of the compiled core (``spatialnav._core``)."""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_MAX_CANDIDATES: int
BUILTIN_SPLIT: str
DEFAULT_MAX_STEPS: int
CONTINUOUS_SUCCESS_DISTANCE: float
MAX_WAYPOINTS: int

class SpatialNavError(ValueError):
    """Bad input or a failed operation; the message names the file, record and field."""

class InvalidActionError(SpatialNavError):
    """An action outside the env's action space."""

def default_data_dir() -> str | None: ...
def evaluate(
    task: str,
    split: str,
    predictions: str,
    data_dir: str | None = None,
    subset: bool = False,
    per_episode: str | None = None,
) -> dict[str, Any]: ...
def evaluate_world(
    world: World, predictions: str, subset: bool = False, per_episode: str | None = None
) -> dict[str, Any]:
    """Score a prediction file against a loaded world's episodes (the built-in houses too)."""

def rollout(
    world: World | ContinuousWorld,
    policy: str | Any,
    out_dir: str | None = None,
    episodes: int | None = None,
    seed: int = 0,
    concurrency: int = 1,
    llm: Any = None,
    fallback: str = "nearest-heading",
    identity: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
    template_dir: str | None = None,
    waypoints: bool = False,
    observation: dict[str, Any] | str | None = None,
    subset: list[str] | None = None,
    progress: bool = True,
    stop: RunStop | None = None,
    settings: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run a policy over a world of any env family (``waypoints``: a continuous ``-Waypoint``
    id); Ctrl-C writes the finished episodes (partial) and raises KeyboardInterrupt. A Python
    policy has ``act(obs)`` and optionally ``reset(obs)``. ``observation`` replaces what the
    policy declares; ``metrics.json`` and every episode record hold the resolved settings.
    ``subset`` runs exactly these instr_ids; ``stop`` lets another thread stop the run.
    ``settings`` are a registered policy's own (see ``policy_settings``); resolved, they are
    part of the run's identity and of ``metrics.json`` (``policy_settings``)."""

class RunStop:
    """A request to stop the rollouts it is given to, from any thread."""

    def __init__(self) -> None: ...
    def request(self) -> None: ...
    def is_requested(self) -> bool: ...

def sample_episodes(
    world: World | ContinuousWorld, n: int | None = None, scans: int | None = None, seed: int = 0
) -> list[str]:
    """A seeded sample of the episode ids: all, or ``scans`` scans drawn first, then ``n``."""

def estimate_run(
    world: World | ContinuousWorld,
    policy: str,
    instr_ids: list[str],
    llm: Any,
    template_dir: str | None = None,
    observation: dict[str, Any] | str | None = None,
) -> dict[str, Any]:
    """What an LLM policy's run over these episodes is expected to send: the oracle's decisions,
    real rendered first prompts (nothing is sent)."""

def prompt_template(
    policy: str, template_dir: str | None = None, observation: dict[str, Any] | str | None = None
) -> dict[str, str] | None:
    """``{"template", "sha256"}`` of an LLM policy's prompt; checks it shows ``observation``."""

def resolve_observation(
    base: dict[str, Any] | str | None, preset: str | None = None, overrides: list[str] = ...
) -> dict[str, Any]:
    """The settings of a run: ``base``, replaced by ``preset``, then each ``"KEY=VALUE"`` over it."""

def observation_help() -> list[str]:
    """One line per observation setting: its key, the values it takes and its default."""

def observation_presets() -> list[tuple[str, str]]:
    """The observation presets: ``[(name, description)]``."""

def metric_names(task: str) -> list[tuple[str, str]]:
    """The summary metrics of a task in report order, each with its unit (``m``, ``%`` or ``""``)."""

def policy_names() -> list[tuple[str, str, bool]]: ...
def policy_settings(name: str) -> list[dict[str, Any]]:
    """A registered policy's own settings in order: ``{"key", "values"}`` (a choice) or
    ``{"key", "type": "bool"}``, each with ``"default"`` and ``"help"``; empty for most."""

def resolve_policy_settings(name: str, settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """``settings`` checked against what policy ``name`` declares, every default filled in;
    an unknown key or a bad value raises SpatialNavError naming the policy, the key and what
    was expected."""

def policy_observation(
    policy: str | Any, template_dir: str | None = None, settings: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The observation settings a policy declares (under its own ``settings``)."""

def policy_max_tokens(
    policy: str | Any, override_cap: int | None = None, template_dir: str | None = None
) -> int | None:
    """The completion cap a run of ``policy`` sends: None for a registered policy that asks no
    LLM; ``override_cap`` (``--llm-max-tokens``) when given; else the prompt template's
    ``max_completion_tokens``."""

def bench_vec_steps(world: World, num_envs: int, threads: int, seconds: float = 1.0) -> float: ...
def load_all_graphs(data_dir: str | None = None) -> int: ...
def generate_dataset(
    out: str,
    houses: int,
    seed: int = 0,
    points: int = 200_000,
    scene_files: bool = True,
    progress: bool = True,
    procthor_dir: str | None = None,
    skyboxes: bool = False,
    skybox_size: int | None = None,
) -> dict[str, Any]: ...
def bench_house(
    seed: int = 0, floors: int = 3, rooms: int = 12, points: int = 1_000_000, episodes: int = 30
) -> dict[str, float]: ...
def ssg_build(
    input: str,
    out: str,
    points: int = 200_000,
    noise: float = 0.01,
    label_noise: float = 0.0,
    seed: int = 0,
    objects: str | None = None,
) -> dict[str, Any]:
    """Build the scene graph of a .ply cloud, a dataset scene folder or a house id; write it.

    With ``objects`` (a SpatialLM layout file) its boxes are the graph's objects."""

def ssg_render(ssg: str, out_dir: str, truth: str | None = None) -> list[str]:
    """Draw each floor of a scene-graph file (against a ground truth with ``truth``)."""

def ssg_build_scan(
    scan: str,
    split: str,
    out: str,
    data_dir: str | None = None,
    room_classifier: str = "naive-bayes",
    llm: Any | None = None,
) -> dict[str, Any]:
    """Build the scene graph of a real Matterport3D scan from its navigation graph and the object
    boxes of ``split``; write it. ``quality`` holds its comparison with the Matterport3D
    annotations when the data directory has them for the scan (else ``None``)."""

def ssg_eval(
    data_dir: str,
    split: str = "val_unseen",
    noise: float | None = None,
    label_noise: float | None = None,
    points: int | None = None,
    seed: int = 0,
    report_dir: str | None = None,
    procthor: bool = False,
    progress: bool = True,
    room_classifier: str = "naive-bayes",
    llm: Any | None = None,
) -> dict[str, Any]:
    """Build and score the scene graph of every house of a split (or the ProcTHOR houses).

    ``room_classifier`` is ``"naive-bayes"`` (offline) or ``"llm"`` (the MLLM room classifier,
    asking through ``llm``, an ``LlmClient``: pictures of each room rendered from the house's
    mesh, or its object list); with ``"llm"`` the result has an ``"llm"`` dict: ``model``, ``requests``,
    ``cache_hits``, ``retries``, ``prompt_tokens``, ``completion_tokens``, ``cost_usd``,
    ``faults_by_kind``, ``rooms``, ``rooms_with_images``, ``answered``, ``corrected``,
    ``fallbacks``."""

def bench_ssg(
    seed: int = 0, floors: int = 3, rooms: int = 12, points: int = 1_000_000, repeats: int = 3
) -> dict[str, float]:
    """Time one scene-graph build on one thread; key ``ssg_build_s``."""

def bench_observations(
    seed: int = 3,
    min_triangles: int = 50_000,
    repeats: int = 20,
    steps: int = 200,
    threads: int = 2,
) -> dict[str, float]:
    """Time the map, the compass image on a mesh subdivided to at least ``min_triangles``
    (1 thread) and fully observed env steps (``threads``)."""

def render_episode(
    world: World, index: int, out: str, config: dict[str, Any], data_dir: str | None = None
) -> list[str]:
    """Walk an episode with the expert and write every step's observations into ``out``."""

class EpisodeMaps:
    """The top-down plans of a world's scans, built once per scan, and its episodes' paths on
    them: the house plan, a real scan's scene graph under its navigation graph, or the
    navigable grid over the house plan (continuous worlds)."""

    def __init__(self, world: World | ContinuousWorld) -> None: ...
    def plans(self, scan: str) -> list[dict[str, Any]]:
        """One dict per floor, lowest first: ``floor``, ``png`` (bytes), ``width``, ``height``,
        ``kind`` ("house plan", "scene graph and navigation graph" or "navigable grid"),
        ``title``, ``pixels_per_metre``."""
    def episode(self, record: dict[str, Any]) -> dict[str, Any]:
        """A line of ``episodes.jsonl`` on its scan's plans: ``scan``, ``walked`` and
        ``reference`` (lists of ``(floor, x_px, y_px)``), ``goal`` (a point or None) and
        ``goal_radius_px``."""

def replay_episode(
    world: World | ContinuousWorld,
    record: dict[str, Any],
    steps: list[int],
    policy: str,
    observation: dict[str, Any],
    template_dir: str | None = None,
    waypoints: bool = False,
    llm: Any | None = None,
) -> list[dict[str, Any]]:
    """Walk a recorded episode again through the runner and return the decisions in ``steps``:
    ``step``, ``spatial_map`` and ``compass`` (PNG bytes or None), ``texts`` ({name: text}),
    ``prompt`` (``[{"role", "parts": [str | bytes]}]`` for an LLM policy, else None),
    ``prompt_sha256``, ``prompt_matches`` (whether it is the prompt the run recorded) and
    ``reply`` (the model's reply, from the response cache of ``llm``, a client in replay mode
    over the run's cache; None without it or when the cache lacks it).
    ``policy``, ``observation`` (``run.json``'s settings), ``template_dir`` and ``waypoints``
    (a ``-Waypoint`` id) are the run's. A low-level continuous baseline gives []."""

class Observer:
    """Builds the SSG observations of discrete envs (built-in houses, a dataset, or the real
    Matterport3D scans from their object boxes)."""

    def __init__(self, config: dict[str, Any], data_dir: str | None = None) -> None: ...
    def check(self, world: World) -> None:
        """Raise unless every scan of ``world`` can give this observer's components."""
    def observe(self, env: DiscreteEnv) -> dict[str, Any]: ...
    def observe_vec(self, env: VecEnv) -> dict[str, Any]: ...
    @property
    def panorama_renders(self) -> int: ...

class SceneGraph:
    """A spatial scene graph loaded from JSON, with its queries."""

    @staticmethod
    def read(path: str) -> SceneGraph: ...
    @staticmethod
    def from_ground_truth(path: str) -> SceneGraph: ...
    @property
    def scene(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    def locate(self, point: tuple[float, float, float]) -> tuple[int, int | None] | None: ...
    def rooms_within(self, point: tuple[float, float, float], radius: float) -> list[tuple[int, float]]: ...
    def objects_within(self, point: tuple[float, float, float], radius: float) -> list[tuple[int, float]]: ...
    def objects_in(self, room: int) -> list[int]: ...
    def __len__(self) -> int: ...

class World:
    def __init__(self, task: str, split: str, data_dir: str | None = None, max_steps: int = ...) -> None: ...
    @staticmethod
    def builtin(task: str, max_steps: int = ...) -> World: ...
    def __len__(self) -> int: ...
    @property
    def task(self) -> str: ...
    @property
    def split(self) -> str: ...
    @property
    def data_source(self) -> str:
        """``"builtin"`` or the data directory the episodes were read from."""

    @property
    def is_builtin(self) -> bool: ...
    @property
    def episodes_file(self) -> str: ...
    def scans_without_scenes(self) -> list[tuple[str, str]]:
        """The scans with no scene files for observations, each with the folder looked for."""

    @property
    def max_degree(self) -> int: ...
    @property
    def default_candidate_slots(self) -> int: ...
    @property
    def max_visible_objects(self) -> int: ...
    @property
    def max_steps(self) -> int: ...
    def instructions(self) -> list[str]: ...
    def instr_ids(self) -> list[str]: ...
    def index_of(self, instr_id: str) -> int: ...
    def episode(self, index: int) -> dict[str, Any]: ...

class DiscreteEnv:
    def __init__(self, world: World, max_candidates: int, max_objects: int) -> None: ...
    def reset(self, index: int) -> None: ...
    def step(self, action: int, object: int = 0) -> tuple[float, bool, bool]: ...
    def arrays(
        self,
    ) -> tuple[
        npt.NDArray[np.float32], npt.NDArray[np.int8], npt.NDArray[np.float32], npt.NDArray[np.int64]
    ]: ...
    @property
    def instruction(self) -> str: ...
    @property
    def index(self) -> int: ...
    @property
    def done(self) -> bool: ...
    def info(self) -> dict[str, Any]: ...

class VecEnv:
    def __init__(
        self,
        world: World,
        num_envs: int,
        max_candidates: int,
        max_objects: int,
        threads: int = 1,
        shuffle: bool = True,
        seed: int = 0,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    def reset(self, seed: int | None = None) -> None: ...
    def step(self, actions: npt.NDArray[np.int64], objects: npt.NDArray[np.int64] | None = None) -> None: ...
    def arrays(self) -> tuple[np.ndarray, ...]: ...
    def instructions(self) -> tuple[str, ...]: ...
    def info(self, i: int) -> dict[str, Any]: ...

class DepthCamera:
    """VLN-CE's depth sensor for the continuous envs: the preset of ``task`` (``r2r-ce`` or
    ``rxr-ce``) with some settings replaced (``width``, ``height``, ``hfov`` in radians,
    ``min_depth``, ``max_depth``, ``normalize``)."""

    def __init__(self, task: str = "r2r-ce", overrides: dict[str, Any] | None = None) -> None: ...
    def config(self) -> dict[str, Any]:
        """The settings, with ``low`` and ``high``, the bounds of the values."""
    def render(self, env: Any) -> npt.NDArray[np.float32]:
        """The depth image at a ``ContinuousEnv``'s agent pose, ``(height, width, 1)``."""

class ContinuousWorld:
    """A continuous split: episodes (world frame, z up), dense ground truth and scenes."""

    @staticmethod
    def builtin(task: str = "r2r-ce") -> ContinuousWorld:
        """The built-in houses' R2R (``r2r-ce``) or RxR (``rxr-ce``) episodes."""
    @staticmethod
    def open(data_dir: str, split: str, task: str = "r2r-ce") -> ContinuousWorld:
        """A VLN-CE split of a data directory (``r2r_ce/…`` or ``rxr_ce/…``)."""
    @staticmethod
    def from_dataset(data_dir: str, split: str, task: str = "r2r-ce") -> ContinuousWorld:
        """A split of a dataset from ``spatialnav generate`` carried into continuous space."""
    def evaluate(self, predictions: str, subset: bool = False) -> dict[str, Any]:
        """``{"summary", "episodes", "warnings"}``; ``subset`` scores only the episodes given."""
    @property
    def split(self) -> str: ...
    @property
    def data_source(self) -> str: ...
    def write_vlnce(self, data_dir: str, split: str) -> list[str]: ...
    def mesh_notes(self) -> list[str]:
        """What cleaning each scene's mesh dropped, for the scenes with degenerate triangles."""
    def __len__(self) -> int: ...
    def instructions(self) -> list[str]: ...
    @property
    def task(self) -> str: ...
    @property
    def dropped(self) -> int: ...
    def agent(self) -> dict[str, Any]: ...
    def episode(self, index: int) -> dict[str, Any]: ...

class ContinuousEnv:
    """One continuous episode at a time over a :class:`ContinuousWorld`, stepped by the same
    Rust code as a sub-env of :class:`ContinuousVecEnv`."""

    def __init__(self, world: ContinuousWorld, waypoints: bool = False) -> None: ...
    @property
    def action_count(self) -> int:
        """How many actions the env's space has (``Discrete(action_count)``)."""
    def reset(self, index: int) -> None: ...
    def act(self, action: int) -> tuple[float, bool, bool, bool, bool]:
        """An action of the env's space, scored: ``(reward, terminated, truncated, collided,
        success)``; one outside it raises ``InvalidActionError``."""
    def waypoints(self) -> list[tuple[float, float, list[float]]]:
        """``(relative heading, distance, landing place)`` of each waypoint."""
    def state(self) -> dict[str, Any]: ...
    def distance_to_goal(self) -> float: ...
    def oracle_action(self) -> int: ...

class ContinuousVecEnv:
    """``num_envs`` continuous simulators stepped together in Rust, in parallel."""

    def __init__(
        self,
        world: ContinuousWorld,
        num_envs: int,
        waypoints: bool = False,
        threads: int = 2,
        shuffle: bool = True,
        seed: int = 0,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    def reset(self, seed: int | None = None) -> None: ...
    def step(self, actions: npt.NDArray[np.int64]) -> None: ...
    def arrays(self) -> dict[str, np.ndarray]: ...
    def oracle_actions(self) -> npt.NDArray[np.int64]: ...
    def instructions(self) -> list[str]: ...

def bench_continuous(seed: int = 1, steps: int = 20_000, compass_steps: int = 60) -> dict[str, float]: ...
