"""Tournament specs: a YAML file naming lineups of agents, the game sets they play and the rules.

Example (``scenarios/tournaments/demo.yaml`` is a full one)::

    scenarios: [procedural:30]        # game-set specs (see scenarios.sets)
    seeds: 2                          # episodes per game (seed indices 0..seeds-1)
    mode: general                     # game rules, shared by every lineup ...
    max_steps: 40
    lineups:
      - name: follower-every4
        navigator: follower
        asking: every:4               # general mode only
      - name: follower-regular
        navigator: follower
        mode: regular                 # ... unless a lineup overrides them
      - navigator: random             # name defaults to a label built from the agents

Top-level keys: ``lineups``, ``scenarios``, ``seeds``, the rules (:data:`RULE_DEFAULTS`), and ``name``,
``description`` and ``data`` (the data directory for real houses, relative to the current directory;
``--data`` overrides it). Lineup keys: ``name``, ``navigator``, ``questioner`` and ``guide`` (default
``template``), ``asking`` (general mode), ``localizer`` (with ``guide_blind: true``: ``filter``, the
default, ``random``, ``oracle``, ``learned:DIR``, ``module:Class`` or ``none``; docs/localization.md), ``options`` (role
-> keyword options), ``trained_with``, and any rule. A lineup may also be just a navigator name.

Every lineup plays the same (game, seed) episodes, so results are paired; the environment seed of an
episode depends only on (scenario, game id, seed index) (:func:`episode_seed`). Agents are checked by
resolving them once when the spec is loaded, so a typo fails before any game is played.

The validated spec has a canonical form (:meth:`TournamentSpec.to_dict`: each lineup with its full,
effective rules; ``name``, ``description`` and ``data`` left out as they do not change results, and
``guide_blind`` and ``localizer`` left out when off, so that specs from before them keep their hash) and
its :attr:`~TournamentSpec.hash` is the sha256 of that form's canonical JSON.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from scenarios.errors import ScenarioError, one_line
from scenarios.sets import SPEC_FORMS, parse_game_set_spec

__all__ = [
    "SpecError",
    "Lineup",
    "TournamentSpec",
    "RULE_DEFAULTS",
    "ROLES",
    "load_spec",
    "parse_spec",
    "episode_seed",
    "canonical_json",
]

ROLES = ("navigator", "questioner", "guide", "asking", "localizer")
#: The localizer of a blind-guide lineup that names none.
DEFAULT_LOCALIZER = "filter"

#: The game rules a spec may set (top level, or per lineup) and their defaults (as GameConfig's).
RULE_DEFAULTS: dict[str, Any] = {
    "mode": "general",
    "action_space": "viewpoint",
    "lookahead": 5,
    "ask_every": 4,
    "max_turns": 20,
    "max_steps": 40,
    "question_cost": 0.0,
    "success_bonus": 3.0,
    "success_radius": 3.0,
    "guide_blind": False,
}
#: Rules left out of the canonical form (and so of the hash) when at their default.
_OPTIONAL_RULES = ("guide_blind",)
_CHOICES = {"mode": ("regular", "general"), "action_space": ("viewpoint", "turn")}
_INT_RULES = ("lookahead", "ask_every", "max_turns", "max_steps")
_FLOAT_RULES = ("question_cost", "success_bonus", "success_radius")

_META_KEYS = ("name", "description", "data")
TOP_KEYS = _META_KEYS + ("lineups", "scenarios", "seeds") + tuple(RULE_DEFAULTS)
LINEUP_KEYS = (
    "name", "navigator", "questioner", "guide", "asking", "localizer", "options", "trained_with",
) + tuple(RULE_DEFAULTS)  # fmt: skip


_AGENT_DEFAULTS: dict[str, str | None] = {
    "navigator": None,
    "questioner": "template",
    "guide": "template",
    "asking": None,
    "localizer": None,
}


class SpecError(ScenarioError):
    """A tournament spec that cannot be used; the message names the file and the key at fault."""


def canonical_json(obj: Any) -> str:
    """Sorted keys, no spaces: the form that spec hashes are taken of."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def episode_seed(scenario: str, game_id: str, seed_index: int) -> int:
    """The environment seed of one episode: a 31-bit hash of (scenario, game id, seed index) only, so
    every lineup (and every backend, batch size or worker count) plays the very same episode."""
    digest = hashlib.sha256(f"{scenario}\x1f{game_id}\x1f{int(seed_index)}".encode()).digest()
    return int.from_bytes(digest[:8], "big") & 0x7FFFFFFF


