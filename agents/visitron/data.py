"""Training data for the VISITRON navigator: examples from NDH, R2R and scripted games on procedural
houses; the three supervision modes; teacher trajectories; batching padded to the longest.

An example (:class:`NavExample`) is a dialog state and a supervision path: the navigator starts at
``path[0]`` with heading ``heading``, reads ``target`` and ``dialog`` (the env's ``"Q: ...\\nA: ...\\n"``
text) and should follow ``path`` and stop at its end.

Rollouts use :class:`gameplay.state.GameState` (the env's own rules) through :class:`Simulator`, whose
``observe`` builds the same observation dict as the env's navigator observation, so that training and
play featurize identically (:func:`agents.visitron.features.featurize_steps`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from agents.visitron.features import (
    EncoderBatch,
    StepBatch,
    VisitMemory,
    build_text,
    collate_text,
    featurize_steps,
    tags_of,
    visual_tokens,
)
from agents.visitron.model import VisitronConfig
from gameplay.state import (
    GameState,
)
from scenarios.datasets import NDHInstance, R2RPath
from scenarios.errors import ScenarioError
from scenarios.scene import DialogTurn, Game, Scene
from scenarios.sets import GameSet, load_game_set

__all__ = [
    "SUPERVISION",
    "NavExample",
    "EnvDrop",
    "dialog_text",
    "supervision_path",
    "ndh_examples",
    "r2r_examples",
    "procedural_examples",
    "scripted_examples",
    "cvdn_games",
    "cvdn_game_examples",
    "cvdn_dialog_examples",
    "Simulator",
    "teacher_toward",
    "teacher_batch",
    "extend_to_goal",
    "dedup_path",
    "encoder_batch",
]

#: Supervision modes of the CVDN literature: the human navigator's path, the oracle (planner) path, or
#: mixed (the human path when it reaches the oracle path's end after its first node, else the oracle's).
SUPERVISION = ("human", "oracle", "mixed")


@dataclass(frozen=True)
class NavExample:
    """One training example: a dialog state and the path to follow from ``path[0]``."""

    source: str
    scan: str
    target: str
    dialog: str
    path: tuple[str, ...]
    heading: float
    end_panos: tuple[str, ...]
    inst_idx: int = -1


def dialog_text(turns: Iterable[DialogTurn]) -> str:
    """NDH/CVDN dialog turns as the env's dialog text (questions ``Q:``, answers ``A:``, one per line)."""
    out = []
    for t in turns:
        text = " ".join(str(t.text).split())
        out.append(f"{'Q' if t.speaker == 'navigator' else 'A'}: {text}\n")
    return "".join(out)


def supervision_path(human: Sequence[str], oracle: Sequence[str], mode: str) -> tuple[str, ...]:
    """The path to imitate under ``mode`` (see :data:`SUPERVISION`)."""
    if mode == "human":
        return tuple(human)
    if mode == "oracle":
        return tuple(oracle)
    if mode == "mixed":
        return tuple(human) if oracle[-1] in tuple(human)[1:] else tuple(oracle)
    raise ScenarioError(f"unknown supervision {mode!r}: choose one of {', '.join(SUPERVISION)}")


def ndh_examples(instances: Iterable[NDHInstance], mode: str) -> list[NavExample]:
    """One example per NDH instance: its dialog history, start, and the ``mode`` supervision path."""
    return [
        NavExample(
            source="ndh",
            scan=i.scan,
            target=i.target,
            dialog=dialog_text(i.dialog),
            path=supervision_path(i.player_path, i.planner_path, mode),
            heading=i.start_heading,
            end_panos=i.end_panos,
            inst_idx=i.inst_idx,
        )
        for i in instances
    ]


def extend_to_goal(ex: NavExample, scene: Scene) -> NavExample:
    """``ex`` with its path continued along the shortest path from its end to the closest of its
    ``end_panos`` (unchanged when the path already ends there or no goal is reachable).

    NDH segments end where the human guide's look-ahead ended, usually short of the goal; trained to
    STOP there, the navigator stops after a few steps, while GP rewards every metre of progress
    toward the goal. Extended, STOP is taught only at the goal.
    """
    g = scene.graph
    end = ex.path[-1]
    ends = [e for e in ex.end_panos if e in g]
    if not ends or end in ends or end not in g:
        return ex
    goal, d = g.closest(end, ends)
    if not np.isfinite(d):
        return ex
    return dataclasses.replace(ex, path=tuple(ex.path) + tuple(g.shortest_path(end, goal)[1:]))


