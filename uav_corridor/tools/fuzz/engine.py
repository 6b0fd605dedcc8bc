"""A small, deterministic fuzzer for every parser of outside data in the project.

No installed library fuzzes Python code without instrumentation (atheris is not available),
so this is a plain mutation fuzzer written here: each `Target` generates cases from a seeded
`random.Random` (structure-aware inputs built from the wire layout, then byte- or text-level
mutations of them: bit flips, interesting integers and IEEE-754 values, insertions,
deletions, truncation, duplication, random garbage) and checks one parser with them.

A case ends in one of three ways:

- **accepted**: the parser returned a result, and the result passed the target's property
  checks (finite values, values in range, every datagram counted once, ...);
- **rejected**: the parser raised the typed error it documents (`Target.clean`);
- **failure**: any other exception, or a `PropertyViolationError` (a result that must not be).

`run_target(target, cases, seed)` gives a `TargetReport` (counts, failures with the input
that caused them, the slowest case); the tests (`test/tools/fuzz/`) run a bounded number of
cases per target, `uav-corridor bench fuzz --cases N` runs many more. Same seed, same cases.
The targets, one per parser, are in `tools.fuzz.targets`. Node message callbacks are fuzzed
in-process by the tests (they need rclpy).
"""

from __future__ import annotations

import math
import random
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

#: IEEE-754 doubles that break careless numeric code.
INTERESTING_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e9,
                      -1e9, 1.0, -1.0, 3.4e38)
INTERESTING_INTS = (0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0x8000, 0xFFFF, 0x7FFFFFFF, 0x80000000,
                    0xFFFFFFFF)
#: YAML scalars that break careless loaders (non-finite, huge, wrong type, empty, aliases).
YAML_SCALARS = (".nan", ".inf", "-.inf", "-1", "0", "1e400", "99999999999999999999999999",
                "[]", "{}", "null", "true", "'x'", "!!binary AAEC", "[1, [2, [3]]]", "~",
                "0x1F", "1.5", "'\\0'", "\"\\xff\"", "&a [*a]", "-0.0")


class PropertyViolationError(AssertionError):
    """A parser result that must not happen (non-finite value, out of range, miscounted)."""


def require(condition: bool, text: str) -> None:
    if not condition:
        raise PropertyViolationError(text)


def all_finite(values: Iterable[float]) -> bool:
    return all(math.isfinite(float(v)) for v in values)


# --- mutators ------------------------------------------------------------------------------

def mutate_bytes(data: bytes, rng: random.Random, max_len: int = 4096,
                 rounds: int | None = None) -> bytes:
    """1-4 random byte-level mutations of `data` (result at most `max_len` bytes)."""
    buf = bytearray(data)
    for _ in range(rounds if rounds is not None else rng.randint(1, 4)):
        op = rng.randrange(11)
        pos = rng.randrange(len(buf) + 1)
        if op == 0 and buf:  # flip one bit
            p = rng.randrange(len(buf))
            buf[p] ^= 1 << rng.randrange(8)
        elif op == 1 and buf:  # an interesting byte
            buf[rng.randrange(len(buf))] = rng.choice((0, 1, 0x7F, 0x80, 0xFE, 0xFF))
        elif op == 2:  # insert random bytes
            buf[pos:pos] = rng.randbytes(rng.randint(1, 16))
        elif op == 3 and buf:  # delete a range
            del buf[pos:pos + rng.randint(1, 16)]
        elif op == 4:  # truncate
            del buf[pos:]
        elif op == 5 and buf:  # duplicate a range
            start = rng.randrange(len(buf))
            buf[pos:pos] = buf[start:start + rng.randint(1, 32)]
        elif op == 6:  # an interesting double, either byte order
            value = struct.pack(rng.choice("<>") + "d", rng.choice(INTERESTING_FLOATS))
            buf[pos:pos + 8] = value
        elif op == 7:  # an interesting float32
            buf[pos:pos + 4] = struct.pack(rng.choice("<>") + "f", rng.choice(
                (math.nan, math.inf, -math.inf, -0.0, 3.4e38, 1e-45)))
        elif op == 8:  # an interesting 16/32-bit integer
            width = rng.choice((2, 4))
            value = rng.choice(INTERESTING_INTS) & ((1 << (8 * width)) - 1)
            buf[pos:pos + width] = value.to_bytes(width, rng.choice(("little", "big")))
        elif op == 9:  # overwrite a run with garbage
            n = rng.randint(1, 64)
            buf[pos:pos + n] = rng.randbytes(n)
        else:  # append garbage
            buf += rng.randbytes(rng.randint(1, 32))
    return bytes(buf[:max_len])


