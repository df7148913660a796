"""The VISITRON navigator's speed (random weights, CPU): teacher-forced training samples/s for the tiny
(H128 L2) and MiniLM-size (H384 L6) encoders, each next to the naive way (the dialog re-encoded at every
decoder step, text padded to 256 tokens) measured in the same run; batched rollout episodes/s
(32 episodes in lockstep) of the tiny policy in the env, next to a policy that re-encodes every step;
and game-play imitation (DAgger) collection moves/s and training samples/s."""

from __future__ import annotations

import contextlib
import functools
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

TARGETS = {
    "train_tiny_samples_per_s": ">= 50",
    "train_minilm_samples_per_s": ">= 8",
    "rollout_tiny_episodes_per_s": ">= 30 (32 episodes in lockstep)",
    "guide_seq2seq_answers_per_s": ">= 100 (tiny guide, one core; template beside it)",
}
TINY = dict(hidden_size=128, num_layers=2, num_heads=2, intermediate_size=512, decoder_hidden=256)
MINILM = dict(hidden_size=384, num_layers=6, num_heads=12, intermediate_size=1536, decoder_hidden=512)


def _train_rate(model, batch, targets, iters: int, naive: bool = False, bf16: bool = False) -> float:
    import torch

    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    model.train()

    def one() -> None:
        ctx = torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else torch.autocast("cpu", enabled=False)
        with ctx:
            loss = model(batch, targets, reencode_every_step=naive)["loss"]
        opt.zero_grad()
        loss.float().backward()
        opt.step()

    one()  # warm-up
    t = time.perf_counter()
    for _ in range(iters):
        one()
    return iters * targets.shape[0] / (time.perf_counter() - t)


def _padded(batch: dict, n: int) -> dict:
    """The encoder text padded to ``n`` tokens (the naive fixed-length input)."""
    import torch

    from agents.visitron.features import SEG_PAD, EncoderBatch

    e = batch["encoder"]
    pad = n - e.input_ids.shape[1]
    if pad <= 0:
        return batch
    z = lambda x, v: torch.cat([x, torch.full((x.shape[0], pad), v, dtype=x.dtype)], dim=1)  # noqa: E731
    enc = EncoderBatch(
        z(e.input_ids, 0), z(e.token_type_ids, 0), z(e.segments, SEG_PAD), z(e.attention_mask, 0), e.visual
    )
    return {**batch, "encoder": enc}


def _navigator_recipe(run_dir: str) -> dict:
    """The shipped navigator recipe's run (``dagger-tiny.yaml``, trained beforehand into
    ``run_dir``): minutes to 90% of the follower's validation GP, rounds done, precision."""
    path = Path(run_dir) / "summary.json"
    if not path.is_file():
        return {}
    s = json.loads(path.read_text())
    keys = ("minutes_to_90pct_follower", "rounds", "precision", "best_val_gp", "follower_val_gp")
    return {f"navigator_recipe_{k}": s.get(k) for k in keys}


