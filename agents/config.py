"""Typed training configs (CleanRL style): a dataclass whose field docstrings document each knob,
filled from a YAML file plus ``--set key=value`` overrides, with unknown keys rejected by name.

Field docs are the string literal right after each field in the class body (as attribute docstrings)::

    @dataclass
    class Config:
        lr: float = 1e-4
        "learning rate of AdamW"
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import textwrap
import typing
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import yaml

from scenarios.errors import DataFileError, ScenarioError, one_line

__all__ = [
    "run_trainer",
    "claim_out",
    "load_config",
    "field_docs",
    "describe_config",
    "config_to_dict",
    "lr_at",
    "check_lr_schedule",
    "LR_SCHEDULES",
]

C = TypeVar("C")


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass's fields (the string after each field)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs = {}
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name):
            if (
                isinstance(b, ast.Expr)
                and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)
            ):
                docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def describe_config(cls: type) -> str:
    """A ``--help``-style listing of a config dataclass: name, type, default and doc of each field."""
    docs = field_docs(cls)
    hints = typing.get_type_hints(cls)
    lines = [f"{cls.__name__} fields (YAML keys or --set KEY=VALUE):"]
    for f in dataclasses.fields(cls):
        default = (
            f.default
            if f.default is not dataclasses.MISSING
            else (
                f.default_factory() if f.default_factory is not dataclasses.MISSING else "(required)"  # type: ignore[misc]
            )
        )
        t = getattr(hints.get(f.name), "__name__", str(hints.get(f.name)))
        lines.append(f"  {f.name} ({t}, default {default!r})")
        if f.name in docs:
            lines.append(f"      {docs[f.name]}")
    return "\n".join(lines)


def _coerce(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], where) if inner else value
    if hint is bool:
        if isinstance(value, str):
            if value.lower() in ("1", "true", "yes", "on"):
                return True
            if value.lower() in ("0", "false", "no", "off"):
                return False
            raise ScenarioError(f"{where}: expected a boolean, got {value!r}")
        return bool(value)
    if hint in (int, float, str):
        try:
            return hint(value)
        except (TypeError, ValueError, OverflowError):  # OverflowError: int(inf)
            raise ScenarioError(f"{where}: expected {hint.__name__}, got {value!r}") from None
    if origin in (list, tuple):
        if isinstance(value, str):
            value = [v for v in value.split(",") if v]
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{where}: expected a list, got {value!r}")
        inner = args[0] if args else Any
        items = [_coerce(v, inner, where) if inner is not Any else v for v in value]
        return tuple(items) if origin is tuple else items
    return value


def load_config(
    cls: type[C], path: str | Path | None = None, overrides: list[str] | None = None, **extra: Any
) -> C:
    """Build ``cls`` from a YAML file, then ``KEY=VALUE`` overrides, then keyword arguments (non-None).

    An unknown key or a value of the wrong type is a :class:`ScenarioError` naming the file and key.
    """
    data: dict[str, Any] = {}
    where = "config"
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise DataFileError(p, "config file not found")
        try:
            loaded = yaml.safe_load(p.read_text()) or {}
        except UnicodeDecodeError:
            raise DataFileError(p, "not a UTF-8 text file") from None
        except (yaml.YAMLError, ValueError, RecursionError) as exc:  # ValueError: a 5,000-digit number
            raise DataFileError(p, f"not valid YAML ({one_line(exc)})") from None
        if not isinstance(loaded, dict):
            raise DataFileError(p, "expected a mapping of config keys")
        data.update(loaded)
        where = str(p)
    for item in overrides or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError(f"--set {item!r}: expected KEY=VALUE")
        try:
            data[key.strip()] = yaml.safe_load(value)
        except (yaml.YAMLError, ValueError, RecursionError) as exc:
            raise ScenarioError(f"--set {item!r}: not valid YAML ({one_line(exc)})") from None
    data.update({k: v for k, v in extra.items() if v is not None})
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields), key=str)  # YAML keys may be numbers, None...
    if unknown:
        raise ScenarioError(f"{where}: unknown config key(s) {unknown}; valid keys: {sorted(fields)}")
    hints = typing.get_type_hints(cls)
    values = {k: _coerce(v, hints[k], f"{where}: key {k!r}") for k, v in data.items()}
    try:
        return cls(**values)
    except (ScenarioError, ValueError) as exc:  # the class's own checks (__post_init__)
        raise ScenarioError(f"{where}: {exc}") from None


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A plain dict of a config dataclass (for saving beside a checkpoint)."""
    return dataclasses.asdict(cfg)


