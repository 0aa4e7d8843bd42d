"""The reference the discrete benchmark is measured against: navigation-graph stepping written the
way VLN codebases write it (R2R's ``load_nav_graphs``, EnvDrop/VLN-BERT style envs), in plain
Python over networkx graphs.

Per step it does the same work as spatialnav's discrete env: the candidates are the graph
neighbours with their heading relative to the agent (``atan2(dx, dy) - heading``, wrapped to
``(-pi, pi]``), elevation and distance, sorted by angular distance from the view centre (ties by
viewpoint id) as MatterSim sorts ``navigableLocations``; the agent moves to one and faces the way
it went; the reward (progress towards the goal) and the shortest-path teacher action come from
all-pairs shortest paths computed once per scan, as those codebases do.
"""

from __future__ import annotations

import json
import math
import random
import time
from pathlib import Path

import networkx as nx

TWO_PI = 2.0 * math.pi


def connectivity_dir(data_dir: str | Path) -> Path:
    """The connectivity folder of a data directory (``mp3d/connectivity`` or ``connectivity``)."""
    data_dir = Path(data_dir)
    for sub in ("mp3d/connectivity", "connectivity"):
        if (data_dir / sub).is_dir():
            return data_dir / sub
    return data_dir / "mp3d/connectivity"


def all_scans(data_dir: str | Path) -> list[str]:
    """Every scan with a connectivity file, sorted."""
    suffix = "_connectivity.json"
    return sorted(p.name[: -len(suffix)] for p in connectivity_dir(data_dir).glob(f"*{suffix}"))


def load_nav_graph(data_dir: str | Path, scan: str) -> nx.Graph:
    """One scan's graph, the official way: included viewpoints, unobstructed edges between them,
    weighted by the 3-D distance of the pose translations (indices 3, 7, 11)."""
    with open(connectivity_dir(data_dir) / f"{scan}_connectivity.json") as f:
        data = json.load(f)
    graph = nx.Graph()
    positions = {}
    for i, item in enumerate(data):
        if not item["included"]:
            continue
        p = item["pose"]
        for j, conn in enumerate(item["unobstructed"]):
            if conn and data[j]["included"]:
                q = data[j]["pose"]
                positions[item["image_id"]] = (p[3], p[7], p[11])
                assert data[j]["unobstructed"][i], "graph should be undirected"
                weight = ((p[3] - q[3]) ** 2 + (p[7] - q[7]) ** 2 + (p[11] - q[11]) ** 2) ** 0.5
                graph.add_edge(item["image_id"], data[j]["image_id"], weight=weight)
    nx.set_node_attributes(graph, values=positions, name="position")
    return graph


def load_nav_graphs(data_dir: str | Path, scans) -> dict[str, nx.Graph]:
    return {scan: load_nav_graph(data_dir, scan) for scan in scans}


def shortest_paths(graphs: dict[str, nx.Graph]):
    """All-pairs shortest paths and distances per scan, as the agents' envs precompute them."""
    paths = {scan: dict(nx.all_pairs_dijkstra_path(g)) for scan, g in graphs.items()}
    distances = {scan: dict(nx.all_pairs_dijkstra_path_length(g)) for scan, g in graphs.items()}
    return paths, distances


def load_r2r(data_dir: str | Path, split: str) -> list[dict]:
    with open(Path(data_dir) / "r2r" / f"R2R_{split}.json") as f:
        return json.load(f)


def load_everything(data_dir: str | Path) -> dict:
    """What a networkx-based VLN codebase loads to be ready for any R2R split: every scan's graph
    with all-pairs shortest paths, and the R2R train episodes."""
    graphs = load_nav_graphs(data_dir, all_scans(data_dir))
    paths, distances = shortest_paths(graphs)
    train = load_r2r(data_dir, "train")
    return {"graphs": graphs, "paths": paths, "distances": distances, "train": train}


