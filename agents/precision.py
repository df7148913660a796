"""Training precision that fits the machine: ``bf16: auto`` autocasts to bf16 only where the CPU
computes it natively.

Why: on a CPU without AVX-512-BF16 or AMX (an AVX2-only AMD EPYC, say), bf16 autocast is emulated
and about 6x slower than fp32, so a time-limited run silently trains a sixth of its rounds.
"""

from __future__ import annotations

import contextlib
import functools
import platform
import sys
import time
from pathlib import Path
from typing import Any

from scenarios.errors import ScenarioError

#: CPU flags (``/proc/cpuinfo``) that mean bf16 matrix products run natively.
NATIVE_BF16_FLAGS = ("avx512_bf16", "amx_bf16", "bf16")

#: The values ``bf16`` takes in a config.
BF16_CHOICES = ("auto", "true", "false")


def _cpu_flags(cpuinfo: Path = Path("/proc/cpuinfo")) -> set[str] | None:
    """The CPU's feature flags (x86 ``flags`` or ARM ``Features``), or None where they cannot be read."""
    try:
        text = cpuinfo.read_text()
    except OSError:
        return None
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("flags", "Features"):
            return set(value.split())
    return None


def _bf16_faster_by_timing(size: int = 256, reps: int = 8) -> bool:
    """True when a bf16-autocast matrix product is at least as fast as fp32 here (a short timing,
    for machines whose flags cannot be read)."""
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)

    def best(bf16: bool) -> float:
        times = []
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            for _ in range(reps):
                t0 = time.perf_counter()
                a @ b
                times.append(time.perf_counter() - t0)
        return min(times)

    return best(True) <= best(False)


@functools.lru_cache(maxsize=1)
def native_bf16() -> tuple[bool, str]:
    """(whether this CPU computes bf16 natively, why): from its flags where readable, else timed."""
    import torch

    cap = torch.backends.cpu.get_cpu_capability()
    flags = _cpu_flags()
    if flags is not None:
        found = sorted(f for f in NATIVE_BF16_FLAGS if f in flags)
        if found:
            return True, f"CPU {cap} with {', '.join(found)}"
        return False, f"CPU {cap} ({platform.machine()}) has no native bf16"
    fast = _bf16_faster_by_timing()
    return fast, f"CPU {cap}: a bf16 matmul timed {'at least as fast as' if fast else 'slower than'} fp32"


def parse_bf16(value: Any, where: str = "config: bf16") -> str:
    """``value`` (a bool or a string) as one of :data:`BF16_CHOICES`; a ScenarioError otherwise."""
    text = str(value).strip().lower()
    text = {"1": "true", "yes": "true", "on": "true", "0": "false", "no": "false", "off": "false"}.get(
        text, text
    )
    if text not in BF16_CHOICES:
        raise ScenarioError(f"{where}: expected auto, true or false, got {value!r}")
    return text


def resolve_bf16(value: Any, where: str = "config: bf16") -> tuple[bool, str]:
    """(use bf16 autocast, the line that says why) for a config's ``bf16`` value."""
    choice = parse_bf16(value, where)
    if choice != "auto":
        return choice == "true", f"precision: {'bf16' if choice == 'true' else 'fp32'} (bf16: {choice})"
    native, why = native_bf16()
    return native, f"precision: {'bf16' if native else 'fp32'} (bf16: auto; {why})"


def log_precision(value: Any, name: str, quiet: bool = False) -> bool:
    """Resolve ``value`` and print the choice to stderr as ``NAME: precision: ...``; whether to use bf16."""
    use, line = resolve_bf16(value)
    if not quiet:
        print(f"{name}: {line}", file=sys.stderr)
    return use


def autocast(enabled: bool) -> contextlib.AbstractContextManager:
    """bf16 CPU autocast when ``enabled``, else a no-op."""
    import torch

    return torch.autocast("cpu", dtype=torch.bfloat16) if enabled else contextlib.nullcontext()


class RateWatch:
    """Warns once when a time-limited run's rounds take far longer than where its config was tuned.

    ``tuned_s`` is the seconds a round (or iteration) took there; after ``after`` rounds, a mean more
    than ``factor`` times it prints how many rounds the time limit will allow.
    """

    def __init__(
        self,
        name: str,
        tuned_s: float,
        time_limit_min: float,
        total: int,
        after: int = 3,
        factor: float = 2.0,
    ) -> None:
        self.name, self.tuned_s, self.limit_s, self.total = name, tuned_s, 60 * time_limit_min, total
        self.after, self.factor = after, factor
        self.times: list[float] = []
        self.warned = False

    def tick(self, seconds: float) -> str | None:
        """Record one round's seconds; the warning line the first time the rate is too slow."""
        if self.warned or self.tuned_s <= 0 or self.limit_s <= 0:
            return None
        self.times.append(seconds)
        if len(self.times) < self.after:
            return None
        mean = sum(self.times) / len(self.times)
        if mean <= self.factor * self.tuned_s:
            self.times = self.times[-self.after :]
            return None
        self.warned = True
        can = int(self.limit_s / mean)
        planned = min(self.total, int(self.limit_s / self.tuned_s))
        msg = (
            f"{self.name}: warning: a round takes {mean:.1f} s, against {self.tuned_s:.1f} s where this "
            f"config was tuned; the time limit allows about {can} rounds instead of {planned} "
            "(is bf16 emulated here, or the machine loaded?)"
        )
        print(msg, file=sys.stderr)
        return msg
