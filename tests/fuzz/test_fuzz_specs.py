"""Fuzzed YAML inputs: tournament specs (:func:`gameplay.tournament.spec.load_spec`) and training configs
(:func:`agents.config.load_config`, files and ``--set KEY=VALUE`` overrides).

Starting points: ``scenarios/tournaments/demo.yaml`` and every ``agents/configs/*-tiny.yaml`` (plus
``dagger-procedural.yaml``) with the config class of its trainer. Each case ends in a one-line
:class:`~scenarios.errors.ScenarioError` naming the file (and the key, for a single mutation of one),
or in a validated spec or config whose values have the declared types. Cases in the normal suite:
tournament specs 250, training configs 300, ``--set`` overrides 150: 700. ``-m slow``: ten times.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import typing

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from agents.config import load_config
from gameplay.tournament.spec import RULE_DEFAULTS, SpecError, canonical_json, load_spec
from scenarios.errors import ScenarioError
from tests.fuzz.corpus import (
    JUNK,
    REPO_ROOT,
    Slots,
    clean_outcome,
    count,
    fuzz_settings,
    mutated_file,
    names_a_field,
    to_yaml_bytes,
    write,
)

SCALES = [pytest.param(1, id="normal"), pytest.param(10, id="slow", marks=pytest.mark.slow)]

DEMO = REPO_ROOT / "scenarios" / "tournaments" / "demo.yaml"

#: Each training config of agents/configs and the config class of its trainer.
CONFIGS = {
    "navigator-tiny.yaml": "agents.visitron.train:NavigatorTrainConfig",
    "navigator-turn-tiny.yaml": "agents.visitron.train:NavigatorTrainConfig",
    "pretrain-tiny.yaml": "agents.visitron.pretrain:PretrainConfig",
    "asker-tiny.yaml": "agents.asking.train:AskerTrainConfig",
    "asker-gameplay-tiny.yaml": "agents.asking.train:AskerTrainConfig",
    "asker-search-tiny.yaml": "agents.asking.search:AskerSearchConfig",
    "guide-tiny.yaml": "agents.seq2seq.train:TrainConfig",
    "questioner-tiny.yaml": "agents.seq2seq.train:TrainConfig",
    "guide-listener-tiny.yaml": "agents.seq2seq.listener_train:ListenerConfig",
    "finetune-tiny.yaml": "agents.finetune.train:GameplayTrainConfig",
    "finetune-ask-tiny.yaml": "agents.finetune.train:GameplayTrainConfig",
    "finetune-ppo-tiny.yaml": "agents.finetune.train:GameplayTrainConfig",
    "dagger-tiny.yaml": "agents.dagger.train:DaggerConfig",
    "dagger-procedural.yaml": "agents.dagger.train:DaggerConfig",
    "localizer-tiny.yaml": "agents.localizer.train:LocalizerTrainConfig",
}


def _config_class(target: str) -> type:
    mod, _, name = target.partition(":")
    return getattr(importlib.import_module(mod), name)


# ----------------------------------------------------------------------------- tournament specs
@pytest.fixture(scope="module")
def demo() -> dict:
    return yaml.safe_load(DEMO.read_text())


def _check_spec(spec) -> None:
    """A validated spec: canonical, unique lineup names, rules of the declared types."""
    canonical_json(spec.to_dict())
    names = [lu.name for lu in spec.lineups]
    assert len(names) == len(set(names)) and all(n.strip() == n and n for n in names)
    assert spec.seeds >= 1 and spec.scenarios
    for lu in spec.lineups:
        assert set(lu.rules) == set(RULE_DEFAULTS)
        for k in ("lookahead", "ask_every", "max_turns", "max_steps"):
            assert type(lu.rules[k]) is int and lu.rules[k] >= 1, (k, lu.rules[k])
        for k in ("question_cost", "success_bonus", "success_radius"):
            assert type(lu.rules[k]) is float, (k, lu.rules[k])


@pytest.mark.parametrize("scale", SCALES)
def test_tournament_specs(scale, demo, scratch):
    slots = Slots(scratch, f"spec-{scale}")

    @fuzz_settings(250 * scale)
    @given(mutated_file(demo, dump=to_yaml_bytes))
    def case(m):
        count("tournament-spec")
        path = write(slots.dir() / "spec.yaml", m.data)
        result, msg = clean_outcome(lambda: load_spec(path), (path.name,))
        if msg is not None:
            single = m.single_tree_op
            if single is not None and single[0]:
                assert names_a_field(msg, single[0], ("scenarios", "lineups", "seeds", *RULE_DEFAULTS)), msg
            return
        _check_spec(result)

    case()


def test_spec_regressions(tmp_path):
    """Found by the fuzzer: a spec in Latin-1 and a 5,000-digit number were tracebacks."""
    p = tmp_path / "latin.yaml"
    p.write_bytes("scenarios: [procedural:1]\nlineups: [oracle]\nname: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(SpecError, match="latin.yaml: .*UTF-8"):
        load_spec(p)
    p = tmp_path / "digits.yaml"
    p.write_text(f"scenarios: [procedural:1]\nlineups: [oracle]\nseeds: {'9' * 5000}\n")
    with pytest.raises(SpecError, match="digits.yaml: not valid YAML"):
        load_spec(p)


# ----------------------------------------------------------------------------- training configs
def _typed(value, hint) -> bool:
    """Whether a config value has its field's declared type."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        return (value is None and type(None) in args) or any(
            _typed(value, a) for a in args if a is not type(None)
        )
    if hint is float:
        return type(value) is float
    if hint is int:
        return type(value) is int
    if hint in (str, bool):
        return type(value) is hint
    if origin in (list, tuple):
        return isinstance(value, origin) and (not args or all(_typed(v, args[0]) for v in value))
    return True


