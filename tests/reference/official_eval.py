"""Python ports of the official discrete VLN evaluators, to check spatialnav's metrics against.

Written anew from reading the official scripts; each piece says which one it follows and keeps
its behaviour, including where it crashes (so that a comparison can tell "the official code
cannot score this" from "we disagree"):

- ``load_nav_graphs`` and ``R2REvaluation``: Matterport3DSimulator ``tasks/R2R/utils.py`` and
  ``tasks/R2R/eval.py`` (the version with SPL and the edge check in ``_score_item``).
- ``DTW`` and ``CLS``: google-research ``r4r/dtw.py`` and ``r4r/cls.py``.
- ``REVERIEEvaluation``: YuankaiQi/REVERIE ``tasks/REVERIE/eval_release.py`` (``evalType='whole'``).

Only file locations differ: the data directory is a parameter, and REVERIE's per-viewpoint
``BBox/<scan>_<viewpoint>.json`` files are read from the merged ``BBox_<split>_scans.json``
(same keys and contents).

Command line: ``python official_eval.py {r2r,reverie} SPLIT PREDICTIONS.json [--data DIR]``
prints the summary as JSON.
"""

import argparse
import functools
import json
import os
import sys
from collections import defaultdict

import networkx as nx
import numpy as np

ERROR_MARGIN = 3.0

# Official summary names -> spatialnav's summary keys.
R2R_KEYS = {
    "length": "TL",
    "nav_error": "NE",
    "oracle success_rate": "OSR",
    "success_rate": "SR",
    "spl": "SPL",
}
REVERIE_KEYS = {
    "length": "TL",
    "oracle success_rate": "OSR",
    "success_rate": "SR",
    "spl": "SPL",
    "rgs": "RGS",
    "rgspl": "RGSPL",
}


def default_data_dir():
    """SPATIALNAV_DATA, else the first ``shared/data`` or ``../shared/data`` above this file."""
    env = os.environ.get("SPATIALNAV_DATA")
    if env:
        return env
    here = os.path.dirname(os.path.abspath(__file__))
    while True:
        for cand in (os.path.join(here, "shared", "data"), os.path.join(here, "..", "shared", "data")):
            if os.path.isdir(cand):
                return os.path.normpath(cand)
        parent = os.path.dirname(here)
        if parent == here:
            return None
        here = parent


def connectivity_dir(data_dir):
    for sub in ("mp3d/connectivity", "connectivity"):
        p = os.path.join(data_dir, sub)
        if os.path.isdir(p):
            return p
    return os.path.join(data_dir, "mp3d/connectivity")


# --------------------------------------------------------------------------------------------
# Matterport3DSimulator tasks/R2R/utils.py: load_nav_graphs
# --------------------------------------------------------------------------------------------


def _pose_distance(a, b):
    # Euclidean distance of the pose translations (indices 3, 7, 11), summed in this order.
    return (
        (a["pose"][3] - b["pose"][3]) ** 2
        + (a["pose"][7] - b["pose"][7]) ** 2
        + (a["pose"][11] - b["pose"][11]) ** 2
    ) ** 0.5


def load_nav_graphs(conn_dir, scans):
    """One undirected networkx graph per scan: included viewpoints joined by ``unobstructed``
    edges, weighted by pose distance. Included viewpoints without an edge are not nodes."""
    graphs = {}
    for scan in scans:
        with open(os.path.join(conn_dir, "%s_connectivity.json" % scan)) as f:
            data = json.load(f)
        G = nx.Graph()
        positions = {}
        for i, item in enumerate(data):
            if not item["included"]:
                continue
            for j, open_ in enumerate(item["unobstructed"]):
                if open_ and data[j]["included"]:
                    positions[item["image_id"]] = np.array(
                        [item["pose"][3], item["pose"][7], item["pose"][11]]
                    )
                    assert data[j]["unobstructed"][i], "Graph should be undirected"
                    G.add_edge(item["image_id"], data[j]["image_id"], weight=_pose_distance(item, data[j]))
        nx.set_node_attributes(G, values=positions, name="position")
        graphs[scan] = G
    return graphs


