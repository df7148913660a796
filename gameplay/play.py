"""Playing games: ``play_episode`` (one episode, a loop as plain as OpenSpiel's ``evaluate_bots``) and
``BatchRunner`` (many episodes in lockstep, one policy call per role per round).

Both give the same :class:`~gameplay.record.EpisodeRecord` for the same (game, seed): policies are
reset per episode with that seed, and the rules are deterministic.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from gameplay.record import EpisodeRecord

__all__ = ["play_episode", "BatchRunner", "Episode", "reset_policies"]

#: One episode to play: (game index in the env's game set, seed).
Episode = tuple[int, int]


def reset_policies(
    policies: Mapping[str, Any], seeds: Sequence[int], slots: Sequence[int] | None = None
) -> None:
    """Reset each distinct policy object once (one object may play several roles)."""
    seen: set[int] = set()
    for p in policies.values():
        if id(p) not in seen:
            seen.add(id(p))
            p.reset(seeds, slots)


def play_episode(
    env: Any, policies: Mapping[str, Any], seed: int, game: int | str | None = None
) -> EpisodeRecord:
    """Play one episode of ``env`` with one policy per agent; returns its record."""
    env.reset(seed=seed, options=None if game is None else {"game": game})
    reset_policies(policies, [seed])
    record = None
    for agent in env.agent_iter():
        obs, _, terminated, truncated, info = env.last()
        if terminated or truncated:
            record = info["record"]
            env.step(None)
        else:
            env.step(policies[agent].act([obs], [info], [0])[0])
    return record


class BatchRunner:
    """Plays episodes ``batch_size`` at a time in lockstep on bare environments.

    Each round, every role whose turn it is in some episodes is asked once, with the observations of
    all of them, so a neural policy does one batched forward pass per round. A policy whose call costs
    about the same for one episode as for many (a decoder generating an utterance token by token) can
    say so with a true ``gathers_batch`` attribute: its role then waits while any other role can move,
    so that it is asked once for all the episodes that reach it. The records are the same either way
    (every policy is seeded per episode); only the batches change.

    Args:
        make_env: builds one bare (``raw_env``) environment; called ``batch_size`` times.
        policies: role -> policy.
        batch_size: episodes in flight.
    """

    def __init__(self, make_env: Callable[[], Any], policies: Mapping[str, Any], batch_size: int = 32):
        self.envs = [make_env() for _ in range(batch_size)]
        self.policies = dict(policies)
        self.batch_size = batch_size

    def run(
        self,
        episodes: Iterable[Episode],
        on_record: Callable[[Episode, EpisodeRecord], None] | None = None,
        on_start: Callable[[Any, Episode], None] | None = None,
        on_step: Callable[[int, Any, str, Any], None] | None = None,
    ) -> list[EpisodeRecord]:
        """Play every (game, seed) episode; records come back in input order (and go to ``on_record``
        as each episode ends). ``on_start(env, episode)`` runs right after each episode's reset, before
        any policy sees it: a fixed-dialog evaluation sets ``env.game.dialog_text`` there.
        ``on_step(slot, env, agent, action)`` runs right after each step, before a finished episode's
        slot is given the next one: a trainer reads ``env.rewards[agent]`` and ``env.game`` there."""
        todo = list(episodes)
        results: list[EpisodeRecord | None] = [None] * len(todo)
        nxt = 0
        slot_job: list[int | None] = [None] * len(self.envs)
        policies = self.policies

        def start(slot: int) -> None:
            nonlocal nxt
            if nxt >= len(todo):
                slot_job[slot] = None
                return
            game, seed = todo[nxt]
            slot_job[slot] = nxt
            nxt += 1
            self.envs[slot].reset(seed=seed, options={"game": game})
            if on_start is not None:
                on_start(self.envs[slot], todo[slot_job[slot]])
            reset_policies(policies, [seed], [slot])

        patient = {a for a, p in policies.items() if getattr(p, "gathers_batch", False)}
        reset_policies(policies, [])
        for s in range(len(self.envs)):
            start(s)
        while any(j is not None for j in slot_job):
            by_agent: dict[str, list[int]] = {}
            for s, job in enumerate(slot_job):
                if job is not None:
                    by_agent.setdefault(self.envs[s].agent_selection, []).append(s)
            if patient and any(a not in patient for a in by_agent):
                by_agent = {a: slots for a, slots in by_agent.items() if a not in patient}
            for agent, slots in by_agent.items():
                envs = [self.envs[s] for s in slots]
                obs = [e.observe(agent) for e in envs]
                infos = [e.infos[agent] for e in envs]
                actions = policies[agent].act(obs, infos, slots)
                for s, e, a in zip(slots, envs, actions):
                    e.step(a)
                    if on_step is not None:
                        on_step(s, e, agent, a)
                    if e.game.done:
                        rec = e.infos[agent]["record"]
                        job = slot_job[s]
                        results[job] = rec
                        if on_record is not None:
                            on_record(todo[job], rec)
                        start(s)
        return results  # type: ignore[return-value]
