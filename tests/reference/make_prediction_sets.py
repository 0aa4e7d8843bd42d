"""Deterministic prediction sets on R2R and REVERIE val_unseen, for comparing evaluators.

Each set is a leaderboard-format file (``[{"instr_id", "trajectory": [[vp, heading,
elevation], ...], "predObjId"?}]``) with one prediction per episode, built from a fixed seed by
one kind of agent behaviour. ``VALID`` sets are scorable by the official evaluators (apart from
r4r CLS on repeated viewpoints, which it cannot score); ``INVALID`` sets are ones the official
evaluators reject, to check that spatialnav rejects them too.

Command line: ``python make_prediction_sets.py OUT_DIR [--data DIR] [--seed N]``.
"""

import argparse
import json
import math
import os
import random
import sys

import networkx as nx

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from official_eval import connectivity_dir, default_data_dir, load_nav_graphs  # noqa: E402

SEED = 20240611

R2R_VALID = [
    "r2r_stop",  # only the start
    "r2r_shortest",  # shortest path to the goal
    "r2r_reference",  # the reference path
    "r2r_random_walk",  # random walks along edges, turning in place now and then
    "r2r_truncated",  # a prefix of the reference path
    "r2r_shortest_random",  # shortest path to a random reachable viewpoint
    "r2r_overshoot",  # the reference path, then a few more random steps
    "r2r_reference_turns",  # the reference path with in-place repeats
    "r2r_mixed",  # a random one of the above per episode
]
R2R_INVALID = [
    "r2r_jump",  # one move between viewpoints that no edge joins
    "r2r_wrong_start",  # the trajectory starts one step along the reference path
    "r2r_missing",  # a prediction is left out
]
REVERIE_VALID = [
    "reverie_stop",
    "reverie_oracle",  # shortest path to the nearest goal viewpoint, right object
    "reverie_oracle_wrong_obj",  # the same, with a wrong object id half of the time
    "reverie_reference",  # the reference path, object id as a string or an int
    "reverie_random_walk",  # random walks with turns, random object ids
    "reverie_truncated",
    "reverie_overshoot",
    "reverie_shortest_random",
    "reverie_mixed",
]
REVERIE_INVALID = [
    "reverie_wrong_start",
]
VALID = R2R_VALID + REVERIE_VALID
INVALID = R2R_INVALID + REVERIE_INVALID


def task_of(name):
    return name.split("_", 1)[0]


class Scans:
    """Graphs and shortest paths of the scans, loaded once."""

    def __init__(self, data_dir, scans):
        self.graphs = load_nav_graphs(connectivity_dir(data_dir), sorted(scans))
        self._paths = {}

    def paths_from(self, scan, source):
        key = (scan, source)
        if key not in self._paths:
            self._paths[key] = nx.single_source_dijkstra_path(self.graphs[scan], source)
        return self._paths[key]

    def shortest(self, scan, a, b):
        return list(self.paths_from(scan, a)[b])

    def neighbours(self, scan, v):
        return sorted(self.graphs[scan][v])


def pose(rng, vp):
    # Angles are carried along and ignored by every evaluator.
    return [vp, round(rng.uniform(-math.pi, math.pi), 6), round(rng.uniform(-0.5, 0.5), 6)]


def with_turns(rng, nodes, p=0.3):
    out = []
    for v in nodes:
        out.append(v)
        while rng.random() < p:
            out.append(v)
    return out


def random_walk(rng, scans, scan, start, steps, p_turn=0.25):
    walk = [start]
    cur = start
    for _ in range(steps):
        if rng.random() < p_turn:
            walk.append(cur)
            continue
        cur = rng.choice(scans.neighbours(scan, cur))
        walk.append(cur)
    return walk


def extend(rng, scans, scan, nodes, steps):
    walk = random_walk(rng, scans, scan, nodes[-1], steps, p_turn=0.0)
    return list(nodes) + walk[1:]


def trajectory(rng, kind, scans, scan, reference, goals):
    """The visited viewpoints for one behaviour; ``goals`` are the success viewpoints."""
    start = reference[0]
    if kind == "stop":
        return [start]
    if kind == "shortest":
        return scans.shortest(scan, start, reference[-1])
    if kind == "oracle":
        dist = nx.single_source_dijkstra_path_length(scans.graphs[scan], start)
        nearest = min((g for g in goals if g in dist), key=lambda g: (dist[g], g))
        return scans.shortest(scan, start, nearest)
    if kind == "reference":
        return list(reference)
    if kind == "random_walk":
        return random_walk(rng, scans, scan, start, rng.randint(0, 14))
    if kind == "truncated":
        return list(reference[: rng.randint(1, len(reference))])
    if kind == "shortest_random":
        targets = sorted(scans.paths_from(scan, start))
        return scans.shortest(scan, start, rng.choice(targets))
    if kind == "overshoot":
        return extend(rng, scans, scan, reference, rng.randint(1, 5))
    if kind == "reference_turns":
        return with_turns(rng, reference)
    raise ValueError(kind)


MIXED_KINDS = [
    "stop",
    "shortest",
    "reference",
    "random_walk",
    "truncated",
    "shortest_random",
    "overshoot",
    "reference_turns",
]