@functools.cache
def _graphs_and_distances(conn_dir, scans):
    graphs = load_nav_graphs(conn_dir, scans)
    distances = {s: dict(nx.all_pairs_dijkstra_path_length(G)) for s, G in graphs.items()}
    return graphs, distances


# --------------------------------------------------------------------------------------------
# Matterport3DSimulator tasks/R2R/eval.py: Evaluation
# --------------------------------------------------------------------------------------------


class R2REvaluation:
    """R2R trajectory scoring: NE, oracle error, TL, SR, OSR, SPL."""

    def __init__(self, data_dir, split):
        self.error_margin = ERROR_MARGIN
        self.splits = [split]
        self.gt = {}
        self.instr_ids = []
        scans = []
        with open(os.path.join(data_dir, "r2r", "R2R_%s.json" % split)) as f:
            items = json.load(f)
        for item in items:
            self.gt[item["path_id"]] = item
            scans.append(item["scan"])
            # eval.py assumes three instructions per path.
            self.instr_ids += ["%d_%d" % (item["path_id"], i) for i in range(3)]
        self.scans = set(scans)
        self.instr_ids = set(self.instr_ids)
        self.graphs, self.distances = _graphs_and_distances(
            connectivity_dir(data_dir), tuple(sorted(self.scans))
        )

    def _get_nearest(self, scan, goal_id, path):
        near_id = path[0][0]
        near_d = self.distances[scan][near_id][goal_id]
        for item in path:
            d = self.distances[scan][item[0]][goal_id]
            if d < near_d:
                near_id, near_d = item[0], d
        return near_id

    def _score_item(self, instr_id, path):
        gt = self.gt[int(instr_id.split("_")[0])]
        scan = gt["scan"]
        start = gt["path"][0]
        assert start == path[0][0], "Result trajectories should include the start position"
        goal = gt["path"][-1]
        final_position = path[-1][0]
        nearest_position = self._get_nearest(scan, goal, path)
        self.scores["nav_errors"].append(self.distances[scan][final_position][goal])
        self.scores["oracle_errors"].append(self.distances[scan][nearest_position][goal])
        distance = 0
        prev = path[0]
        for curr in path[1:]:
            if prev[0] != curr[0]:
                # eval.py looks the edge up and re-raises the KeyError when it is missing.
                self.graphs[scan][prev[0]][curr[0]]
            distance += self.distances[scan][prev[0]][curr[0]]
            prev = curr
        self.scores["trajectory_lengths"].append(distance)
        self.scores["shortest_path_lengths"].append(self.distances[scan][start][goal])
        # Not in eval.py: which items were scored, in order, for the r4r metrics below.
        self.scores["instr_id"].append(instr_id)
        self.scores["trajectory"].append([p[0] for p in path])

    def score(self, output_file):
        self.scores = defaultdict(list)
        instr_ids = set(self.instr_ids)
        with open(output_file) as f:
            for item in json.load(f):
                if item["instr_id"] in instr_ids:
                    instr_ids.remove(item["instr_id"])
                    self._score_item(item["instr_id"], item["trajectory"])
        assert len(instr_ids) == 0, "Trajectories not provided for %d instruction ids: %s" % (
            len(instr_ids),
            instr_ids,
        )
        assert len(self.scores["nav_errors"]) == len(self.instr_ids)
        num_successes = len([i for i in self.scores["nav_errors"] if i < self.error_margin])
        oracle_successes = len([i for i in self.scores["oracle_errors"] if i < self.error_margin])
        spls = []
        for err, length, sp in zip(
            self.scores["nav_errors"], self.scores["trajectory_lengths"], self.scores["shortest_path_lengths"]
        ):
            spls.append(sp / max(length, sp) if err < self.error_margin else 0)
        summary = {
            "length": np.average(self.scores["trajectory_lengths"]),
            "nav_error": np.average(self.scores["nav_errors"]),
            "oracle success_rate": float(oracle_successes) / float(len(self.scores["oracle_errors"])),
            "success_rate": float(num_successes) / float(len(self.scores["nav_errors"])),
            "spl": np.average(spls),
        }
        assert summary["spl"] <= summary["success_rate"]
        return summary, self.scores