class NetworkxNav:
    """Random-walk episodes on R2R ``split`` (one per instruction, shuffled): start at
    ``path[0]`` facing ``heading``, ``max_steps`` moves to random candidates, next episode."""

    def __init__(self, data_dir: str | Path, split: str = "val_unseen", max_steps: int = 15, seed: int = 0):
        records = load_r2r(data_dir, split)
        self.episodes = [
            (r["scan"], r["path"][0], float(r["heading"]), r["path"][-1])
            for r in records
            for _ in r["instructions"]
        ]
        scans = sorted({e[0] for e in self.episodes})
        self.graphs = load_nav_graphs(data_dir, scans)
        self.paths, self.distances = shortest_paths(self.graphs)
        self.positions = {scan: dict(g.nodes(data="position")) for scan, g in self.graphs.items()}
        self.max_steps = max_steps
        self.rng = random.Random(seed)
        self.rng.shuffle(self.episodes)
        self.next_episode = 0
        self.reset()

    def reset(self) -> None:
        scan, vp, heading, goal = self.episodes[self.next_episode]
        self.next_episode = (self.next_episode + 1) % len(self.episodes)
        self.scan, self.viewpoint, self.heading, self.elevation, self.goal = scan, vp, heading, 0.0, goal
        self.steps = 0

    def candidates(self) -> list[dict]:
        """The neighbours with relative heading, elevation and distance, MatterSim's order."""
        graph = self.graphs[self.scan]
        positions = self.positions[self.scan]
        x, y, z = positions[self.viewpoint]
        out = []
        for vp in graph.neighbors(self.viewpoint):
            px, py, pz = positions[vp]
            dx, dy, dz = px - x, py - y, pz - z
            rel_heading = math.atan2(dx, dy) - self.heading
            while rel_heading > math.pi:
                rel_heading -= TWO_PI
            while rel_heading <= -math.pi:
                rel_heading += TWO_PI
            rel_elevation = math.atan2(dz, math.hypot(dx, dy)) - self.elevation
            out.append(
                {
                    "viewpointId": vp,
                    "heading": rel_heading,
                    "elevation": rel_elevation,
                    "distance": math.sqrt(dx * dx + dy * dy + dz * dz),
                }
            )
        out.sort(key=lambda c: (math.hypot(c["heading"], c["elevation"]), c["viewpointId"]))
        return out

    def teacher(self, candidates: list[dict]) -> int:
        """The shortest-path expert's action: 0 = STOP, k = candidate k - 1."""
        if self.viewpoint == self.goal:
            return 0
        next_vp = self.paths[self.scan][self.viewpoint][self.goal][1]
        for k, c in enumerate(candidates):
            if c["viewpointId"] == next_vp:
                return k + 1
        return 0

    def step_random(self) -> tuple[float, bool]:
        """One random move; returns (reward, episode over)."""
        candidates = self.candidates()
        self.teacher(candidates)
        if not candidates:
            reward = 0.0
        else:
            c = candidates[self.rng.randrange(len(candidates))]
            dist = self.distances[self.scan]
            before = dist[self.viewpoint][self.goal]
            self.viewpoint = c["viewpointId"]
            # Face the way travelled, accumulated and wrapped to [0, 2 pi) as MatterSim does.
            self.heading = (self.heading + c["heading"]) % TWO_PI
            reward = before - dist[self.viewpoint][self.goal]
        self.steps += 1
        done = self.steps >= self.max_steps
        if done:
            self.reset()
        return reward, done


def steps_per_second(nav: NetworkxNav, seconds: float, warmup: float = 0.1) -> float:
    """Agent-steps per second of random walks for ``seconds`` of wall time, after a warm-up."""
    for stage, duration in (("warmup", warmup), ("measure", seconds)):
        steps = 0
        start = time.perf_counter()
        end = start + duration
        while True:
            for _ in range(64):
                nav.step_random()
            steps += 64
            now = time.perf_counter()
            if now >= end:
                break
        if stage == "measure":
            return steps / (now - start)
    raise AssertionError("unreachable")