def jump(rng, scans, scan, start):
    """A trajectory with one move between two viewpoints that no edge joins."""
    reachable = sorted(scans.paths_from(scan, start))
    far = [v for v in reachable if v != start and v not in scans.graphs[scan][start]]
    return [start, rng.choice(far)]


def r2r_episodes(data_dir, split):
    with open(os.path.join(data_dir, "r2r", "R2R_%s.json" % split)) as f:
        items = json.load(f)
    for item in items:
        for k in range(len(item["instructions"])):
            yield "%d_%d" % (item["path_id"], k), item


def reverie_goals(data_dir, split):
    """(scan, objId) -> viewpoints that see it with a non-empty visible_pos."""
    with open(os.path.join(data_dir, "reverie", "BBox_%s_scans.json" % split)) as f:
        files = json.load(f)
    goals, seen_at = {}, {}
    for scanvp, per_vp in files.items():
        scan = scanvp.split("_")[0]
        for vp, objects in per_vp.items():
            for obj_id, info in objects.items():
                seen_at.setdefault((scan, vp), []).append(obj_id)
                if info["visible_pos"]:
                    goals.setdefault((scan, obj_id), []).append(vp)
    return goals, seen_at


def reverie_episodes(data_dir, split):
    with open(os.path.join(data_dir, "reverie", "REVERIE_%s.json" % split)) as f:
        items = json.load(f)
    for item in items:
        for k in range(len(item["instructions"])):
            yield "%s_%d" % (item["id"], k), item


def make_r2r(name, rng, data_dir, split, scans):
    kind = name[len("r2r_") :]
    out = []
    for instr_id, item in r2r_episodes(data_dir, split):
        scan, reference = item["scan"], item["path"]
        if kind == "jump":
            nodes = jump(rng, scans, scan, reference[0])
        elif kind == "wrong_start":
            nodes = list(reference[1:])
        elif kind == "missing":
            nodes = [reference[0]]
        else:
            k = rng.choice(MIXED_KINDS) if kind == "mixed" else kind
            nodes = trajectory(rng, k, scans, scan, reference, [reference[-1]])
        out.append({"instr_id": instr_id, "trajectory": [pose(rng, v) for v in nodes]})
    if kind == "missing":
        out.pop(rng.randrange(len(out)))
    return out


def make_reverie(name, rng, data_dir, split, scans, goals, seen_at):
    kind = name[len("reverie_") :]
    out = []
    for instr_id, item in reverie_episodes(data_dir, split):
        scan, reference, target = item["scan"], item["path"], item["objId"]
        g = goals[(scan, str(target))]
        if kind == "wrong_start":
            nodes = list(reference[1:])
        else:
            base = {"oracle_wrong_obj": "oracle"}.get(kind, kind)
            if base == "mixed":
                base = rng.choice(MIXED_KINDS + ["oracle"])
            nodes = trajectory(rng, base, scans, scan, reference, g)
        # Object ids: the target, another object seen from the final viewpoint, or a made-up
        # one; as an int or as a string (the official evaluator compares str(predObjId)).
        if kind in ("oracle", "stop"):
            obj = target
        elif kind == "reference":
            obj = target if rng.random() < 0.5 else str(target)
        else:
            r = rng.random()
            if r < 0.5 or kind == "wrong_start":
                obj = target
            elif r < 0.8:
                others = sorted(set(seen_at.get((scan, nodes[-1]), [])) - {str(target)})
                obj = rng.choice(others) if others else target + 100000
            else:
                obj = rng.randrange(0, 2000)
            if rng.random() < 0.3:
                obj = str(obj)
        out.append({"instr_id": instr_id, "trajectory": [pose(rng, v) for v in nodes], "predObjId": obj})
    return out


def make_sets(out_dir, data_dir=None, split="val_unseen", seed=SEED, names=None):
    """Writes ``<name>.json`` for each set (all by default) and returns ``{name: path}``."""
    data_dir = data_dir or default_data_dir()
    names = list(names or (VALID + INVALID))
    os.makedirs(out_dir, exist_ok=True)
    r2r_scans = {item["scan"] for _, item in r2r_episodes(data_dir, split)}
    written = {}
    scans_r2r = scans_rev = None
    goals = seen_at = None
    for name in names:
        # One generator per set, so a set does not change when others are added.
        rng = random.Random("%d/%s" % (seed, name))
        if task_of(name) == "r2r":
            scans_r2r = scans_r2r or Scans(data_dir, r2r_scans)
            preds = make_r2r(name, rng, data_dir, split, scans_r2r)
        else:
            if scans_rev is None:
                rev_scans = {item["scan"] for _, item in reverie_episodes(data_dir, split)}
                scans_rev = Scans(data_dir, rev_scans)
                goals, seen_at = reverie_goals(data_dir, split)
            preds = make_reverie(name, rng, data_dir, split, scans_rev, goals, seen_at)
        path = os.path.join(out_dir, name + ".json")
        with open(path, "w") as f:
            json.dump(preds, f)
        written[name] = path
    return written


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out_dir")
    ap.add_argument("--data", default=None)
    ap.add_argument("--seed", type=int, default=SEED)
    args = ap.parse_args(argv)
    for name, path in make_sets(args.out_dir, args.data, seed=args.seed).items():
        print(name, path)


if __name__ == "__main__":
    main()
