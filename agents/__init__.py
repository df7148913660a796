"""Agents for the CVDN game, one package a model: :mod:`agents.scripted` (baselines, human play),
:mod:`agents.asking` (asking policies and the learned head), :mod:`agents.visitron`,
:mod:`agents.seq2seq` and :mod:`agents.finetune`; shared helpers at the top (:mod:`agents.config`,
:mod:`agents.text`, :mod:`agents.checkpoints`).

Importing this package (or ``agents.scripted``, ``agents.asking``) is light (numpy only): modules that
need torch are imported by name, when a policy that needs them is resolved (see :mod:`gameplay.policy`).
"""