def _check_config(cfg) -> None:
    hints = typing.get_type_hints(type(cfg))
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        assert _typed(value, hints[f.name]), f"{f.name}: {value!r} is not a {hints[f.name]}"
    json.dumps(dataclasses.asdict(cfg), allow_nan=True)  # saved beside checkpoints as JSON


@pytest.fixture(scope="module")
def configs() -> dict:
    return {name: yaml.safe_load((REPO_ROOT / "agents" / "configs" / name).read_text()) for name in CONFIGS}


@pytest.mark.parametrize("scale", SCALES)
def test_training_configs(scale, configs, scratch):
    slots = Slots(scratch, f"config-{scale}")
    classes = {name: _config_class(t) for name, t in CONFIGS.items()}
    cases = st.sampled_from(sorted(CONFIGS)).flatmap(
        lambda n: st.tuples(st.just(n), mutated_file(configs[n], dump=to_yaml_bytes))
    )

    @fuzz_settings(300 * scale)
    @given(cases)
    def case(arg):
        name, m = arg
        count("training-config")
        path = write(slots.dir() / name, m.data)
        cls = classes[name]
        result, msg = clean_outcome(lambda: load_config(cls, path), (str(path),))
        if msg is not None:
            single = m.single_tree_op
            if single is not None and single[0]:
                fields = tuple(f.name for f in dataclasses.fields(cls))
                assert names_a_field(msg, single[0], fields), msg
            return
        _check_config(result)

    case()


OVERRIDE_VALUES = st.one_of(
    st.sampled_from(
        ["", "[", "]", "{", "}", ":", "- a", "a: b", "!!python/object:os.system", "&a *a", "*b", "'", '"']
    ),
    st.sampled_from(["1", "-1", "0", "1e400", ".inf", "-.inf", ".nan", "9" * 5000, "1.5", "true", "null"]),
    JUNK.map(lambda v: json.dumps(v) if not isinstance(v, float) or math.isfinite(v) else str(v)),
    st.text(max_size=10),
)


@pytest.mark.parametrize("scale", SCALES)
def test_config_overrides(scale):
    """``--set KEY=VALUE`` (the value read as YAML) on a navigator and a guide config."""
    classes = [_config_class(CONFIGS["navigator-tiny.yaml"]), _config_class(CONFIGS["guide-tiny.yaml"])]

    def keys(cls):
        return st.one_of(st.sampled_from([f.name for f in dataclasses.fields(cls)]), st.text(max_size=6))

    cases = st.sampled_from(classes).flatmap(
        lambda cls: st.tuples(
            st.just(cls),
            st.lists(
                st.one_of(
                    st.tuples(keys(cls), OVERRIDE_VALUES).map(lambda kv: f"{kv[0]}={kv[1]}"),
                    st.text(max_size=8),  # no '=' at all, mostly
                ),
                min_size=1,
                max_size=3,
            ),
        )
    )

    @fuzz_settings(150 * scale)
    @given(cases)
    def case(arg):
        cls, overrides = arg
        count("config-overrides")
        result, msg = clean_outcome(lambda: load_config(cls, None, overrides))
        if msg is not None:
            keys = [o.partition("=")[0].strip() for o in overrides]
            assert "--set" in msg or any(k and (k in msg or repr(k) in msg) for k in keys), msg
            return
        _check_config(result)

    case()


def test_config_regressions(tmp_path):
    """Found by the fuzzer: these were tracebacks (TypeError, OverflowError, YAMLError...)."""
    cls = _config_class(CONFIGS["navigator-tiny.yaml"])
    for text, match in [
        ("1: 2\nlr: 0.1\n", r"unknown config key\(s\) \[1\]"),  # keys of two types could not be sorted
        ("iters: .inf\n", "key 'iters': expected int, got inf"),
        ("iters: .nan\n", "key 'iters': expected int, got nan"),
        (f"iters: {'9' * 5000}\n", "not valid YAML"),
        ("name: caf\u00e9\n", "not a UTF-8"),
    ]:
        p = tmp_path / "c.yaml"
        p.write_bytes(text.encode("latin-1"))
        with pytest.raises(ScenarioError, match=match) as err:
            load_config(cls, p)
        assert str(p) in str(err.value)
    for item, match in [
        ("lr=[", r"--set 'lr=\[': not valid YAML"),
        ("iters=1e400", "key 'iters': expected int"),
        ("iters=.inf", "key 'iters': expected int, got inf"),
    ]:
        with pytest.raises(ScenarioError, match=match):
            load_config(cls, None, [item])