def mutate_text(text: str, rng: random.Random) -> bytes:
    """1-3 YAML-aware mutations of a text file; returns bytes (may not be valid UTF-8)."""
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(8)
        i = rng.randrange(len(lines)) if lines else 0
        if not lines:
            lines = [rng.choice(YAML_SCALARS)]
        elif op <= 2:  # replace a value (after the first ':' or '-') by an evil scalar
            line = lines[i]
            cut = max(line.find(": "), line.find("- "))
            head = line[:cut + 2] if cut >= 0 else line.split(":")[0] + ": "
            lines[i] = head + rng.choice(YAML_SCALARS)
        elif op == 3:
            del lines[i]
        elif op == 4:
            lines.insert(i, lines[rng.randrange(len(lines))])
        elif op == 5:
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == 6:  # indentation damage
            lines[i] = " " * rng.randint(0, 6) + lines[i].lstrip()
        else:
            lines.insert(i, "  " * rng.randint(0, 3) + rng.choice(
                ("x: 1", "? [a]", "- - -", "[" * rng.randint(1, 200), "{a: {b: {c: [}}",
                 "key: &anchor value", "other: *anchor", "!!python/object:os.system {}")))
    data = "\n".join(lines).encode()
    if rng.random() < 0.15:  # byte-level damage too (invalid UTF-8, NULs, truncation)
        data = mutate_bytes(data, rng, max_len=1 << 16)
    if rng.random() < 0.01:  # pathological nesting
        data = b"a: " + b"[" * rng.randint(200, 1500)
    return data


def random_float(rng: random.Random, scale: float = 1e3) -> float:
    """Mostly plausible values, sometimes an interesting one."""
    if rng.random() < 0.2:
        return rng.choice(INTERESTING_FLOATS)
    return rng.uniform(-scale, scale)


# --- the runner ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Failure:
    """A case that ended in an unexpected exception or a property violation."""

    target: str
    case: int
    error: str
    input_excerpt: str


@dataclass
class TargetReport:
    name: str
    cases: int = 0
    accepted: int = 0
    rejected: int = 0
    failures: list[Failure] = field(default_factory=list)
    failure_count: int = 0
    #: failure count per exception type (all failures, also those not kept)
    kinds: dict[str, int] = field(default_factory=dict)
    slowest_case_s: float = 0.0
    total_s: float = 0.0


@dataclass
class Target:
    """One parser under fuzzing: `generate(rng)` -> input, `check(input)` -> None (accepted)
    or raises (a `clean` error = rejected; anything else = failure)."""

    name: str
    description: str
    generate: Callable[[random.Random], Any]
    check: Callable[[Any], None]
    clean: tuple[type[BaseException], ...]
    close: Callable[[], None] = lambda: None


def excerpt(value: Any, limit: int = 160) -> str:
    if isinstance(value, (bytes, bytearray)):
        text = bytes(value[:limit // 2]).hex()
        return text + ("..." if len(value) > limit // 2 else "") + f" ({len(value)} bytes)"
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def run_target(target: Target, cases: int, seed: int = 0, keep_failures: int = 20,
               is_known: Callable[[Failure], bool] | None = None) -> TargetReport:
    """Run `cases` generated inputs through one target (deterministic for a seed).

    Failures that `is_known` recognises (findings already reported) are counted but not kept.
    """
    rng = random.Random(f"{target.name}:{seed}")
    report = TargetReport(target.name)
    start = time.perf_counter()
    for index in range(cases):
        value = target.generate(rng)
        t0 = time.perf_counter()
        try:
            target.check(value)
        except target.clean:
            report.rejected += 1
        except (Exception, RecursionError) as exc:
            failure = Failure(target.name, index, f"{type(exc).__name__}: {exc}"[:300],
                              excerpt(value))
            report.failure_count += 1
            report.kinds[type(exc).__name__] = report.kinds.get(type(exc).__name__, 0) + 1
            if (is_known is None or not is_known(failure)) and \
                    len(report.failures) < keep_failures:
                report.failures.append(failure)
        else:
            report.accepted += 1
        report.slowest_case_s = max(report.slowest_case_s, time.perf_counter() - t0)
        report.cases += 1
    report.total_s = time.perf_counter() - start
    return report
