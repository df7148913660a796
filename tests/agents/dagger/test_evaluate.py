"""The NDH table of the game-play report (agents/dagger/evaluate.py): seed means per instance, SR
beside OSR, and the paired differences to a reference group."""

from __future__ import annotations

import json

import pytest

from agents.dagger.evaluate import main, ndh_table


def _write(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return str(path)


def _rows(gp, sr, osr):
    keys = ("gp", "sr", "osr", "spl", "ndtw")
    return [
        {"inst_idx": i, **dict(zip(keys, (g, s, o, 0.0, 0.0)))}
        for i, (g, s, o) in enumerate(zip(gp, sr, osr))
    ]


def test_ndh_table_reports_osr_the_stopping_ratio_and_paired_sr(tmp_path, capsys):
    a = [
        _write(tmp_path / "a0.jsonl", _rows([2, 4, 0, 2], [1, 0, 0, 1], [1, 1, 0, 1])),
        _write(tmp_path / "a1.jsonl", _rows([2, 2, 0, 2], [1, 0, 0, 0], [1, 1, 1, 1])),
    ]
    b = [_write(tmp_path / "b0.jsonl", _rows([1, 1, 1, 1], [0, 0, 0, 0], [1, 0, 0, 0]))]
    table = {r["navigator"]: r for r in ndh_table({"a": a, "b": b}, "b")}
    assert table["a"]["osr"]["mean"] == pytest.approx(7 / 8)
    assert table["a"]["sr_over_osr"] == pytest.approx((3 / 8) / (7 / 8), abs=1e-3)
    assert table["a"]["sr_minus_reference"]["diff_mean"] == pytest.approx(3 / 8)
    assert table["a"]["gp_minus_reference"]["diff_mean"] == pytest.approx(0.75)
    assert "sr_minus_reference" not in table["b"] and table["b"]["sr_over_osr"] == pytest.approx(0.0)
    assert main(["ndh", f"a={','.join(a)}", f"b={b[0]}", "--reference", "b"]) == 0
    assert "SR/OSR 0.43" in capsys.readouterr().out
