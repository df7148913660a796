"""Collecting the trainer's episodes (``agents.finetune.collect``): each episode samples from its own
generator, so it plays the same in any batch, chunk or process. Local chunks match one lockstep batch
(actions, rewards and metrics exactly; log-probs and values to 1e-3, as a batch's padding moves its
floats: the encoder's visual tokens come after the text padded to the batch's longest); Ray actors play the local chunks bit for bit, under the weights
they are sent before each collection; a tiny PPO run with Ray rollouts logs what the local one logs;
bad rollout settings are one-line errors with exit status 2."""

from __future__ import annotations

import json
import os
import sys

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.finetune.collect import LocalCollector, Player, RayCollector, WorkerSpec, chunks  # noqa: E402
from agents.finetune.rollout import KEEP_INPUTS  # noqa: E402
from agents.finetune.train import (  # noqa: E402
    GameplayTrainConfig,
    _learners,
    _make_games,
    _trainable,
    make_partners,
    reward_terms,
    train,
)

GAMES = "procedural:2:7"
#: (game index, env seed, sample seed); 2 workers play chunks of 3 and 2
EPISODES = [(0, 1, 11), (5, 2, 12), (9, 3, 13), (12, 4, 14), (3, 5, 15)]


def _cfg(**kw) -> GameplayTrainConfig:
    base = dict(train_games=GAMES, max_steps=6, algorithm="ppo", learn_asking=True, threads=1)
    return GameplayTrainConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def seq2seq_guide(navigator, tmp_path_factory):
    """A tiny random seq2seq guide checkpoint (as test_partners builds them)."""
    from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel

    torch.manual_seed(0)
    dims = dict(d_model=32, encoder_layers=1, decoder_layers=1, attention_heads=2, ffn_dim=64)
    model = Seq2SeqModel(Seq2SeqConfig(role="guide", max_source_len=64, max_target_len=6, **dims))
    model.set_output_vocab(["go left then right and straight ahead", "stop in the room there"])
    folder = tmp_path_factory.mktemp("guide")
    model.save_pretrained(folder)
    return f"seq2seq:{folder}"


def _player(navigator, guide: str = "template", **kw) -> Player:
    """The trainer's player of ``_cfg(**kw)`` (decoder side trainable, a co-trained guide when
    ``train_guide``), its weights moved off the checkpoints'."""
    cfg = _cfg(**kw)
    model, tok, heads, _ = _trainable(cfg, navigator)
    partners = make_partners(guide, "template")
    learners = _learners(cfg, partners, {"guide": guide, "questioner": "template"}, torch.Generator())
    games = _make_games(GAMES, None, cfg)
    player = Player(model, tok, heads, partners, learners, games, True, KEEP_INPUTS, reward_terms(cfg))
    _perturb(player, 0)
    return player


def _perturb(player: Player, seed: int) -> None:
    """Change the trainable weights (and make the ask head ask now and then), as an update would."""
    g = torch.Generator().manual_seed(seed)
    params = [p for p in player.model.parameters() if p.requires_grad]
    params += [p for q in player.learners.values() for p in q.model.parameters()]
    with torch.no_grad():
        for p in params:
            p.add_(0.02 * torch.randn(p.shape, generator=g))
        player.heads.ask.weight.copy_(0.5 * torch.randn(player.heads.ask.weight.shape, generator=g))


def _moves(played) -> list:
    """What must be equal exactly: per episode its decisions, rewards and metrics."""
    return [([(d.ask, d.action, d.oracle) for d in p.steps], p.rewards, p.total, p.metrics) for p in played]


def _floats(played, key: str) -> torch.Tensor:
    return torch.tensor([getattr(d, key) for p in played for d in p.steps])


def test_chunks_are_contiguous_and_cover_the_batch():
    assert chunks(EPISODES, 2) == [EPISODES[:3], EPISODES[3:]]
    assert [len(c) for c in chunks(EPISODES, 7)] == [1, 1, 1, 1, 1, 0, 0]
    assert chunks(EPISODES, 1) == [EPISODES]


def test_local_chunks_play_the_episodes_of_one_batch(navigator):
    player = _player(navigator)
    whole = LocalCollector(0).collect(player, EPISODES)
    halves = LocalCollector(2).collect(player, EPISODES)
    backwards = LocalCollector(0).collect(player, EPISODES[::-1])[::-1]  # other batch positions
    assert any(d.ask for p in whole for d in p.steps) and any(not d.ask for p in whole for d in p.steps)
    for other in (halves, backwards):
        assert _moves(other) == _moves(whole)
        for key in ("logp", "value"):  # (the encoder's visual tokens sit after the batch's padded text,
            # so their position embeddings, and the floats, move with the longest dialog of the batch)
            torch.testing.assert_close(_floats(other, key), _floats(whole, key), atol=1e-3, rtol=1e-3)
    # another sample seed plays another episode
    moved = LocalCollector(0).collect(player, [(g, s, k + 100) for g, s, k in EPISODES])
    assert _moves(moved) != _moves(whole)