def r2r_examples(paths: Iterable[R2RPath], scans: set[str] | None = None) -> list[NavExample]:
    """One example per R2R instruction (as one guide answer, no target), in ``scans`` when given."""
    return [
        NavExample("r2r", p.scan, "", f"A: {' '.join(ins.split())}\n", p.path, p.heading, (p.path[-1],))
        for p in paths
        if scans is None or p.scan in scans
        for ins in p.instructions
    ]


def procedural_examples(
    n_houses: int, seed: int, mode: str, lookahead: int = 5, max_steps: int = 40
) -> tuple[list[NavExample], dict[str, Scene]]:
    """Dialogs played by the scripted agents on ``procedural:N:SEED`` houses (:func:`scripted_examples`)."""
    gs = load_game_set(f"procedural:{n_houses}:{seed}")
    return scripted_examples(gs, seed, mode, "procedural", lookahead, max_steps), dict(gs.scenes)


def scripted_examples(
    gs: GameSet, seed: int, mode: str, source: str, lookahead: int = 5, max_steps: int = 40
) -> list[NavExample]:
    """Dialogs played by the scripted agents on the games of ``gs``, as NDH-like examples.

    Each game is played in regular game-play (a question every 4 steps) by the dialog-following
    navigator with the template questioner and guide; every exchange gives one example: the dialog
    so far, the navigator's next steps up to the next question ("human" path) and the guide's
    look-ahead of the shortest path ("oracle" path).
    """
    from agents.scripted.guide import TemplateGuide
    from agents.scripted.navigators import FollowerNavigator
    from agents.scripted.questioner import TemplateQuestioner
    from gameplay.env import raw_env
    from gameplay.play import play_episode

    env = raw_env(
        games=gs, mode="regular", action_space="viewpoint", lookahead=lookahead, max_steps=max_steps
    )
    pols = {"navigator": FollowerNavigator(), "questioner": TemplateQuestioner(), "guide": TemplateGuide()}
    out: list[NavExample] = []
    for k, game in enumerate(gs.games):
        rec = play_episode(env, pols, seed * 1_000_003 + k, game=k)
        graph = gs.scene(game).graph
        traj = rec.trajectory
        answers = [u for u in rec.transcript if u.speaker == "guide"]
        questions = [u for u in rec.transcript if u.speaker == "questioner"]
        text = ""
        for j, (q, a) in enumerate(zip(questions, answers)):
            text += f"Q: {q.text}\nA: {a.text}\n"
            s = a.step
            if s >= len(traj):
                break
            nxt = answers[j + 1].step if j + 1 < len(answers) else len(traj) - 1
            human = tuple(traj[s : max(nxt, s) + 1])
            here = graph.idx(traj[s])
            goal, _ = graph.closest(traj[s], game.end_panos)
            oracle = tuple(graph.shortest_path(traj[s], goal)[: lookahead + 1])
            heading = game.start_heading if s == 0 else float(graph.heading[graph.idx(traj[s - 1]), here])
            out.append(
                NavExample(
                    source,
                    game.scan,
                    game.target,
                    text,
                    supervision_path(human, oracle, mode),
                    heading,
                    game.end_panos,
                )
            )
    return out


def cvdn_games(data_dir: Any, scenes: Mapping[str, Scene], exclude: set[str]) -> list[Game]:
    """The CVDN game definitions (``cvdn/house_target_tuple.json``) of the loaded houses not in
    ``exclude`` whose start and goal are connected, each with a start heading drawn per game."""
    from scenarios.scene import load_cvdn_tables

    table = load_cvdn_tables(data_dir)[2]
    out = []
    for scan in sorted(set(table) & set(scenes) - exclude):
        g = scenes[scan].graph
        for k, row in enumerate(table[scan]):
            target, start, ends = str(row[0]), str(row[1]), tuple(map(str, row[3]))
            if start not in g or not all(e in g for e in ends):
                continue
            if not np.isfinite(g.closest(start, ends)[1]):
                continue
            heading = float(np.random.default_rng([k, len(scan), sum(map(ord, scan))]).uniform(0, 2 * np.pi))
            out.append(
                Game(f"cvdn:{scan}:{k}", scan, target, start, str(row[2]), ends, heading, source="cvdn")
            )
    return out


