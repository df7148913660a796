"""bf16: auto picks bf16 only where the CPU computes it natively, and says so."""

from __future__ import annotations

import pytest

from agents import precision
from agents.precision import RateWatch, parse_bf16, resolve_bf16
from scenarios.errors import ScenarioError


@pytest.mark.parametrize(
    "value, want", [(True, "true"), (False, "false"), ("auto", "auto"), ("Yes", "true"), ("off", "false")]
)
def test_parse_bf16(value, want):
    assert parse_bf16(value) == want


def test_parse_bf16_names_the_field():
    with pytest.raises(ScenarioError, match="config: bf16: expected auto, true or false, got 'fast'"):
        parse_bf16("fast")


def test_explicit_choice_wins(monkeypatch):
    monkeypatch.setattr(precision, "native_bf16", lambda: (False, "no"))
    assert resolve_bf16(True) == (True, "precision: bf16 (bf16: true)")
    assert resolve_bf16("false") == (False, "precision: fp32 (bf16: false)")


@pytest.mark.parametrize("flags, native", [("fpu avx2 fma", False), ("avx2 avx512f avx512_bf16", True)])
def test_auto_follows_the_cpu_flags(tmp_path, monkeypatch, flags, native):
    info = tmp_path / "cpuinfo"
    info.write_text(f"processor\t: 0\nflags\t\t: {flags}\n")
    read = precision._cpu_flags
    monkeypatch.setattr(precision, "_cpu_flags", lambda: read(info))
    precision.native_bf16.cache_clear()
    try:
        use, line = resolve_bf16("auto")
    finally:
        precision.native_bf16.cache_clear()
    assert use is native
    assert line.startswith(f"precision: {'bf16' if native else 'fp32'} (bf16: auto; CPU ")


def test_cpu_flags_unreadable_falls_back_to_timing(tmp_path, monkeypatch):
    assert precision._cpu_flags(tmp_path / "missing") is None
    monkeypatch.setattr(precision, "_cpu_flags", lambda: None)
    monkeypatch.setattr(precision, "_bf16_faster_by_timing", lambda: False)
    precision.native_bf16.cache_clear()
    try:
        assert resolve_bf16("auto")[0] is False
        assert "timed slower than fp32" in resolve_bf16("auto")[1]
    finally:
        precision.native_bf16.cache_clear()


def test_rate_watch_warns_once_when_rounds_are_slow(capsys):
    watch = RateWatch("dagger", tuned_s=12.0, time_limit_min=19, total=400)
    assert [watch.tick(76.0) for _ in range(2)] == [None, None]
    msg = watch.tick(76.0)
    assert msg is not None and "about 15 rounds instead of 95" in msg
    assert watch.tick(76.0) is None  # once
    assert "warning" in capsys.readouterr().err


def test_rate_watch_quiet_at_the_tuned_rate_or_without_a_limit():
    fine = RateWatch("dagger", tuned_s=12.0, time_limit_min=19, total=400)
    assert all(fine.tick(13.0) is None for _ in range(10))
    unlimited = RateWatch("dagger", tuned_s=12.0, time_limit_min=0, total=400)
    assert all(unlimited.tick(90.0) is None for _ in range(10))
