"""Asking: when the navigator asks (:mod:`agents.asking.policies`, numpy only) and the learned asking
head (:mod:`agents.asking.head`, its :mod:`~agents.asking.train` and :mod:`~agents.asking.eval`; torch)."""