def cvdn_game_examples(data_dir: Any, scenes: Mapping[str, Scene], exclude: set[str]) -> list[NavExample]:
    """Target-only examples from the CVDN game definitions of the loaded houses not in ``exclude``
    (:func:`cvdn_games`): no dialog, the shortest path from the start to the closest goal viewpoint
    (long trajectories, as the paper's multi-task data)."""
    out = []
    for game in cvdn_games(data_dir, scenes, exclude):
        g = scenes[game.scan].graph
        goal, _ = g.closest(game.start, game.end_panos)
        k = int(game.game_id.rsplit(":", 1)[1])
        path = tuple(g.shortest_path(game.start, goal))
        out.append(
            NavExample("cvdn", game.scan, game.target, "", path, game.start_heading, game.end_panos, k)
        )
    return out


def cvdn_dialog_examples(
    data_dir: Any, scenes: Mapping[str, Scene], exclude: set[str], seed: int, mode: str
) -> list[NavExample]:
    """Scripted dialogs (:func:`scripted_examples`) on the CVDN games of the loaded real houses not in
    ``exclude``: NDH-like examples in real house geometry, many more than the NDH instances."""
    games = cvdn_games(data_dir, scenes, exclude)
    gs = GameSet(spec="cvdn-dialog", scenes={g.scan: scenes[g.scan] for g in games}, games=games)
    return scripted_examples(gs, seed, mode, "cvdn-dialog")


# ----------------------------------------------------------------------------- simulation
#: A fixed-path walk's navigator: ``decide(slots, states, observations, infos)`` -> one action per slot.
Decide = Callable[[list[int], list[GameState], list[dict[str, Any]], list[dict[str, Any]]], list[int]]


class Simulator:
    """Examples played as games of the env: :meth:`walk` steps them through
    :class:`gameplay.play.BatchRunner` on bare envs (the path of ``gameplay play``), so the navigator
    sees exactly the env's navigator observation and the env's oracle (its ``oracle_action`` info)."""

    def __init__(self, scenes: Mapping[str, Scene], features: Any = None):
        from scenarios.features import SemanticFeatures

        self.scenes = dict(scenes)
        self.features = features if features is not None else SemanticFeatures(self.scenes)
        self._envs: dict[tuple[str, str, int], list[Any]] = {}  # (scan, action space, max_steps) -> envs

    def game(self, ex: NavExample, goal: str = "path") -> Game:
        """The example as a game; its goal is the path's end (``goal="path"``, for the teacher) or the
        example's end panoramas (``"end_panos"``). The id names the start and the goal, so that an env's
        per-game tables are never those of another goal."""
        if ex.scan not in self.scenes:
            raise ScenarioError(f"example from {ex.source} in scan {ex.scan!r}: no such scene loaded")
        ends = (ex.path[-1],) if goal == "path" else ex.end_panos
        gid = f"{ex.source}:{ex.scan}:{ex.inst_idx}|{ex.path[0]}>{','.join(ends)}"
        return Game(gid, ex.scan, ex.target, ex.path[0], "", ends, ex.heading)

    def walk(
        self,
        examples: Sequence[NavExample],
        action_space: str,
        decide: Decide,
        goal: str = "path",
        max_steps: int | None = None,
    ) -> list[GameState]:
        """Play each example as a game with ``decide`` as the navigator, all in one lockstep batch;
        returns the finished games' states. The rules: general mode (the walks never ask, so no
        partner speaks), the house's own action-space size, at most ``max_steps`` navigation actions.
        ``decide`` gets the indices (into ``examples``) of the games whose navigator moves, their states
        (read them, never apply), their observations and their infos."""
        from gameplay.play import BatchRunner

        if not examples:
            return []
        steps = int(max_steps) if max_steps is not None else 100_000
        envs = self._take_envs(examples, action_space, goal, steps)
        states: list[Any] = [None] * len(envs)
        slot_of = {id(e): k for k, e in enumerate(envs)}

        def on_start(env: Any, episode: tuple[int, int]) -> None:
            states[slot_of[id(env)]] = env.game

        policies = {"navigator": _Walker(decide, states), "questioner": _Mute(), "guide": _Mute()}
        supply = iter(envs)
        BatchRunner(lambda: next(supply), policies, len(envs)).run(
            [(0, k) for k in range(len(envs))], on_start=on_start
        )
        return states

    def _take_envs(
        self, examples: Sequence[NavExample], action_space: str, goal: str, max_steps: int
    ) -> list[Any]:
        """One bare env per example, each holding that example's game alone; the envs (and the
        observation caches in them) are kept per (house, action space, max_steps) for the next walk."""
        from gameplay.aec import raw_env

        used: dict[tuple[str, str, int], int] = {}
        out = []
        for ex in examples:
            game = self.game(ex, goal)
            key = (ex.scan, action_space, max_steps)
            pool = self._envs.setdefault(key, [])
            i = used[key] = used.get(key, -1) + 1
            if i == len(pool):
                scene = self.scenes[ex.scan]
                games = GameSet(f"walk:{ex.scan}", {ex.scan: scene}, [game])
                rules = dict(mode="general", action_space=action_space, max_steps=max_steps)
                pool.append(raw_env(games=games, features=self.features, **rules))
            env = pool[i]
            env.games.games[:] = [game]
            out.append(env)
        return out