@dataclass(frozen=True)
class Lineup:
    """One team: the agents (registered names or ``module:Class``), their options and the rules they
    play under. ``trained_with`` is the guide a (learned) navigator was trained with, if declared;
    ``localizer`` is set exactly when the rules make the guide blind."""

    name: str
    navigator: str
    questioner: str = "template"
    guide: str = "template"
    asking: str | None = None
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    trained_with: str | None = None
    rules: dict[str, Any] = field(default_factory=lambda: dict(RULE_DEFAULTS))
    localizer: str | None = None

    @property
    def guide_label(self) -> str:
        """The guide, and for a blind guide its localizer (``template (blind: filter)``): the columns
        of the navigator x guide table."""
        return self.guide if self.localizer is None else f"{self.guide} (blind: {self.localizer})"

    @property
    def mode(self) -> str:
        return str(self.rules["mode"])

    @property
    def asking_label(self) -> str:
        """How this lineup decides to ask: its asking policy, ``regular:every K`` or ``navigator's own``
        (general mode without an asking policy: the navigator's own ASK actions, if any)."""
        if self.mode == "regular":
            return f"regular:every {self.rules['ask_every']}"
        return self.asking if self.asking is not None else "navigator's own"

    @property
    def team(self) -> str:
        """The navigator side of the lineup (navigator, asking policy, mode, questioner): the rows of
        the navigator x guide table."""
        parts = [self.navigator]
        if self.mode == "regular":
            parts.append(f"regular/{self.rules['ask_every']}")
        elif self.asking is not None:
            parts.append(f"ask {self.asking}")
        if self.questioner != "template":
            parts.append(f"q {self.questioner}")
        return " + ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        rules = {k: v for k, v in self.rules.items() if k not in _OPTIONAL_RULES or v != RULE_DEFAULTS[k]}
        out = {
            "name": self.name,
            "navigator": self.navigator,
            "questioner": self.questioner,
            "guide": self.guide,
            "asking": self.asking,
            "options": {k: dict(v) for k, v in sorted(self.options.items())},
            "trained_with": self.trained_with,
            "rules": dict(sorted(rules.items())),
        }
        if self.localizer is not None:
            out["localizer"] = self.localizer
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Lineup:
        return cls(
            name=d["name"],
            navigator=d["navigator"],
            questioner=d.get("questioner", "template"),
            guide=d.get("guide", "template"),
            asking=d.get("asking"),
            options={k: dict(v) for k, v in (d.get("options") or {}).items()},
            trained_with=d.get("trained_with"),
            rules={**RULE_DEFAULTS, **(d.get("rules") or {})},
            localizer=d.get("localizer"),
        )

    def build(self) -> dict[str, Any]:
        """The three policies of this lineup, freshly resolved (see :func:`gameplay.policy.make_lineup`)."""
        from gameplay.policy import make_lineup

        return make_lineup(
            self.navigator, self.questioner, self.guide, self.asking, self.options, localizer=self.localizer
        )

    def labels(self) -> dict[str, str]:
        """The agent names, as stored with each episode record (:func:`gameplay.policy.lineup_labels`)."""
        from gameplay.policy import lineup_labels

        return lineup_labels(self.navigator, self.questioner, self.guide, self.asking, self.localizer)


