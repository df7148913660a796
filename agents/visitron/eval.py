"""``gameplay eval navigator``: roll a navigator out on NDH instances and score it like ``gameplay score``.

Each instance is played in the real env (:class:`gameplay.env.raw_env`) from its start viewpoint and
heading, with its dialog history as the (fixed) dialog text and its end panoramas as the goal; the
navigator acts until it stops or ``max_steps`` navigation actions. The trajectories are written in the
leaderboard format and scored with :func:`gameplay.score.score_predictions`, so the printed figures
are exactly what ``gameplay score`` gives for the written file.

``--checkpoint`` is a VISITRON checkpoint directory, several joined by ``+`` (an ensemble that acts on
the mean of their action probabilities), or a navigator name for baselines (``random``,
``target-only``, ``follower``...), played in viewpoint selection.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.checkpoints import resolve_checkpoint
from scenarios.datasets import NDHInstance, read_ndh
from scenarios.errors import ScenarioError
from scenarios.scene import Game, Scene, load_matterport_scene
from scenarios.sets import GameSet

__all__ = [
    "end_line",
    "FixedDialogRunner",
    "instance_games",
    "load_scenes",
    "rollout",
    "evaluate",
    "main",
    "default_data_dir",
]


def default_data_dir(data: str | None) -> Path:
    """``--data``, else $CVDN_DATA, else ``../shared/data`` beside the repository."""
    if data:
        return Path(data).expanduser()
    if os.environ.get("CVDN_DATA"):
        return Path(os.environ["CVDN_DATA"])
    return Path(__file__).resolve().parents[3] / "shared" / "data"


def end_line(text: str) -> str:
    """``fixed_dialog_end`` as the dialog's last line, a turn of the navigator's (``Q: ...``; the encoder
    reads it as a turn of its own), ``""`` for none."""
    text = " ".join(str(text).split())
    return f"Q: {text}\n" if text else ""


def instance_games(instances: Sequence[NDHInstance]) -> list[Game]:
    """One game per NDH instance: start = its start viewpoint and heading, goal = its end panoramas."""
    return [
        Game(
            game_id=f"ndh-instance:{i.inst_idx}",
            scan=i.scan,
            target=i.target,
            start=i.start_pano,
            end_region="",
            end_panos=i.end_panos,
            start_heading=i.start_heading,
            dialog=i.dialog,
            source="ndh-instance",
        )
        for i in instances
    ]


def load_scenes(
    data_dir: str | Path, scans: Sequence[str], cache: dict[str, Scene] | None = None
) -> dict[str, Scene]:
    """The real houses of ``scans`` (each loaded once; ``cache`` shares them between calls)."""
    cache = {} if cache is None else cache
    for s in dict.fromkeys(scans):
        if s not in cache:
            cache[s] = load_matterport_scene(data_dir, s, with_games=False)
    return {s: cache[s] for s in scans}


class _FixedDialog:
    """The questioner of a fixed-dialog episode: the dialog is given, so a question is an error."""

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to reset."""

    def act(self, observations: Sequence[Any], infos: Sequence[Any], slots: Sequence[int]) -> list[str]:
        raise RuntimeError(
            "the navigator asked a question; a static NDH evaluation or described route has a fixed "
            "dialog (use a navigator that does not ask)"
        )


class FixedDialogRunner:
    """A :class:`gameplay.play.BatchRunner` of ``navigator`` on ``games`` in general mode with no
    questions: episode (k, seed) starts with ``dialogs[k]`` as its dialog text (static NDH evaluation;
    the described-route episodes of game-play training, agents/dagger/routes.py)."""

    def __init__(
        self,
        games: GameSet,
        dialogs: Sequence[str],
        navigator: Any,
        batch: int,
        action_space: str = "viewpoint",
        max_steps: int = 20,
        features: Any = None,
    ):
        from gameplay.env import raw_env
        from gameplay.play import BatchRunner
        from scenarios.features import SemanticFeatures

        self.dialogs = list(dialogs)
        feats = features if features is not None else SemanticFeatures(games.scenes)

        def make_env() -> Any:
            return raw_env(
                games=games, features=feats, mode="general", action_space=action_space, max_steps=max_steps
            )

        policies = {"navigator": navigator, "questioner": _FixedDialog()}
        self.runner = BatchRunner(make_env, policies, max(1, min(batch, len(games))))

    def _start(self, env: Any, episode: tuple[int, int]) -> None:
        env.game.dialog_text = self.dialogs[episode[0]]

    def run(self, episodes: Sequence[tuple[int, int]]) -> list:
        """Play (game index, seed) episodes; their records, in input order."""
        return self.runner.run(list(episodes), on_start=self._start)