class _Walker:
    """A :data:`Decide` as a BatchRunner policy (its games' states beside it)."""

    def __init__(self, decide: Decide, states: list[Any]):
        self.decide, self.states = decide, states

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to reset: a walk's navigator keeps its own state per game."""

    def act(
        self, observations: Sequence[dict], infos: Sequence[dict] | None = None, slots: Sequence[int] = ()
    ) -> list[int]:
        ks = list(slots)
        return self.decide(
            ks, [self.states[k] for k in ks], list(observations), list(infos or [{}] * len(ks))
        )


class _Mute:
    """The partners of a fixed-path walk: never asked, since its navigator never asks."""

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        pass

    def act(self, observations: Sequence[dict], infos: Any = None, slots: Any = None) -> list[str]:
        raise RuntimeError("a fixed-path walk asked a question: its navigator must never choose ASK")


def teacher_toward(st: GameState, nxt: int) -> int:
    """The action toward neighbour ``nxt`` (its own viewpoint: STOP): :meth:`GameState.action_toward`,
    as a ScenarioError when ``nxt`` is not a neighbour."""
    try:
        return st.action_toward(nxt)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def dedup_path(path: Sequence[str]) -> list[str]:
    """``path`` without consecutive repeats (a viewpoint listed twice in a row is one node)."""
    out: list[str] = []
    for v in path:
        if not out or out[-1] != v:
            out.append(v)
    return out


def encoder_inputs(
    tokenizer: Any, cfg: VisitronConfig, ex_target: str, dialog: str, tags: str, obs: Mapping[str, Any]
):
    """(text item, visual tokens) of one dialog state at one observation (no dialog when the model is
    the target-only ablation, ``cfg.use_dialog`` false)."""
    dialog = dialog if cfg.use_dialog else ""
    item = build_text(tokenizer, ex_target, dialog, tags_of(tags), cfg.max_text_tokens, cfg.max_tag_tokens)
    st = obs["state"]
    return item, visual_tokens(obs["observation"], float(st[2]), float(st[3]), ex_target, cfg.target_channel)


def encoder_batch(
    tokenizer: Any, cfg: VisitronConfig, items: Sequence[tuple], pad_to: int | None = None
) -> EncoderBatch:
    """Collate :func:`encoder_inputs` results (text padded to the longest, or ``pad_to``)."""
    return collate_text([i[0] for i in items], [i[1] for i in items], pad_to=pad_to)