def _same(a, b) -> None:
    """Bit-for-bit equal episodes: decisions, rewards, metrics, log-probs, values, stored inputs and
    the co-trained guide's utterances."""
    assert _moves(a) == _moves(b)
    for key in ("logp", "value"):
        assert torch.equal(_floats(a, key), _floats(b, key)), key
    for pa, pb in zip(a, b):
        for da, db in zip(pa.steps, pb.steps):
            assert all(torch.equal(getattr(da, k), getattr(db, k)) for k in ("context", "pano", "h", "c"))
        said = [[(r, j, u.source, u.ids.tolist(), u.logp) for r, j, u in p.said if u] for p in (pa, pb)]
        assert said[0] == said[1]


def test_ray_workers_play_the_local_chunks_exactly(navigator, seq2seq_guide, local_ray):
    player = _player(navigator, seq2seq_guide, train_guide=True)
    cfg = _cfg(train_guide=True)
    spec = WorkerSpec(cfg, str(navigator), seq2seq_guide, "template", None, KEEP_INPUTS, os.getcwd())
    remote = RayCollector(spec, 2)
    try:
        for update in range(2):  # the actors take the new weights at each collection
            local = LocalCollector(2).collect(player, EPISODES)
            assert sum(u is not None for p in local for _, _, u in p.said) > 0
            _same(remote.collect(player, EPISODES), local)
            _perturb(player, update + 1)
    finally:
        remote.close()
    assert local_ray.is_initialized()  # a running instance is used, not shut down


def test_ppo_with_ray_rollouts_logs_as_local_rollouts(navigator, local_ray, tmp_path):
    kw = dict(eval_games="procedural:1:7", iters=2, batch_size=4, eval_every=2, learn_asking=False)
    kw |= dict(ppo_epochs=1, ppo_minibatches=2, rollout_workers=2)
    logs = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        torch.manual_seed(0)  # fresh value/ask heads draw from torch's global RNG
        summary = train(_cfg(rollout_backend=backend, **kw), navigator, "template", "template", out, progress=False)  # fmt: skip
        assert summary["iters"] == 2
        logs[backend] = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert sum(r["split"] == "train" for r in logs["ray"]) == 2
    assert logs["ray"] == logs["local"]


class _FakeRay:
    """Just enough of ``ray`` for the collector's start and stop: records the calls."""

    def __init__(self, running: bool):
        self.running, self.calls = running, []

    def is_initialized(self) -> bool:
        return self.running

    def init(self, **kw) -> None:
        self.running = True
        self.calls.append(("init", kw))

    def shutdown(self) -> None:
        self.running = False
        self.calls.append(("shutdown", {}))

    def kill(self, actor) -> None:
        self.calls.append(("kill", {"actor": actor}))

    def remote(self, **kw):
        return lambda cls: type(
            "Actor", (), {"remote": staticmethod(lambda spec: f"actor of {cls.__name__}")}
        )


@pytest.mark.parametrize("running, address", [(False, ""), (False, "ray://head:10001"), (True, "")])
def test_ray_is_started_and_stopped_as_the_tournament_does(monkeypatch, running, address):
    """A local instance with one CPU per worker (or the cluster at ``address``), no dashboard nor
    driver logs; shut down only when started here, the actors killed either way."""
    import agents.finetune.collect as collect

    fake = _FakeRay(running)
    monkeypatch.setattr(collect, "import_ray", lambda: fake)
    c = RayCollector(None, 3, address)
    c.close()
    quiet = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    started = (
        [] if running else [("init", {"address": address, **quiet} if address else {"num_cpus": 3, **quiet})]
    )
    kills = [("kill", {"actor": "actor of RolloutWorker"})] * 3
    assert fake.calls == started + kills + ([] if running else [("shutdown", {})])


@pytest.mark.parametrize(
    "settings, words",
    [
        (["rollout_backend=foo"], "rollout_backend must be one of local, ray, not 'foo'"),
        (["rollout_workers=-1"], "rollout_workers must be >= 0, not -1"),
        (
            ["rollout_backend=ray", "rollout_workers=2"],
            "rollout_backend: ray needs algorithm: ppo, not 'a2c'",
        ),
        (["rollout_backend=ray", "algorithm=ppo"], "rollout_backend: ray needs rollout_workers >= 1, not 0"),
        (["ray_address=auto"], "ray_address 'auto' needs rollout_backend: ray"),
    ],
)
def test_bad_rollout_settings_are_one_line_errors(tmp_path, capsys, settings, words):
    from gameplay.cli import main as cli

    out = tmp_path / "bad"
    argv = ["train", "finetune", "--navigator", str(tmp_path / "nav"), "--out", str(out)]
    assert cli(argv + sum((["--set", s] for s in settings), [])) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err, err
    assert not out.exists()  # refused before any work


def test_ray_backend_without_ray_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    from gameplay.cli import main as cli

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails as where it is not installed
    out = tmp_path / "noray"
    sets = ["--set", "rollout_backend=ray", "--set", "algorithm=ppo", "--set", "rollout_workers=2"]
    assert cli(["train", "finetune", "--navigator", str(tmp_path / "nav"), "--out", str(out), *sets]) == 2
    err = capsys.readouterr().err.strip()
    assert "rollout_backend: ray needs ray" in err and "pip install" in err and "\n" not in err, err
    assert not out.exists()
