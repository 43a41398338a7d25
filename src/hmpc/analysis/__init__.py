"""Analyses on top of the simulation: Monte Carlo campaigns, reports, and the chapter 6
stability analysis (:mod:`hmpc.analysis.stability`, figures in
:mod:`hmpc.plots.stability`).
"""
