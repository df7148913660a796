"""Scripted agents (numpy only): navigators, the template guide and questioner, their shared language,
and a person at the terminal (:mod:`agents.scripted.human`)."""