@dataclass(frozen=True)
class EnvDrop:
    """Environmental dropout (Tan et al. 2019, "Learning to Navigate Unseen Environments: Back
    Translation with Environmental Dropout"): one episode sees its house with some feature channels
    removed, the same ones at every step, as if it were a house it has not seen.

    With the semantic features (:data:`scenarios.features.OBJECT_VOCAB` multi-hot + 3 elevation dims) a
    dropped channel is an object: its multi-hot entry is zeroed in every view and its name leaves the
    tags text, so both of the model's views of the room agree. Other features (image TSVs) drop
    channels as dropout does (kept ones scaled by 1/(1-p)). :meth:`none` changes nothing.
    """

    scale: np.ndarray | None = None  # (F,) per-channel multiplier; None = identity
    names: frozenset[str] = frozenset()  # object names removed from the tags text

    @classmethod
    def none(cls) -> EnvDrop:
        return cls()

    @classmethod
    def draw(cls, rng: np.random.Generator | None, feature_dim: int, p: float, keep: str = "") -> EnvDrop:
        """A random drop of each channel with probability ``p`` (``p == 0`` or no ``rng``: none); the
        object ``keep`` (the episode's target) is never dropped."""
        from scenarios.features import OBJECT_VOCAB

        if p <= 0 or rng is None:
            return cls()
        if not 0 < p < 1:
            raise ScenarioError(f"env_drop must be in [0, 1), not {p!r}")
        n_obj = len(OBJECT_VOCAB)
        if feature_dim == n_obj + 3:
            gone = rng.random(n_obj) < p
            gone &= np.array([n != keep.strip().lower().replace(" ", "") for n in OBJECT_VOCAB])
            scale = np.ones(feature_dim, dtype=np.float32)
            scale[:n_obj][gone] = 0.0
            return cls(scale, frozenset(n for n, g in zip(OBJECT_VOCAB, gone) if g))
        kept = rng.random(feature_dim) >= p
        return cls((kept / (1.0 - p)).astype(np.float32))

    def observe(self, obs: dict[str, Any]) -> dict[str, Any]:
        """``obs`` with its per-view features dropped (a new dict; the input is left alone)."""
        if self.scale is None:
            return obs
        return {**obs, "observation": np.asarray(obs["observation"], dtype=np.float32) * self.scale}

    def tags(self, text: str) -> str:
        """The tags text (``"ahead: sofa, tv; left: fridge"``) without the dropped objects."""
        if not self.names:
            return text
        parts = []
        for part in text.split(";"):
            where, sep, names = part.partition(":")
            kept = [
                n.strip()
                for n in (names if sep else part).split(",")
                if n.strip() and n.strip() not in self.names
            ]
            if kept:
                parts.append(f"{where.strip()}: {', '.join(kept)}" if sep else ", ".join(kept))
        return "; ".join(parts)


class _TeacherWalk:
    """Teacher forcing of one example: follow its path (then STOP), keeping what the navigator saw
    (through its :class:`EnvDrop`), the actions, the encoder input and the visited flags."""

    def __init__(self, ex: NavExample, sim: Simulator, tokenizer: Any, cfg: VisitronConfig, drop: EnvDrop):
        self.ex, self.tokenizer, self.cfg, self.drop = ex, tokenizer, cfg, drop
        self.path = [sim.scenes[ex.scan].graph.idx(v) for v in dedup_path(ex.path)]
        self.i = 0  # the path node reached
        self.nxt: int | None = None  # the node the last action headed for
        self.obs: list[dict] = []
        self.acts: list[int] = []
        self.flags: list[np.ndarray] = []
        self.enc_item: Any = None
        self.mem = VisitMemory()

    def step(self, st: GameState, obs: dict[str, Any]) -> int:
        """The teacher's action at ``st`` (whose env observation is ``obs``), kept with what it saw."""
        if self.nxt is not None and st.pos == self.nxt:
            self.i += 1
        obs = self.drop.observe(obs)
        if not self.obs:
            ex = self.ex
            tags = self.drop.tags(obs["tags"])
            self.enc_item = encoder_inputs(self.tokenizer, self.cfg, ex.target, ex.dialog, tags, obs)
        path, i = self.path, self.i
        self.nxt = path[i + 1] if i + 1 < len(path) else st.pos
        a = teacher_toward(st, self.nxt)
        self.obs.append(obs)
        self.acts.append(a)
        if self.cfg.visited_channel:  # the flags as the agent saw them at this step, before moving
            self.flags.append(self.mem.flags(obs))
            self.mem.moved(obs, a)
        return a