def run() -> dict:
    import torch

    from agents.scripted.guide import TemplateGuide
    from agents.scripted.questioner import TemplateQuestioner
    from agents.text import load_tokenizer
    from agents.visitron.data import Simulator, procedural_examples, teacher_batch
    from agents.visitron.model import VisitronConfig, build_model
    from agents.visitron.policy import VisitronNavigatorPolicy
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from scenarios.sets import load_game_set

    torch.manual_seed(0)
    if os.environ.get("BENCH_THREADS"):
        torch.set_num_threads(int(os.environ["BENCH_THREADS"]))  # 1 is faster on a loaded machine
    tok = load_tokenizer()
    examples, scenes = procedural_examples(4, 11, "mixed")
    sim = Simulator(scenes)
    from agents.precision import resolve_bf16

    out: dict = {"threads": torch.get_num_threads(), "load_avg_1min": round(os.getloadavg()[0], 2)}
    out["bf16_auto"] = resolve_bf16("auto")[1]  # what ``bf16: auto`` picks on this machine, and why
    out.update(_navigator_recipe(os.environ.get("BENCH_NAVIGATOR_RUN", "runs/nav-gameplay")))
    for name, sizes, bs, iters, naive_bs in (("tiny", TINY, 32, 4, 16), ("minilm", MINILM, 32, 2, 4)):
        model = build_model(VisitronConfig(**sizes), tok)
        batch, targets = teacher_batch(examples[:bs], sim, tok, model.config, max_steps=20)
        out[f"train_{name}_samples_per_s"] = round(_train_rate(model, batch, targets, iters), 1)
        out[f"train_{name}_bf16_samples_per_s"] = round(
            _train_rate(model, batch, targets, iters, bf16=True), 1
        )
        nb, nt = teacher_batch(examples[:naive_bs], sim, tok, model.config, max_steps=20)
        out[f"train_{name}_naive_samples_per_s"] = round(
            _train_rate(model, _padded(nb, 256), nt, 1, naive=True), 2
        )
        out[f"train_{name}_tokens_text"] = int(batch["encoder"].input_ids.shape[1])
        out[f"train_{name}_decoder_steps"] = int(targets.shape[1])
        print(name, {k: v for k, v in out.items() if name in k}, flush=True)
    # rollout: 32 episodes of the tiny policy on procedural games (general mode: it never asks)
    model = build_model(VisitronConfig(**TINY), tok)
    with tempfile.TemporaryDirectory() as d:
        model.save_pretrained(d, tok)
        gs = load_game_set("procedural:4:11")
        eps = [(k % len(gs), k) for k in range(32)]
        for label, kw in (
            ("rollout_tiny_episodes_per_s", {}),
            ("rollout_tiny_naive_episodes_per_s", {"reencode_every_step": True}),
        ):
            pol = VisitronNavigatorPolicy(d, **kw)
            lineup = {"navigator": pol, "questioner": TemplateQuestioner(), "guide": TemplateGuide()}
            runner = BatchRunner(lambda: raw_env(games=gs, max_steps=20), lineup, batch_size=32)
            runner.run(eps[:4])  # warm-up
            t = time.perf_counter()
            recs = runner.run(eps)
            out[label] = round(len(recs) / (time.perf_counter() - t), 1)
        out["rollout_mean_steps"] = round(sum(r.metrics["steps"] for r in recs) / len(recs), 1)
    out.update(_gameplay_imitation(tok))
    out.update(_guide_answers())
    out["targets"] = TARGETS
    return out


def _gameplay_imitation(tok) -> dict:
    """Game-play imitation (``gameplay train dagger``), tiny model: labelled moves/s while collecting
    (32 games in lockstep, mixed schedules, template partners, the learner acting) and training
    samples/s (dialog states replayed with their moves, 48 a step), beside the teacher-forcing figure."""
    import dataclasses
    from pathlib import Path

    from agents.dagger import train as dagger
    from agents.dagger.batch import piece_batch
    from agents.dagger.collect import Replay

    cfg = dataclasses.replace(
        dagger.DaggerConfig(**TINY), procedural_games="procedural:8:11", real_houses=False, batch_envs=32
    )
    games = dagger._load_games(cfg, None)
    model, _, _ = dagger._build_model(cfg, Path("unused"), False)
    nav, lineup = dagger._policies(cfg, model, tok)
    # (sighted runner, blind runner) per game set, as the trainer builds them; no blind games here
    runners = [
        (dagger._runner(gs, lineup, cfg.batch_envs, mode="general", max_steps=40), None) for gs in games.train
    ]
    replay = Replay(100_000)
    nav.beta = 0.0
    t = time.perf_counter()
    for rnd in range(3):
        replay.extend(dagger._collect(runners, games, nav, dataclasses.replace(cfg, beta_start=0.0), rnd))
    collect_s = time.perf_counter() - t
    import numpy as np
    import torch

    rng = np.random.default_rng(0)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    model.train()
    n, moves, iters = 48, 0, 4
    t = time.perf_counter()
    for _ in range(iters):
        batch, targets = piece_batch(replay.sample(rng, n), tok, model.config, 40)
        loss = model(batch, targets)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        moves += int((targets >= 0).sum())
    train_s = time.perf_counter() - t
    return {
        "gameplay_collect_moves_per_s": round(replay.moves() / collect_s, 1),
        "gameplay_train_samples_per_s": round(iters * n / train_s, 1),
        "gameplay_train_moves_per_s": round(moves / train_s, 1),
        "gameplay_replay_mean_moves_per_sample": round(replay.moves() / max(1, len(replay)), 2),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))