def changed_fields(saved: dict[str, Any], cfg: Any, ignore: typing.Iterable[str] = ()) -> list[str]:
    """The keys (sorted) where a run's saved config dict and config dataclass ``cfg`` disagree, except
    ``ignore`` (what a resumed run may change). A field added since the run was saved counts as its
    default, so older runs still resume; a saved key that is no longer a field counts as changed."""
    now = config_to_dict(cfg)
    defaults = {
        f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        for f in dataclasses.fields(cfg)
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    }
    old = {**defaults, **saved}
    skip = set(ignore)
    return sorted(k for k in set(old) | set(now) if k not in skip and old.get(k) != now.get(k))


def open_run(out: Path, cfg: Any, resumable: typing.Iterable[str] = ()) -> bool:
    """Create ``out`` and write its ``train_config.json`` (whole); True when ``OUT/last`` resumes. A
    resumed run's saved config must be ``cfg`` but for the ``resumable`` fields, else a one-line error."""
    import json

    from agents.checkpoints import write_file

    out.mkdir(parents=True, exist_ok=True)
    saved = out / "train_config.json"
    resume = (out / "last" / "trainer_state.pt").is_file()
    if resume and saved.is_file():
        diff = changed_fields(json.loads(saved.read_text()), cfg, resumable)
        if diff:
            raise ScenarioError(
                f"{out} holds a run with a different config ({', '.join(diff)} differ); use another --out"
            )
    write_file(saved, json.dumps(config_to_dict(cfg), indent=2) + "\n")
    return resume


#: Learning-rate schedules of the training configs (``lr_schedule``).
LR_SCHEDULES = ("constant", "cosine")


def check_lr_schedule(schedule: str) -> None:
    """Raise ScenarioError naming ``lr_schedule`` unless ``schedule`` is one of :data:`LR_SCHEDULES`."""
    if schedule not in LR_SCHEDULES:
        raise ScenarioError(f"lr_schedule must be one of {', '.join(LR_SCHEDULES)}, not {schedule!r}")


def lr_at(step: int, total: int, warmup: int, peak: float, schedule: str = "cosine") -> float:
    """Learning rate at ``step`` of ``total``: linear warm-up over ``warmup`` steps, then ``peak``
    (``constant``) or a cosine decay to 10 % of ``peak`` (``cosine``)."""
    check_lr_schedule(schedule)
    if step < warmup:
        return peak * (step + 1) / warmup
    if schedule == "constant":
        return peak
    t = (step - warmup) / max(1, total - warmup)
    return peak * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, t))))


@contextmanager
def claim_out(out: str | Path, name: str) -> Iterator[Path]:
    """Hold a trainer's ``--out`` folder for ``gameplay train NAME`` (created; yields it as a Path).

    Another live process holding it is a :class:`gameplay.lock.FolderInUse` (one line, exit 2), so
    two trainers never write one run folder; the lock goes when this process ends, even by SIGKILL.
    What a killed checkpoint write left behind is tidied first (:func:`agents.checkpoints.recover_run`).

    A write into it that fails for want of space or permission (a full disk, a read-only folder),
    there or in the trainer, is an :class:`agents.checkpoints.OutputError`: one line (exit status 2),
    and what the folder held stays as it was."""
    from agents.checkpoints import output_error, recover_run
    from gameplay.lock import folder_lock

    try:
        with folder_lock(out, f"gameplay train {name}") as folder:
            recover_run(folder)
            yield folder
    except Exception as exc:
        failure = output_error(exc, Path(out).expanduser(), folder=Path(out).expanduser())
        if failure is None or failure is exc:
            raise
        raise failure from exc


def run_trainer(args: Any, cls: type[C], name: str, fit: Any, **extra: Any) -> int:
    """The body of a ``gameplay train NAME`` command: ``--show-config`` lists the fields of ``cls``;
    else ``--out`` is required (exit 2), the config is read from ``--config``, ``--set`` and ``extra``
    (non-None), and ``fit(cfg, data_dir, out)`` runs holding ``--out`` (:func:`claim_out`); its summary
    is printed as one JSON line."""
    import json
    import sys

    from agents.visitron.eval import default_data_dir

    if getattr(args, "show_config", False):
        print(describe_config(cls))
        return 0
    if not getattr(args, "out", None):
        print(f"gameplay train {name}: --out DIR is required", file=sys.stderr)
        return 2
    cfg = load_config(cls, args.config, getattr(args, "overrides", None), **extra)
    with claim_out(args.out, name):
        summary = fit(cfg, default_data_dir(getattr(args, "data", None)), Path(args.out))
    print(json.dumps(summary))
    return 0
