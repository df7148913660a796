"""The guide scorecard: spec, BLEU and table, on one held-out house with scripted guides."""

from __future__ import annotations

import json

import pytest
import yaml

from agents.seq2seq import scorecard
from scenarios.errors import ScenarioError


def test_parse_guides_groups_seeds_by_name():
    got = scorecard.parse_guides(["s2s=seq2seq:a", "template=template", "s2s=seq2seq:b"])
    assert got == {"s2s": ["seq2seq:a", "seq2seq:b"], "template": ["template"]}
    for bad in ("noequals", "=template", "x y=template", "s2s="):
        with pytest.raises(ScenarioError, match="NAME=SPEC"):
            scorecard.parse_guides([bad])


def test_the_test_houses_are_the_navigators(data_dir):
    from agents.dagger.houses import house_split

    houses = scorecard.test_houses(data_dir)
    assert houses == house_split(data_dir, "ndh/val_seen.json", 0.33, 0.15, 0).test and len(houses) == 15
    import json as _json

    train = set(_json.loads((data_dir / "splits.json").read_text())["train"])
    assert set(houses) <= train


def test_scorecard_end_to_end(data_dir, tmp_path, monkeypatch):
    from gameplay.tournament import parse_spec, run_tournament

    house = scorecard.test_houses(data_dir)[0]
    monkeypatch.setattr(scorecard, "test_houses", lambda d, part="test": (house,))
    guides = scorecard.parse_guides(["template=template", "random=random-answer"])
    spec_file = tmp_path / "spec.yaml"
    spec = scorecard.write_spec(guides, [], data_dir, spec_file)
    names = [lu["name"] for lu in spec["lineups"]]
    assert names == ["explorer.0@none.0", "follower.0@none.0", "follower.0@template.0", "follower.0@random.0"]
    assert spec["mode"] == "regular" and spec["ask_every"] == 4 and spec["scenarios"] == [f"cvdn:{house}"]
    loaded = yaml.safe_load(spec_file.read_text())
    loaded["data"] = str(data_dir)
    run_tournament(parse_spec(loaded, source="spec.yaml"), tmp_path / "run", workers=1, progress=False)

    bleu = scorecard.bleu_scores(guides, data_dir)
    assert bleu["houses"] == [house] and bleu["pairs"]["r2r"] > 0
    for name in guides:
        assert 0 <= bleu[name]["bleu_ndh"] <= 100 and 0 <= bleu[name]["bleu_r2r"] <= 100
    table = scorecard.scorecard_table(tmp_path / "run", bleu)
    rows = {(r["listener"], r["guide"]): r for r in table}
    assert set(rows) == {
        ("explorer", "none"),
        ("follower", "none"),
        ("follower", "template"),
        ("follower", "random"),
    }
    # the template guide reads out the shortest path: the follower does better with it than without
    assert rows[("follower", "template")]["gp"]["mean"] > rows[("follower", "random")]["gp"]["mean"]
    assert rows[("follower", "template")]["gp_minus_none"]["diff_mean"] > 0
    assert rows[("follower", "template")]["bleu_ndh"] == bleu["template"]["bleu_ndh"]
    md = scorecard.markdown(table)
    assert md.count("\n") == len(table) + 1 and "| follower | template | 1 |" in md
    scorecard.plot(table, tmp_path / "plot.png")
    assert (tmp_path / "plot.png").stat().st_size > 1000
    assert json.loads(json.dumps(table))  # the JSON the CLI writes


def test_all_learned_spec_pairs_the_learned_lineups_with_the_scripted_one(data_dir, tmp_path, monkeypatch):
    import torch

    from agents.text import load_tokenizer
    from agents.visitron.model import VisitronConfig, build_model
    from gameplay.tournament import parse_spec

    house = scorecard.test_houses(data_dir)[0]
    monkeypatch.setattr(scorecard, "test_houses", lambda d, part="test": (house,))
    tok = load_tokenizer()
    torch.manual_seed(0)
    nav = tmp_path / "nav"
    sizes = dict(hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32)
    build_model(
        VisitronConfig(**sizes, action_embed=16, max_text_tokens=96, max_tag_tokens=24), tok
    ).save_pretrained(nav, tok)
    spec = scorecard.write_all_learned_spec(
        str(nav), "every:3", "template", ["template", "random-answer"], data_dir, tmp_path / "s.yaml"
    )
    lineups = {lu["name"]: lu for lu in spec["lineups"]}
    assert list(lineups) == [
        "scripted.0@template.0",
        "learned.0@none.0",
        "learned-template.0@template.0",
        "learned.0@all-learned.0",
        "learned.0@all-learned.1",
    ]
    assert lineups["scripted.0@template.0"] == {
        "name": "scripted.0@template.0",
        "navigator": "follower",
        "mode": "regular",
    }
    assert spec["mode"] == "general" and spec["ask_every"] == 4
    assert lineups["learned.0@all-learned.1"]["guide"] == "random-answer"
    loaded = yaml.safe_load((tmp_path / "s.yaml").read_text())
    loaded["data"] = str(data_dir)
    parsed = parse_spec(loaded, source="s.yaml")  # every agent resolves
    assert len(parsed.lineups) == 5