@dataclass(frozen=True)
class TournamentSpec:
    """A validated tournament: lineups, scenarios (game-set specs) and seeds per game."""

    lineups: tuple[Lineup, ...]
    scenarios: tuple[str, ...]
    seeds: int = 1
    name: str = "tournament"
    description: str = ""
    data: str | None = None
    source: str = "<spec>"
    text: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The canonical form: everything results depend on, and nothing else."""
        return {
            "seeds": self.seeds,
            "scenarios": list(self.scenarios),
            "lineups": [lu.to_dict() for lu in self.lineups],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], **meta: Any) -> TournamentSpec:
        """Rebuild from :meth:`to_dict` (no validation: for workers and reports)."""
        return cls(
            lineups=tuple(Lineup.from_dict(x) for x in d["lineups"]),
            scenarios=tuple(d["scenarios"]),
            seeds=int(d["seeds"]),
            **meta,
        )

    @property
    def hash(self) -> str:
        return hashlib.sha256(canonical_json(self.to_dict()).encode()).hexdigest()

    def lineup(self, name: str) -> Lineup:
        for lu in self.lineups:
            if lu.name == name:
                return lu
        raise KeyError(name)


# ----------------------------------------------------------------------------- validation
def load_spec(path: str | Path, check_agents: bool = True) -> TournamentSpec:
    """Read and validate a YAML tournament spec; errors are :class:`SpecError` naming the key."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise SpecError(f"{p}: cannot read the tournament spec ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise SpecError(f"{p}: not a UTF-8 text file") from None
    return parse_spec(text, source=p.name, check_agents=check_agents)


def parse_spec(
    text: str | Mapping[str, Any], source: str = "<spec>", check_agents: bool = True
) -> TournamentSpec:
    """Validate a spec given as YAML text or as a mapping. With ``check_agents`` every agent name is
    resolved once (constructing the policies), so unknown names and bad options fail here."""
    if isinstance(text, str):
        try:
            raw = yaml.safe_load(text)
        except (yaml.YAMLError, ValueError, RecursionError) as exc:  # ValueError: a 5,000-digit number
            raise SpecError(f"{source}: not valid YAML: {one_line(exc)}") from None
        spec_text = text
    else:
        raw, spec_text = text, yaml.safe_dump(dict(text), sort_keys=False)
    return _Validator(source, check_agents).spec(raw, spec_text)


