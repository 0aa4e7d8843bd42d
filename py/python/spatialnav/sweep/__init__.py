"""Ablation sweeps: a TOML spec resolved into cells, each cell one resumable rollout through the
one runner, gathered into the paper's tables with confidence intervals, plots, and an estimate of
what a sweep costs before it runs.

Design: the spec is resolved and checked in one place (:mod:`.spec`) before anything runs; a cell
is a complete rollout configuration named by the hash of that configuration, so a rerun finds its
cells and the runner's own resume finds their episodes. Tables come from per-episode records,
never from summaries (:mod:`.stats`, :mod:`.tables`); plots (:mod:`.plots`, matplotlib) and Ray
(:mod:`.ray_backend`) are optional extras.
"""