def _guide_answers() -> dict:
    """Answers a second of the guides in game-play: the template guide, and the tiny seq2seq guide
    (``guide-tiny.yaml`` sizes, untrained, so it talks the full 48 tokens) with its games gathered into
    one batch (``gathers_batch``, the default), without that, reranking 8 samples, and decoding with
    ``transformers``' ``generate`` instead of the model's cached loop (the baseline); 64 games of
    regular every:4 on procedural houses, 32 in lockstep, the follower navigating."""
    import dataclasses

    import yaml

    from agents.seq2seq.data import scripted_examples
    from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel
    from agents.seq2seq.policy import Seq2SeqPolicy
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from gameplay.policy import make_lineup
    from scenarios.sets import load_game_set

    cfg = yaml.safe_load(open("agents/configs/guide-tiny.yaml"))
    names = {f.name for f in dataclasses.fields(Seq2SeqConfig)}
    model = Seq2SeqModel(Seq2SeqConfig(**{k: v for k, v in cfg.items() if k in names}))
    gs = load_game_set("procedural:8:13")
    model.set_output_vocab([e.target for e in scripted_examples(gs, 8)[0]])
    eps = [(k % len(gs), k) for k in range(64)]
    prior = ",rerank=8,pool=human+scripted,prior=1,prior_norm=z"  # the speaker prior: 17 candidates scored
    out = {}
    with tempfile.TemporaryDirectory() as d:
        model.save_pretrained(d)
        guides = {
            "template": lambda: "template",
            "seq2seq": lambda: Seq2SeqPolicy(d),
            "seq2seq_ungathered": lambda: _Ungathered(Seq2SeqPolicy(d)),
            "seq2seq_rerank8": lambda: Seq2SeqPolicy(d + ",rerank=8"),
            "seq2seq_rerank8_prior": lambda: Seq2SeqPolicy(d + prior),
            "seq2seq_rerank8_prior_copied": lambda: Seq2SeqPolicy(d + prior),
            "seq2seq_hf_generate": lambda: Seq2SeqPolicy(d),
        }
        for label, make in guides.items():
            lineup = make_lineup("follower", "template", make())
            runner = BatchRunner(
                lambda: raw_env(games=gs, mode="regular", max_steps=20), lineup, batch_size=32
            )
            t = time.perf_counter()
            with _hf_generate(label == "seq2seq_hf_generate"), _copied_sources(label.endswith("_copied")):
                recs = runner.run(eps if "rerank8" not in label else eps[:32])
            answers = sum(1 for r in recs for u in r.transcript if u.speaker == "guide")
            out[f"guide_{label}_answers_per_s"] = round(answers / (time.perf_counter() - t), 1)
        print({k: v for k, v in out.items()}, flush=True)
    return out


@contextlib.contextmanager
def _hf_generate(on: bool):
    """While inside (``on``), the seq2seq models decode with ``transformers``' ``generate`` instead of
    their own cached loop: the baseline of the guide's answer rate, side by side in one run."""
    from agents.seq2seq.model import Seq2SeqModel

    if not on:
        yield
        return
    plain = Seq2SeqModel.generate
    Seq2SeqModel.generate = functools.partialmethod(plain, _hf=True)
    try:
        yield
    finally:
        Seq2SeqModel.generate = plain


@contextlib.contextmanager
def _copied_sources(on: bool):
    """While inside (``on``), the speaker prior's scoring encodes one copy of the source per candidate
    (the baseline of encoding each source once, ``mean_logprobs(..., rows=...)``)."""
    from agents.seq2seq.model import Seq2SeqModel

    if not on:
        yield
        return
    plain = Seq2SeqModel.mean_logprobs

    def copied(self, sources, features, texts, rows=None, batch=64):
        rows = range(len(texts)) if rows is None else rows
        feats = [features[r] for r in rows] if features is not None else None
        return plain(self, [sources[r] for r in rows], feats, texts, batch=batch)

    Seq2SeqModel.mean_logprobs = copied
    try:
        yield
    finally:
        Seq2SeqModel.mean_logprobs = plain


class _Ungathered:
    """A policy as it is, without ``gathers_batch`` (the batches BatchRunner would give it otherwise)."""

    def __init__(self, inner):
        self.inner = inner

    def reset(self, seeds, slots=None):
        self.inner.reset(seeds, slots)

    def act(self, observations, infos=None, slots=None):
        return self.inner.act(observations, infos, slots)