def padded_steps(
    per_obs: Sequence[Sequence[Mapping[str, Any]]],
    per_act: Sequence[Sequence[int]],
    flags: list[np.ndarray],
    cfg: VisitronConfig,
    per_target: Sequence[Sequence[int]] | None = None,
) -> tuple[StepBatch, torch.Tensor, torch.Tensor]:
    """The walks' steps padded to the longest: (steps (B, T, ...), previous-action inputs, targets (B, T)).

    ``per_act`` are the actions taken (they give the next step's previous-action input); the targets
    are ``per_target`` (default: the actions taken, as in teacher forcing), -100 on padding."""
    per_target = per_act if per_target is None else per_target
    space = cfg.action_space
    b = len(per_act)
    n_t = max(len(a) for a in per_act)
    flat = [o for ol in per_obs for o in ol]
    k = max(len(o["candidates"]) for o in flat)
    fs = featurize_steps(
        flat, space, n_cand=k, use_target=cfg.target_channel, visited=flags if cfg.visited_channel else None
    )
    a_dim = fs.mask.shape[1]
    pano = np.zeros((b, n_t) + fs.pano.shape[1:], dtype=np.float32)
    cand = np.zeros((b, n_t) + fs.cand.shape[1:], dtype=np.float32)
    mask = np.zeros((b, n_t, a_dim), dtype=bool)
    mask[:, :, 0] = True  # padding steps: STOP legal (ignored by the loss)
    bits = np.zeros((b, n_t, fs.bits.shape[1]), dtype=np.float32)
    targets = np.full((b, n_t), -100, dtype=np.int64)
    if space == "viewpoint":
        prev = np.zeros((b, n_t, cfg.cand_dim), dtype=np.float32)
    else:
        prev = np.full((b, n_t), 6, dtype=np.int64)
    j = 0
    for bi, (acts, tgts) in enumerate(zip(per_act, per_target)):
        n = len(acts)
        sl = slice(j, j + n)
        pano[bi, :n], cand[bi, :n] = fs.pano[sl], fs.cand[sl]
        mask[bi, :n], bits[bi, :n] = fs.mask[sl], fs.bits[sl]
        targets[bi, :n] = tgts
        for t in range(1, n):
            a = acts[t - 1]
            if space == "viewpoint":
                prev[bi, t] = fs.cand[j + t - 1, a - 2] if a >= 2 else 0.0
            else:
                prev[bi, t] = min(a, 5)
        j += n
    steps = StepBatch(*(torch.from_numpy(x) for x in (pano, cand, mask, bits)))
    return steps, torch.from_numpy(prev), torch.from_numpy(targets)


def teacher_batch(
    examples: Sequence[NavExample],
    sim: Simulator,
    tokenizer: Any,
    cfg: VisitronConfig,
    max_steps: int,
    env_drop: float = 0.0,
    rng: np.random.Generator | None = None,
) -> tuple[dict[str, Any], torch.Tensor]:
    """Teacher-forced batch: follow each example's path (then STOP) in the env's rules, recording the
    observations and actions. Returns (batch for :meth:`VisitronNavigator.forward`, targets (B, T)).
    ``env_drop`` > 0 (with ``rng``): each example sees its house through its own :class:`EnvDrop`."""
    drops = [EnvDrop.draw(rng, cfg.feature_dim, env_drop, keep=ex.target) for ex in examples]
    walks = [_TeacherWalk(ex, sim, tokenizer, cfg, d) for ex, d in zip(examples, drops)]

    def decide(slots: list[int], states: list[GameState], obs: list[dict], infos: list[dict]) -> list[int]:
        return [walks[k].step(st, o) for k, st, o in zip(slots, states, obs)]

    sim.walk(examples, cfg.action_space, decide, max_steps=max_steps)
    per_obs, per_act = [w.obs for w in walks], [w.acts for w in walks]
    enc_items = [w.enc_item for w in walks]
    flags = [f for w in walks for f in w.flags]  # visited flags per step (visited_channel)
    steps, prev, targets = padded_steps(per_obs, per_act, flags, cfg)
    batch = {"encoder": encoder_batch(tokenizer, cfg, enc_items), "steps": steps, "prev": prev}
    return batch, targets
