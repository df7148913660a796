"""The run folder of every trainer is a checkpoint (agents.checkpoints), and a user's mistake in a
``train`` or ``eval`` command is a one-line error with exit status 2, never a traceback."""

from __future__ import annotations

import json

import pytest

from agents.checkpoints import WrongCheckpointError, checkpoint_kind, resolve_checkpoint
from gameplay.cli import main


def _fake(folder, *files, config=None):
    folder.mkdir(parents=True, exist_ok=True)
    for f in files:
        (folder / f).write_text("{}")
    if config is not None:
        (folder / "config.json").write_text(json.dumps(config))
    return folder


def test_a_run_folder_resolves_to_its_best_then_last(tmp_path):
    run = tmp_path / "nav"
    nav = {"config": {}, "checkpoint_format": "visitron-navigator-1"}
    _fake(run / "last", "model.safetensors", config=nav)
    assert resolve_checkpoint(run, "navigator") == run / "last"  # no best yet: the last
    _fake(run / "best", "model.safetensors", config=nav)
    assert resolve_checkpoint(run, "navigator") == run / "best"
    assert resolve_checkpoint(run / "last", "navigator") == run / "last"  # still addressable
    s2s = _fake(tmp_path / "guide" / "best", "seq2seq_config.json", "model.safetensors").parent
    assert resolve_checkpoint(s2s, "seq2seq") == s2s / "best"
    pre = _fake(tmp_path / "pre" / "encoder", "model.safetensors", config={"hidden_size": 32}).parent
    assert resolve_checkpoint(pre, "encoder") == pre / "encoder"
    asker = _fake(tmp_path / "asker" / "head", "asker.json", "asker.safetensors").parent
    assert resolve_checkpoint(asker, "asker") == asker / "head"
    assert resolve_checkpoint(asker / "head", "asker") == asker / "head"
    old = _fake(tmp_path / "asker-old", "asker.json", "asker.safetensors")  # an earlier release's run
    assert resolve_checkpoint(old, "asker") == old
    assert [checkpoint_kind(p) for p in (run, s2s, pre, asker, tmp_path)] == [
        "navigator",
        "seq2seq",
        "encoder",
        "asker",
        None,
    ]


def test_the_wrong_kind_says_what_the_folder_holds(tmp_path):
    s2s = _fake(tmp_path / "guide" / "best", "seq2seq_config.json", "model.safetensors").parent
    with pytest.raises(WrongCheckpointError, match="not a VISITRON navigator checkpoint.*holds a seq2seq"):
        resolve_checkpoint(s2s, "navigator")
    with pytest.raises(
        WrongCheckpointError,
        match=r"not an asking head checkpoint or a training run holding one \(head/\); it holds none",
    ):
        resolve_checkpoint(tmp_path, "asker")
    with pytest.raises(WrongCheckpointError, match="does not exist"):
        resolve_checkpoint(tmp_path / "nowhere", "seq2seq")


@pytest.mark.parametrize(
    "argv, culprit",
    [
        (["train", "navigator", "--config", "{tmp}/missing.yaml", "--out", "{tmp}/o"], "missing.yaml"),
        (["train", "navigator", "--set", "bogus=1", "--out", "{tmp}/o"], "bogus"),
        (["train", "pretrain", "--set", "iters=abc", "--out", "{tmp}/o"], "iters"),
        (["train", "guide", "--set", "lr_schedule=wobbly", "--out", "{tmp}/o"], "lr_schedule"),
        (["train", "asker", "--navigator", "{tmp}/guide", "--out", "{tmp}/o"], "seq2seq"),
        (["train", "finetune", "--navigator", "{tmp}/empty", "--out", "{tmp}/o"], "empty"),
        (["eval", "navigator", "--checkpoint", "{tmp}/guide", "--ndh", "x.json"], "seq2seq"),
        (["eval", "guide", "--checkpoint", "{tmp}/empty", "--ndh", "x.json"], "empty"),
        (["eval", "questioner", "--checkpoint", "{tmp}/guide", "--ndh", "x.json"], "seq2seq_config.json"),
        (["eval", "asker", "--checkpoint", "{tmp}/guide", "--ndh", "x.json"], "asking head"),
    ],
)
def test_user_mistakes_are_one_line_errors(tmp_path, capsys, argv, culprit):
    pytest.importorskip("torch")
    _fake(tmp_path / "guide" / "best", "seq2seq_config.json", "model.safetensors")
    (tmp_path / "empty").mkdir()
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"gameplay {argv[0]}: error:"), err
    assert culprit in err and "Traceback" not in err