# --------------------------------------------------------------------------------------------
# google-research r4r/dtw.py and r4r/cls.py
# --------------------------------------------------------------------------------------------


class DTW:
    """DTW, nDTW and SDTW with graph shortest-path distance as the matching cost."""

    def __init__(self, graph, weight="weight", threshold=ERROR_MARGIN, distance=None):
        self.graph = graph
        self.weight = weight
        self.threshold = threshold
        # r4r computes this table itself; passing the same table in only saves time.
        self.distance = (
            distance
            if distance is not None
            else dict(nx.all_pairs_dijkstra_path_length(graph, weight=weight))
        )

    def __call__(self, prediction, reference, metric="sdtw"):
        assert metric in ["ndtw", "sdtw", "dtw"]
        table = np.inf * np.ones((len(prediction) + 1, len(reference) + 1))
        table[0][0] = 0
        for i in range(1, len(prediction) + 1):
            for j in range(1, len(reference) + 1):
                best = min(table[i - 1][j], table[i][j - 1], table[i - 1][j - 1])
                table[i][j] = self.distance[prediction[i - 1]][reference[j - 1]] + best
        dtw = table[len(prediction)][len(reference)]
        if metric == "dtw":
            return dtw
        ndtw = np.exp(-dtw / (self.threshold * len(reference)))
        if metric == "ndtw":
            return ndtw
        success = self.distance[prediction[-1]][reference[-1]] <= self.threshold
        return success * ndtw


class CLS:
    """Coverage weighted by length score. Path lengths sum edge weights, so a step that is not
    an edge (including a repeated viewpoint) raises KeyError, as in r4r."""

    def __init__(self, graph, weight="weight", threshold=ERROR_MARGIN, distance=None):
        self.graph = graph
        self.weight = weight
        self.threshold = threshold
        self.distance = (
            distance
            if distance is not None
            else dict(nx.all_pairs_dijkstra_path_length(graph, weight=weight))
        )

    def __call__(self, prediction, reference):
        def length(nodes):
            return np.sum([self.graph.edges[e].get(self.weight, 1.0) for e in zip(nodes[:-1], nodes[1:])])

        coverage = np.mean(
            [np.exp(-np.min([self.distance[u][v] for v in prediction]) / self.threshold) for u in reference]
        )
        expected = coverage * length(reference)
        score = expected / (expected + np.abs(expected - length(prediction)))
        return coverage * score


def _without_repeats(nodes):
    out = []
    for n in nodes:
        if not out or out[-1] != n:
            out.append(n)
    return out


def evaluate_r2r(data_dir, split, predictions_path):
    """Scores an R2R prediction file with eval.py and the r4r metrics.

    Returns ``{"summary": {TL, NE, OE, OSR, SR, SPL, nDTW, SDTW[, CLS]}, "episodes": N,
    "crashed": {metric: error}, "extensions": {...}}``. eval.py's own failures (missing ids,
    wrong start, a move along no edge) propagate as exceptions. When r4r CLS raises on some
    trajectory (a repeated viewpoint is not an edge), CLS is left out of the summary, recorded
    in ``crashed``, and ``extensions["CLS"]`` gives the official CLS of the trajectories with
    consecutive repeats removed (what spatialnav defines CLS to be there).
    """
    ev = R2REvaluation(data_dir, split)
    summary, scores = ev.score(predictions_path)
    out = {R2R_KEYS[k]: float(v) for k, v in summary.items()}
    out["OE"] = float(np.average(scores["oracle_errors"]))
    ndtw, sdtw, cls, cls_dedup = [], [], [], []
    crashed = {}
    for instr_id, prediction in zip(scores["instr_id"], scores["trajectory"]):
        gt = ev.gt[int(instr_id.split("_")[0])]
        scan, reference = gt["scan"], gt["path"]
        graph, dist = ev.graphs[scan], ev.distances[scan]
        dtw = DTW(graph, distance=dist)
        ndtw.append(dtw(prediction, reference, "ndtw"))
        sdtw.append(dtw(prediction, reference, "sdtw"))
        c = CLS(graph, distance=dist)
        try:
            cls.append(c(prediction, reference))
        except KeyError as err:
            crashed.setdefault("CLS", "%s: KeyError %s" % (instr_id, err))
        cls_dedup.append(c(_without_repeats(prediction), reference))
    out["nDTW"] = float(np.mean(ndtw))
    out["SDTW"] = float(np.mean(sdtw))
    extensions = {}
    if "CLS" in crashed:
        extensions["CLS"] = float(np.mean(cls_dedup))
    else:
        out["CLS"] = float(np.mean(cls))
    return {
        "summary": out,
        "episodes": len(scores["nav_errors"]),
        "crashed": crashed,
        "extensions": extensions,
    }


