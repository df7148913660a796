"""Agents for the CVDN game: baselines (:mod:`agents.baselines`), asking policies
(:mod:`agents.asking`) and a person at the terminal (:mod:`agents.human`).

Importing this package is light (numpy only): modules that need torch are imported by name, when a
policy that needs them is resolved (see :mod:`gameplay.policy`).
"""