class _Validator:
    def __init__(self, source: str, check_agents: bool):
        self.source = source
        self.check_agents = check_agents

    def fail(self, where: str, why: str) -> SpecError:
        return SpecError(f"{self.source}: {where}: {why}" if where else f"{self.source}: {why}")

    def keys(self, d: Mapping, valid: Sequence[str], where: str) -> None:
        for k in d:
            if k not in valid:
                at = f"{where}.{k}" if where else str(k)
                near = difflib.get_close_matches(str(k), valid, n=1)
                hint = f"did you mean {near[0]!r}? " if near else ""
                raise self.fail(at, f"unknown key; {hint}valid keys: {', '.join(valid)}")

    def spec(self, raw: Any, text: str) -> TournamentSpec:
        if not isinstance(raw, Mapping):
            raise self.fail(
                "", f"expected a mapping of keys (lineups, scenarios, ...), got {type(raw).__name__}"
            )
        self.keys(raw, TOP_KEYS, "")
        base = self.rules(raw, "", dict(RULE_DEFAULTS))
        seeds = raw.get("seeds", 1)
        if not _is_int(seeds) or seeds < 1:
            raise self.fail("seeds", f"must be a positive integer (episodes per game), got {seeds!r}")
        scenarios = self.scenarios(raw.get("scenarios"))
        lineups = self.lineups(raw.get("lineups"), base)
        meta = {}
        for key in _META_KEYS:
            value = raw.get(key)
            if value is not None and not isinstance(value, str):
                raise self.fail(key, f"must be a string, got {value!r}")
            if value is not None:
                meta[key] = value
        return TournamentSpec(
            lineups=tuple(lineups),
            scenarios=tuple(scenarios),
            seeds=int(seeds),
            name=meta.get("name", Path(self.source).stem or "tournament"),
            description=meta.get("description", ""),
            data=meta.get("data"),
            source=self.source,
            text=text,
        )

    def rules(self, d: Mapping, where: str, base: dict[str, Any]) -> dict[str, Any]:
        out = dict(base)
        for key in RULE_DEFAULTS:
            if key not in d:
                continue
            value, at = d[key], f"{where}.{key}" if where else key
            if key in _CHOICES:
                if value not in _CHOICES[key]:
                    raise self.fail(at, f"must be one of {', '.join(_CHOICES[key])}, got {value!r}")
            elif key == "guide_blind":
                if not isinstance(value, bool):
                    raise self.fail(at, f"must be true or false, got {value!r}")
            elif key in _INT_RULES:
                if not _is_int(value) or value < 1:
                    raise self.fail(at, f"must be a positive integer, got {value!r}")
                value = int(value)
            elif key in _FLOAT_RULES:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not _finite(value):
                    raise self.fail(at, f"must be a number (finite), got {value!r}")
                value = float(value)
            out[key] = value
        return out

    def scenarios(self, raw: Any) -> list[str]:
        if raw is None:
            raise self.fail("scenarios", f"missing: a list of game-set specs ({SPEC_FORMS})")
        if isinstance(raw, str):
            raw = [raw]
        if not isinstance(raw, list) or not raw:
            raise self.fail("scenarios", f"must be a non-empty list of game-set specs ({SPEC_FORMS})")
        out: list[str] = []
        for i, s in enumerate(raw):
            at = f"scenarios[{i}]"
            if not isinstance(s, str) or not s.strip():
                raise self.fail(at, f"must be a game-set spec string ({SPEC_FORMS}), got {s!r}")
            s = s.strip()
            for part in s.split("+"):
                try:
                    parse_game_set_spec(part)
                except ScenarioError as exc:
                    raise self.fail(at, str(exc)) from None
            if s in out:
                raise self.fail(at, f"{s!r} is listed twice")
            out.append(s)
        return out

    def lineups(self, raw: Any, base: dict[str, Any]) -> list[Lineup]:
        if not isinstance(raw, list) or not raw:
            raise self.fail("lineups", "must be a non-empty list of lineups ({name, navigator, ...})")
        out: list[Lineup] = []
        names: dict[str, int] = {}
        for i, d in enumerate(raw):
            lu = self.lineup(d, f"lineups[{i}]", base)
            if lu.name in names:
                raise self.fail(
                    f"lineups[{i}].name", f"{lu.name!r} is already the name of lineups[{names[lu.name]}]"
                )
            names[lu.name] = i
            out.append(lu)
        return out

    def lineup(self, d: Any, where: str, base: dict[str, Any]) -> Lineup:
        if isinstance(d, str):  # shorthand: just a navigator
            d = {"navigator": d}
        if not isinstance(d, Mapping):
            raise self.fail(where, f"must be a mapping (name, navigator, ...), got {d!r}")
        self.keys(d, LINEUP_KEYS, where)
        if "navigator" not in d:
            raise self.fail(f"{where}.navigator", "missing: every lineup needs a navigator")
        agents: dict[str, str | None] = {}
        for role in ROLES:
            value = d.get(role, _AGENT_DEFAULTS[role])
            if value is None:
                agents[role] = None
                continue
            if not isinstance(value, str) or not value.strip():
                raise self.fail(f"{where}.{role}", f"must be an agent name (a string), got {value!r}")
            agents[role] = value.strip()
        options = d.get("options") or {}
        if not isinstance(options, Mapping):
            raise self.fail(f"{where}.options", f"must map roles to option mappings, got {options!r}")
        for role, opts in options.items():
            if role not in ROLES:
                raise self.fail(f"{where}.options.{role}", f"unknown role; valid roles: {', '.join(ROLES)}")
            if not isinstance(opts, Mapping):
                raise self.fail(
                    f"{where}.options.{role}", f"must be a mapping of keyword options, got {opts!r}"
                )
        rules = self.rules(d, where, base)
        if agents["localizer"] is not None and not rules["guide_blind"]:
            raise self.fail(
                f"{where}.localizer", "needs guide_blind: true (a sighted guide knows where the navigator is)"
            )
        if rules["guide_blind"] and agents["localizer"] is None:
            agents["localizer"] = DEFAULT_LOCALIZER
        if agents["asking"] is not None and rules["mode"] != "general":
            raise self.fail(
                f"{where}.asking", "needs mode general (in regular mode the game asks every ask_every steps)"
            )
        trained_with = d.get("trained_with")
        if trained_with is not None and (not isinstance(trained_with, str) or not trained_with.strip()):
            raise self.fail(f"{where}.trained_with", f"must be a guide name, got {trained_with!r}")
        name = d.get("name")
        if name is None:
            name = agents["navigator"] + (f"+{agents['asking']}" if agents["asking"] else "")
            if agents["guide"] != "template":
                name += f"/{agents['guide']}"
            if agents["localizer"] is not None:
                name += f"/blind:{agents['localizer']}"
        if not isinstance(name, str) or not name.strip():
            raise self.fail(f"{where}.name", f"must be a non-empty string, got {name!r}")
        lu = Lineup(
            name=name.strip(),
            navigator=agents["navigator"],  # type: ignore[arg-type]
            questioner=agents["questioner"],  # type: ignore[arg-type]
            guide=agents["guide"],  # type: ignore[arg-type]
            asking=agents["asking"],
            options={str(k): dict(v) for k, v in options.items()},
            trained_with=trained_with.strip() if trained_with else None,
            rules=rules,
            localizer=agents["localizer"],
        )
        try:
            canonical_json(lu.to_dict())
        except (TypeError, ValueError) as exc:
            raise self.fail(f"{where}.options", f"options must be plain YAML values ({exc})") from None
        if self.check_agents:
            self.resolve(lu, where)
        return lu

    def resolve(self, lu: Lineup, where: str) -> None:
        """Build each agent once, so unknown names and bad options are reported against their key."""
        from gameplay.policy import NO_LOCALIZER, REGISTRY, resolve, split_budget

        built: dict[str, Any] = {}
        for role in ROLES:
            name = getattr(lu, role)
            if name is None or (role == "localizer" and name == NO_LOCALIZER):
                continue
            try:
                base = split_budget(name)[0] if role == "asking" else name
            except ScenarioError as exc:
                raise self.fail(f"{where}.{role}", _strip(exc)) from None
            head, sep, arg = base.partition(":")
            module_form = sep and arg and ("." in head or arg[:1].isupper())
            if head not in REGISTRY[role] and not module_form:
                valid = ", ".join(sorted(REGISTRY[role]))
                raise self.fail(
                    f"{where}.{role}", f"unknown name {name!r}; valid {role} names: {valid}, or module:Class"
                )
            try:
                built[role] = resolve(role, name, **lu.options.get(role, {}))
            except Exception as exc:  # any failure to build the agent is the spec's fault
                raise self.fail(f"{where}.{role}", f"cannot build {name!r}: {_strip(exc)}") from None
        if lu.asking is not None:
            try:
                wrap = importlib.import_module(
                    "agents.asking.policies"
                ).AskingNavigator  # agents: by name only
                wrap(built["navigator"], built["asking"])
            except Exception as exc:
                raise self.fail(
                    f"{where}.asking", f"{lu.asking!r} cannot drive {lu.navigator!r}: {_strip(exc)}"
                ) from None


def _strip(exc: BaseException) -> str:
    msg = str(exc)
    if msg.startswith("--") and ": " in msg:  # resolve()'s "--role 'name': why" prefix
        msg = msg.split(": ", 1)[1]
    return msg or type(exc).__name__


def _finite(x: int | float) -> bool:
    """Not NaN nor infinite, and an integer small enough for a float (``float(10**400)`` overflows)."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)
