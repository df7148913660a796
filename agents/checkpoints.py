"""One rule for where a checkpoint is: a checkpoint folder itself, or a training run's ``--out`` folder.

Every trainer writes its run into ``--out DIR``; wherever a checkpoint is taken (``--checkpoint DIR``,
``visitron:DIR``, ``learned:DIR``, ``seq2seq:DIR``, ``--navigator DIR``, ``init=DIR``) the run folder
loads as the checkpoint the trainer chose, and the folders inside it stay addressable
(``DIR/best``, ``DIR/last``):

============  =======================================  ==========================================
kind          trained by                               ``DIR`` is
============  =======================================  ==========================================
navigator     ``gameplay train navigator``, ``gameplay  ``DIR/best`` (best validation GP), else
              train finetune``                          ``DIR/last``
encoder       ``gameplay train pretrain``               ``DIR/encoder`` (the last step)
asker         ``gameplay train asker``                  ``DIR`` itself (the epoch of lowest
                                                        validation loss)
seq2seq       ``gameplay train guide|questioner``       ``DIR/best`` (lowest validation loss),
                                                        else ``DIR/last``
============  =======================================  ==========================================

Nothing here imports torch: it only looks at which files a folder holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from scenarios.errors import ScenarioError

__all__ = ["CheckpointKind", "KINDS", "WrongCheckpointError", "resolve_checkpoint", "checkpoint_kind"]


@dataclass(frozen=True)
class CheckpointKind:
    """What a checkpoint of one kind holds, and where a training run keeps it."""

    name: str
    "how messages call it"
    files: tuple[str, ...]
    "files that a checkpoint folder of this kind holds"
    run_order: tuple[str, ...]
    "the folders of a training run, in order of preference, that hold the run's checkpoint"
    trainer: str
    "the command that trains one"


KINDS: dict[str, CheckpointKind] = {
    "navigator": CheckpointKind(
        "VISITRON navigator",
        ("config.json", "model.safetensors"),
        ("best", "last"),
        "gameplay train navigator`, `gameplay train dagger` or `gameplay train finetune",
    ),
    "encoder": CheckpointKind(
        "pre-trained encoder (BERT)", ("config.json",), ("encoder",), "gameplay train pretrain"
    ),
    "asker": CheckpointKind("asking head", ("asker.json", "asker.safetensors"), (), "gameplay train asker"),
    "seq2seq": CheckpointKind(
        "seq2seq", ("seq2seq_config.json", "model.safetensors"), ("best", "last"), "gameplay train guide"
    ),
}


class WrongCheckpointError(ScenarioError):
    """A folder that is neither a checkpoint of the kind asked for nor a training run holding one."""


def _a(name: str) -> str:
    return ("an " if name[:1] in "aeiou" else "a ") + name


def _holds(folder: Path, kind: CheckpointKind) -> bool:
    return all((folder / f).is_file() for f in kind.files)


def _is_navigator(folder: Path) -> bool:
    """A VISITRON checkpoint, told from a BERT encoder folder (same file names) by its config."""
    import json

    try:
        info = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(info, dict) and isinstance(info.get("config"), dict)


def _matches(folder: Path, kind: str) -> bool:
    if not _holds(folder, KINDS[kind]):
        return False
    if kind in ("navigator", "encoder"):  # both hold a config.json
        return _is_navigator(folder) == (kind == "navigator")
    return True


def checkpoint_kind(folder: str | Path) -> str | None:
    """The kind of checkpoint ``folder`` is, or holds as a training run; None when it is neither."""
    p = Path(folder).expanduser()
    for name, kind in KINDS.items():
        if _matches(p, name) or any(_matches(p / sub, name) for sub in kind.run_order):
            return name
    return None


def resolve_checkpoint(path: str | Path, kind: str) -> Path:
    """The checkpoint folder of kind ``kind`` that ``path`` names: ``path`` itself when it is one, else
    the training run's choice inside it (the table above). A folder of another kind, or none, is a
    :class:`WrongCheckpointError` that says what it is and which command trains the kind asked for."""
    if kind not in KINDS:
        raise ValueError(f"unknown checkpoint kind {kind!r}; kinds: {sorted(KINDS)}")
    want = KINDS[kind]
    p = Path(path).expanduser()
    if _matches(p, kind):
        return p
    for sub in want.run_order:
        if _matches(p / sub, kind):
            return p / sub
    if not p.exists():
        raise WrongCheckpointError(f"{p}: no such {want.name} checkpoint (the folder does not exist)")
    other = checkpoint_kind(p)
    where = " or a training run holding one (" + ", ".join(f"{s}/" for s in want.run_order) + ")"
    what = f"it holds {_a(KINDS[other].name)} checkpoint" if other else "it holds none"
    raise WrongCheckpointError(
        f"{p}: not {_a(want.name)} checkpoint{where if want.run_order else ''}; {what}. Train one with "
        f"`{want.trainer}`"
    )
