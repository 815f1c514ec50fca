"""Experiments over many runs: the run grid (grid.py: methods x scenarios x seeds x named recipes, and the
rule that reuses a committed run of the same recipe), the sweep that trains and evaluates a grid on a pool
(sweep.py, `sumo-svo sweep`), and evaluation episodes split over a pool (episodes.py, `eval --workers`).
The pool itself, local processes or Ray, is sumo_svo.pool; the tables come from sumo_svo.analysis.
"""