# --------------------------------------------------------------------------------------------
# YuankaiQi/REVERIE tasks/REVERIE/eval_release.py: Evaluation
# --------------------------------------------------------------------------------------------


class REVERIEEvaluation:
    """REVERIE scoring: success when the target is visible from the final viewpoint; SPL and
    RGSPL weighted by the shortest distance from the start to the reference path's end."""

    def __init__(self, data_dir, split, instr_type="instructions"):
        self.error_margin = ERROR_MARGIN
        self.splits = split
        self.objProposals, self.obj2viewpoint = self.load_obj_proposals(
            os.path.join(data_dir, "reverie", "BBox_%s_scans.json" % split)
        )
        self.gt = {}
        self.instr_ids = []
        scans = []
        with open(os.path.join(data_dir, "reverie", "REVERIE_%s.json" % split)) as f:
            items = json.load(f)
        for item in items:
            self.gt[item["id"]] = item
            scans.append(item["scan"])
            self.instr_ids += ["%s_%d" % (item["id"], i) for i in range(len(item[instr_type]))]
        self.scans = set(scans)
        self.instr_ids = set(self.instr_ids)
        self.graphs, self.distances = _graphs_and_distances(
            connectivity_dir(data_dir), tuple(sorted(self.scans))
        )

    @staticmethod
    def load_obj_proposals(merged_file):
        # eval_release.py walks BBox/<scan>_<vp>.json; the merged file maps the same file stems
        # to the same contents.
        with open(merged_file) as f:
            files = json.load(f)
        obj_proposals, obj2viewpoint = {}, {}
        for scanvp, data in files.items():
            scan = scanvp.split("_")[0]
            for vp, objects in data.items():
                for objid, info in objects.items():
                    if not info["visible_pos"]:
                        continue
                    key = scan + "_" + objid
                    if key in obj2viewpoint:
                        if vp not in obj2viewpoint[key]:
                            obj2viewpoint[key].append(vp)
                    else:
                        obj2viewpoint[key] = [vp]
                    if scanvp in obj_proposals:
                        for ii, bbox in enumerate(info["bbox2d"]):
                            obj_proposals[scanvp]["bbox"].append(bbox)
                            obj_proposals[scanvp]["visible_pos"].append(info["visible_pos"][ii])
                            obj_proposals[scanvp]["objId"].append(objid)
                    else:
                        obj_proposals[scanvp] = {
                            "bbox": info["bbox2d"],
                            "visible_pos": info["visible_pos"],
                            "objId": [objid for _ in info["visible_pos"]],
                        }
        return obj_proposals, obj2viewpoint

    def _visible(self, scan, vp, obj_id):
        key = scan + "_" + vp
        return key in self.objProposals and obj_id in self.objProposals[key]["objId"]

    def _score_item(self, instr_id, item_in, eval_type):
        path = item_in["trajectory"]
        if eval_type == "whole":
            pred_obj_id = item_in["predObjId"]
        if self.splits == "test":
            gt = self.gt[instr_id.split("_")[0]]
        else:
            gt = self.gt[instr_id.split("_")[0] + "_" + instr_id.split("_")[1]]
        obj_id = str(gt["objId"])
        start = gt["path"][0]
        assert start == path[0][0], item_in
        goal = gt["path"][-1]
        scan = gt["scan"]
        # Computed and unused by the official script; kept for its KeyError on unknown objects.
        candidate_vps = [
            cvp for cvp in self.obj2viewpoint[scan + "_" + obj_id] if cvp in self.distances[scan][start]
        ]
        del candidate_vps
        if eval_type == "whole":
            self.scores["rgs"].append(1 if obj_id == str(pred_obj_id) else 0)
        self.scores["visible"].append(1 if self._visible(scan, path[-1][0], obj_id) else 0)
        oracle = 0
        for passvp in path:
            if self._visible(scan, passvp[0], obj_id):
                oracle = 1
                break
        self.scores["oracle_visible"].append(oracle)
        distance = 0
        prev = path[0]
        for curr in path[1:]:
            distance += self.distances[scan][prev[0]][curr[0]]
            prev = curr
        self.scores["trajectory_lengths"].append(distance)
        self.scores["shortest_path_lengths"].append(self.distances[scan][start][goal])

    def score(self, output_file, eval_type="whole"):
        self.scores = defaultdict(list)
        instr_ids = set(self.instr_ids)
        with open(output_file) as f:
            data = json.load(f)
        for item in data:
            if item["instr_id"] in instr_ids:
                instr_ids.remove(item["instr_id"])
                self._score_item(item["instr_id"], item, eval_type)
        assert len(instr_ids) == 0, "Missing %d of %d instruction ids from %s - not in %s" % (
            len(instr_ids),
            len(self.instr_ids),
            ",".join(self.splits),
            output_file,
        )
        if eval_type == "whole":
            assert len(self.scores["rgs"]) == len(self.instr_ids)
            num_rgs = sum(self.scores["rgs"])
        num_successes = sum(self.scores["visible"])
        oracle_successes = sum(self.scores["oracle_visible"])
        spls = []
        for visible, length, sp in zip(
            self.scores["visible"], self.scores["trajectory_lengths"], self.scores["shortest_path_lengths"]
        ):
            spls.append(sp / max(length, sp) if visible else 0)
        if eval_type == "whole":
            wrgs = []
            for rgs, length, sp in zip(
                self.scores["rgs"], self.scores["trajectory_lengths"], self.scores["shortest_path_lengths"]
            ):
                wrgs.append(sp / max(length, sp) if rgs else 0)
        summary = {
            "length": np.average(self.scores["trajectory_lengths"]),
            "success_rate": float(num_successes) / float(len(self.scores["visible"])),
            "oracle success_rate": float(oracle_successes) / float(len(self.scores["oracle_visible"])),
            "spl": np.average(spls),
        }
        if eval_type == "whole":
            summary["rgs"] = float(num_rgs) / float(len(self.scores["rgs"]))
            summary["rgspl"] = np.average(wrgs)
        return summary


def evaluate_reverie(data_dir, split, predictions_path):
    """Scores a REVERIE prediction file as eval_release.py does (``evalType='whole'``)."""
    ev = REVERIEEvaluation(data_dir, split)
    summary = ev.score(predictions_path, "whole")
    return {
        "summary": {REVERIE_KEYS[k]: float(v) for k, v in summary.items()},
        "episodes": len(ev.scores["visible"]),
        "crashed": {},
        "extensions": {},
    }


def evaluate(task, split, predictions_path, data_dir=None):
    """``evaluate_r2r`` or ``evaluate_reverie`` by task name."""
    data_dir = data_dir or default_data_dir()
    if task == "r2r":
        return evaluate_r2r(data_dir, split, predictions_path)
    if task == "reverie":
        return evaluate_reverie(data_dir, split, predictions_path)
    raise ValueError("unknown task %r" % task)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("task", choices=["r2r", "reverie"])
    ap.add_argument("split")
    ap.add_argument("predictions")
    ap.add_argument("--data", default=None)
    args = ap.parse_args(argv)
    json.dump(evaluate(args.task, args.split, args.predictions, args.data), sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