def rollout(
    policy: Any,
    instances: Sequence[NDHInstance],
    scenes: dict[str, Scene],
    action_space: str = "viewpoint",
    max_steps: int = 20,
    batch_size: int = 32,
    features: Any = None,
    dialog_end: str = "",
) -> list[dict]:
    """Play ``policy`` on each instance in the env (:class:`gameplay.play.BatchRunner`, ``batch_size``
    at a time, each episode seeded with its ``inst_idx`` and given its fixed dialog, ``dialog_end``
    appended as its last line: the navigator's ``fixed_dialog_end``); leaderboard predictions."""
    from agents.visitron.data import dialog_text

    games = instance_games(instances)
    gs = GameSet(spec="ndh-instances", scenes={g.scan: scenes[g.scan] for g in games}, games=games)
    dialogs = [dialog_text(i.dialog) + end_line(dialog_end) for i in instances]
    runner = FixedDialogRunner(gs, dialogs, policy, batch_size, action_space, max_steps, features)
    records = runner.run([(k, i.inst_idx) for k, i in enumerate(instances)])
    preds = []
    for k, rec in enumerate(records):
        g = gs.scenes[games[k].scan].graph
        idx = [g.idx(v) for v in rec.trajectory]
        traj = [
            [v, round(float(g.heading[idx[t - 1], idx[t]]) if t else float(games[k].start_heading), 6), 0.0]
            for t, v in enumerate(rec.trajectory)
        ]
        preds.append({"inst_idx": instances[k].inst_idx, "trajectory": traj})
    return preds


def evaluate(
    policy: Any,
    ndh_path: str | Path,
    data_dir: str | Path,
    path_type: str = "planner_path",
    action_space: str = "viewpoint",
    max_steps: int = 20,
    batch_size: int = 32,
    instances: Sequence[NDHInstance] | None = None,
    scene_cache: dict[str, Scene] | None = None,
    features: Any = None,
) -> tuple[dict, list[dict]]:
    """Roll out on the instances of ``ndh_path`` (or the given subset of them) and score them with
    :func:`gameplay.score.score_predictions`. Returns (summary, predictions)."""
    from gameplay.score import score_predictions

    insts = list(instances) if instances is not None else read_ndh(ndh_path)
    scenes = load_scenes(data_dir, [i.scan for i in insts], scene_cache)
    end = getattr(getattr(policy, "cfg", None), "fixed_dialog_end", "")  # (a VISITRON navigator's)
    preds = rollout(policy, insts, scenes, action_space, max_steps, batch_size, features, end)
    summary, _ = score_predictions(ndh_path, preds, data_dir, path_type)
    return summary, preds


def _policy_for(spec: str) -> tuple[Any, str, int, Any]:
    """(policy, action space, max steps, feature store) for a checkpoint directory, several joined by
    ``+`` (an ensemble), or a navigator name."""
    dirs = [Path(d) for d in spec.split("+")]
    if all(d.is_dir() for d in dirs):
        from agents.visitron.policy import visitron_navigator

        dirs = [resolve_checkpoint(d, "navigator") for d in dirs]
        pol = visitron_navigator("+".join(str(d) for d in dirs))
        tsvs = {json.loads((d / "config.json").read_text()).get("features_tsv") or "" for d in dirs}
        if len(tsvs) > 1:
            raise ScenarioError(
                f"--checkpoint {spec}: the checkpoints were trained on different features {sorted(tsvs)}"
            )
        feats = None
        if tsvs != {""}:
            from scenarios.features import ImageFeatureTSV

            feats = ImageFeatureTSV(tsvs.pop())
        return pol, pol.cfg.action_space, pol.cfg.max_steps, feats
    if len(dirs) > 1:
        missing = [str(d) for d in dirs if not d.is_dir()]
        raise ScenarioError(f"--checkpoint {spec}: not checkpoint directories: {', '.join(missing)}")
    from gameplay.policy import resolve

    return resolve("navigator", spec), "viewpoint", 20, None


def main(args: argparse.Namespace) -> int:
    """The command: print the metrics as one JSON object; write ``--predictions`` when given."""
    data = default_data_dir(getattr(args, "data", None))
    policy, space, max_steps, feats = _policy_for(args.checkpoint)
    summary, preds = evaluate(
        policy,
        args.ndh,
        data,
        path_type=getattr(args, "path_type", "planner_path") or "planner_path",
        action_space=space,
        max_steps=max_steps,
        batch_size=int(getattr(args, "batch_size", 32) or 32),
        features=feats,
    )
    if getattr(args, "predictions", None):
        out = Path(args.predictions)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.tmp")
        tmp.write_text(json.dumps(preds) + "\n")
        os.replace(tmp, out)
    json.dump(summary, sys.stdout)
    sys.stdout.write("\n")
    return 0
