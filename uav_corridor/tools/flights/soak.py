"""`uav-corridor bench soak`: the endurance flight of issue 10 (not in CI).

The demo graph in fast mode flies repeated corridor passes (`plan.repeat_until_s`: back
along its track, hover, the corridor again) for `--sim-minutes` of simulated time, then
lands. Meanwhile every `--sample-s` of wall time this process samples each node process's
resident memory (psutil, children included: the sim's renderer) and the queue and drop
counters every node reports on /diagnostics. Afterwards it reads the whole bag back.

Figures: memory per node after the warm-up and at the end (growth, target <= 10 %); queue
and drop counters over the flight; message rates per minute of sim time (steady: the last
three minutes within 15 % of the first three after the warm-up minute); the bag (readable
without damage, at least 99.5 % of the ground truth, as many messages as the recorder
wrote). Exit 0 when every target holds.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: memory growth after the warm-up allowed per node (issue 10)
GROWTH_TARGET = 0.10
#: the rate of the last minutes may differ from that of the first (after the warm-up
#: minute) by this fraction: a leak or a growing queue shows as a trend. The spread of single
#: minutes is reported; it follows the load other jobs put on the machine
RATE_TREND_TARGET = 0.15
TREND_MINUTES = 3
#: topics that flow all the time (their rates must be steady); others are reported only
STEADY_TOPICS = ("/sim/ground_truth", "/mocap/uav/pose", "/state/odometry",
                 "/cmd/attitude_thrust", "/camera/image_raw")
REPORTED_TOPICS = (*STEADY_TOPICS, "/vision/corridor_offset", "/diagnostics")
#: words that make a /diagnostics figure a queue or drop counter (and the recorder's count
#: of messages written, to compare with the bag)
QUEUE_WORDS = frozenset({"drop", "dropped", "drops", "queue", "queued", "discarded", "lost",
                         "late", "skipped", "missed", "backlog", "written"})
#: the ground truth (the sim's 100 Hz) must be in the bag this completely (a reliable topic
#: still loses messages when a subscriber falls a whole history depth behind)
TRUTH_RATE_HZ = 100.0
MIN_TRUTH_FRACTION = 0.995


@dataclass(frozen=True)
class Sample:
    """One sampling instant: resident memory per node [MB] and the queue/drop figures."""

    wall_s: float
    sim_s: float
    rss_mb: dict[str, float]
    counters: dict[str, dict[str, float]]


@dataclass(frozen=True)
class Growth:
    node: str
    after_warmup_mb: float
    end_mb: float
    peak_mb: float

    @property
    def fraction(self) -> float:
        return (self.end_mb - self.after_warmup_mb) / self.after_warmup_mb


@dataclass(frozen=True)
class Rates:
    topic: str
    per_minute_hz: tuple[float, ...]  # full minutes of sim time only

    @property
    def median_hz(self) -> float:
        return float(np.median(self.per_minute_hz)) if self.per_minute_hz else math.nan

    @property
    def spread(self) -> float:
        """Largest deviation of a minute from the median, as a fraction of it."""
        if not self.per_minute_hz or not self.median_hz > 0:
            return math.nan
        return float(np.max(np.abs(np.array(self.per_minute_hz) - self.median_hz))
                     / self.median_hz)

    @property
    def trend(self) -> float:
        """Mean rate of the last TREND_MINUTES minutes over that of the first ones after
        the first (warm-up) minute; NaN when there are too few minutes."""
        rates = self.per_minute_hz[1:]
        if len(rates) < 2 * TREND_MINUTES:
            return math.nan
        first = float(np.mean(rates[:TREND_MINUTES]))
        return float(np.mean(rates[-TREND_MINUTES:])) / first if first > 0 else math.nan


@dataclass(frozen=True)
class BagCheck:
    readable: bool
    problems: tuple[str, ...]
    messages: int
    duration_s: float
    size_mb: float
    truth_gap_s: float
    truth_fraction: float  # ground-truth messages in the bag / expected at TRUTH_RATE_HZ
    topic_counts: dict[str, int] = field(default_factory=dict)


# --- the analysis (pure) ----------------------------------------------------------------------

def _median(values: Iterable[float]) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.median(values)) if values else math.nan


def memory_growth(samples: Sequence[Sample], warmup_s: float, window: int = 3
                  ) -> list[Growth]:
    """Per node: median RSS of the first `window` samples after the warm-up (sim time) and
    of the last `window`, and the peak. Nodes seen in fewer samples are left out."""
    after = [s for s in samples if s.sim_s >= warmup_s]
    nodes = sorted({n for s in after for n in s.rss_mb})
    out = []
    for node in nodes:
        series = [s.rss_mb[node] for s in after if node in s.rss_mb]
        if len(series) < 2 * window:
            continue
        out.append(Growth(node, _median(series[:window]), _median(series[-window:]),
                          max(series)))
    return out


def counter_trends(samples: Sequence[Sample], warmup_s: float
                   ) -> dict[str, tuple[float, float, float]]:
    """'node: key' -> (value after the warm-up, at the end, largest) of each counter."""
    after = [s for s in samples if s.sim_s >= warmup_s]
    out: dict[str, tuple[float, float, float]] = {}
    keys = sorted({(n, k) for s in after for n, values in s.counters.items() for k in values})
    for node, key in keys:
        series = [s.counters[node][key] for s in after
                  if key in s.counters.get(node, {}) and math.isfinite(s.counters[node][key])]
        if series:
            out[f"{node}: {key}"] = (series[0], series[-1], max(series))
    return out


def rates_per_minute(stamps_s: dict[str, Sequence[float]], start_s: float, end_s: float,
                     bin_s: float = 60.0) -> list[Rates]:
    """Message rate of each topic in each full `bin_s` of [start, end] (log times)."""
    full = int((end_s - start_s) // bin_s)
    out = []
    for topic, stamps in stamps_s.items():
        index = np.floor((np.asarray(stamps, float) - start_s) / bin_s)
        index = index[(index >= 0) & (index < full)].astype(int)  # half-open bins
        counts = np.bincount(index, minlength=full) if full else np.zeros(0)
        out.append(Rates(topic, tuple(float(c) / bin_s for c in counts)))
    return out


def diagnostics_counters(values: dict[str, str]) -> dict[str, float]:
    """The queue and drop figures of one node's /diagnostics values, as numbers."""
    out = {}
    for key, text in values.items():
        if QUEUE_WORDS & set(re.findall(r"[a-z]+", key.lower())):
            try:
                out[key] = float(text)
            except ValueError:
                continue
    return out


def check_bag(bag: Path) -> tuple[BagCheck, dict[str, list[float]]]:
    """Read every message of the bag (damage is a problem); per topic the times [s]: the
    header stamps of the reported topics (all have a header: the recorder's own pauses do
    not count), the log times of the others."""
    from uav_corridor.bag.reader import BagReader
    from uav_corridor.bag.writer import header_stamp_ns

    reader = BagReader(bag)
    summary = reader.summary()
    stamps: dict[str, list[float]] = {}
    messages = 0
    for raw in reader.messages():
        messages += 1
        stamp = header_stamp_ns(raw.data) if raw.topic in REPORTED_TOPICS else None
        stamps.setdefault(raw.topic, []).append(
            (stamp if stamp is not None else raw.log_time_ns) * 1e-9)
    truth = np.sort(np.asarray(stamps.get("/sim/ground_truth", []), float))
    gap = float(np.diff(truth).max()) if len(truth) > 1 else math.inf
    expected = round((truth[-1] - truth[0]) * TRUTH_RATE_HZ) + 1 if len(truth) else 0
    problems = tuple(summary.problems) + tuple(reader.problems)
    return BagCheck(not problems and messages == summary.message_count, problems, messages,
                    summary.duration_ns * 1e-9, summary.size_bytes / 1e6, gap,
                    len(truth) / expected if expected else 0.0,
                    {t: len(v) for t, v in sorted(stamps.items())}), stamps


# --- the flight -------------------------------------------------------------------------------

def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim-minutes", type=float, default=10.0, metavar="MIN",
                        help="flight length in simulated time [min] (then it lands)")
    parser.add_argument("--warmup-s", type=float, default=60.0, metavar="S",
                        help="simulated time before memory and counters are judged [s]")
    parser.add_argument("--sample-s", type=float, default=5.0, metavar="S",
                        help="wall time between memory samples [s]")
    parser.add_argument("--corridor-length", type=float, default=0.0, metavar="M",
                        help="corridor length [m] (default: config/corridor.yaml's)")
    parser.add_argument("--hover", type=float, default=3.0, metavar="S",
                        help="hover before and after each pass [s]")
    parser.add_argument("--wall-limit", type=float, default=3600.0, metavar="S",
                        help="give up after this much wall time [s]")
    parser.add_argument("--out", type=Path, default=Path("out/soak"),
                        help="parent directory of the run's output directory")
    parser.add_argument("--quiet", action="store_true", help="no live status line")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.graph.spec import load_graph
    from uav_corridor.mission.demo import DemoOptions, corridor_of, demo_graph, with_parameters
    from uav_corridor.tools.errors import UsageError
    from uav_corridor.tools.flights.supervisor import Supervisor, print_status
    from uav_corridor.util.paths import config_dir

    if args.sim_minutes <= 0 or args.sample_s <= 0:
        raise UsageError("--sim-minutes and --sample-s must be positive")
    out_dir = (args.out / time.strftime("%Y%m%d-%H%M%S")).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    base = load_graph(config_dir() / "graphs" / "corridor_flight.yaml", config_dir())
    options = DemoOptions(headless_fast=True, duration_s=args.wall_limit,
                          corridor_length_m=args.corridor_length, hover_s=args.hover,
                          free_ports=True)
    spec = with_parameters(demo_graph(base, options, out_dir), {
        "mission_node": {"plan.repeat_until_s": 60.0 * args.sim_minutes,
                         "plan.step_timeout_s": 600.0}})
    corridor = corridor_of(base, args.corridor_length)
    print(f"soak: {args.sim_minutes:g} min of sim time of corridor passes "
          f"({corridor.length_m:g} m), fast mode; output in {out_dir}", flush=True)
    supervisor = Supervisor(spec, out_dir / "logs", corridor, wall_limit_s=args.wall_limit,
                            status=None if args.quiet else print_status, status_period_s=5.0)
    sampler = _Sampler(supervisor.runner, args.sample_s)
    end = supervisor.run(sampler.tick)
    phase = f"failed: {end.failure}" if end.failure else end.phase
    return _report(out_dir, sampler.samples, phase, end.wall_s, args)


def _rss_mb(pid: int) -> float:
    import psutil

    try:
        proc = psutil.Process(pid)
        total = proc.memory_info().rss
        for child in proc.children(recursive=True):
            try:
                total += child.memory_info().rss
            except psutil.Error:
                continue
        return total / 1e6
    except psutil.Error:
        return math.nan


class _Sampler:
    """The soak's per-turn work: every `period_s` of wall time, memory and counters."""

    def __init__(self, runner: Any, period_s: float) -> None:
        self.runner = runner
        self.period_s = period_s
        self.samples: list[Sample] = []
        self._next_s = 0.0

    def tick(self, watch: Any, wall_s: float) -> str:
        if wall_s >= self._next_s:
            self._next_s = wall_s + self.period_s
            self.samples.append(Sample(
                wall_s, watch.monitor.sim_time_s,
                {r.entry.name: _rss_mb(r.proc.pid) for r in self.runner.runs
                 if r.proc is not None and r.proc.poll() is None},
                {node: diagnostics_counters(values)
                 for node, values in watch.diagnostics.items()}))
        return ""


def _report(out_dir: Path, samples: list[Sample], phase: str, wall_s: float,
            args: argparse.Namespace) -> int:
    bags = sorted(out_dir.glob("flight*/*.mcap"))
    if not bags:
        print(f"soak: no bag in {out_dir}")
        return 1
    bag, stamps = check_bag(bags[0].parent)
    end_s = max((s.sim_s for s in samples), default=0.0)
    growth = memory_growth(samples, args.warmup_s)
    counters = counter_trends(samples, args.warmup_s)
    rates = rates_per_minute({t: stamps.get(t, []) for t in REPORTED_TOPICS},
                             min(stamps.get("/sim/ground_truth", [0.0])), end_s)
    print(f"soak: {end_s / 60:.1f} min of sim time in {wall_s / 60:.1f} min of wall time "
          f"(real-time factor {end_s / wall_s:.2f}); mission {phase or 'none'}")
    print(f"\nmemory after {args.warmup_s:g} s of warm-up (RSS, MB; target <= "
          f"{GROWTH_TARGET:.0%} growth)")
    print(f"  {'node':<22} {'warm':>8} {'end':>8} {'peak':>8} {'growth':>8}")
    for g in growth:
        print(f"  {g.node:<22} {g.after_warmup_mb:8.1f} {g.end_mb:8.1f} {g.peak_mb:8.1f} "
              f"{g.fraction:+8.1%}")
    print("\nqueues and drops after the warm-up (first / last / largest)")
    for name, (first, last, peak) in counters.items():
        print(f"  {name:<52} {first:10.0f} {last:10.0f} {peak:10.0f}")
    print(f"\nmessage rates per minute of sim time [Hz] (steady: the last {TREND_MINUTES} "
          f"minutes within {RATE_TREND_TARGET:.0%} of the first {TREND_MINUTES} after the "
          "first)")
    for r in rates:
        minutes = " ".join(f"{v:6.1f}" for v in r.per_minute_hz)
        print(f"  {r.topic:<26} median {r.median_hz:6.1f}  spread {r.spread:6.1%}  trend "
              f"{r.trend:6.3f}  {minutes}")
    print(f"\nbag: {bag.messages} messages, {bag.duration_s:.0f} s, {bag.size_mb:.0f} MB, "
          f"readable without damage: {bag.readable}; ground truth {bag.truth_fraction:.2%} "
          f"complete, largest gap {bag.truth_gap_s * 1e3:.0f} ms"
          + (f"; problems: {bag.problems}" if bag.problems else ""))
    recorder = [s.counters.get("bag_recorder", {}) for s in samples]
    dropped = max((c.get("dropped", 0.0) for c in recorder), default=0.0)
    written = max((c.get("written", 0.0) for c in recorder), default=math.inf)
    verdict = {
        "mission done": phase.startswith("done"),
        f"memory growth <= {GROWTH_TARGET:.0%}": bool(growth) and all(
            g.fraction <= GROWTH_TARGET for g in growth),
        "rates steady": None if any(math.isnan(r.trend) for r in rates
                                    if r.topic in STEADY_TOPICS) else
        all(abs(r.trend - 1.0) <= RATE_TREND_TARGET for r in rates if r.topic in STEADY_TOPICS),
        "bag complete and readable": bag.readable and bag.truth_fraction >= MIN_TRUTH_FRACTION
        and bag.duration_s >= 0.95 * end_s and bag.messages >= written,
        "recorder dropped nothing": dropped == 0.0,
    }
    for name, ok in verdict.items():  # None: the flight is too short to judge it
        print(f"  {'n/a ' if ok is None else 'pass' if ok else 'FAIL'}  {name}"
              + (f" (needs {1 + 2 * TREND_MINUTES} min of sim time)" if ok is None else ""))
    (out_dir / "soak.json").write_text(json.dumps({
        "sim_s": end_s, "wall_s": wall_s, "mission": phase, "verdict": verdict,
        "memory": [asdict(g) | {"growth": g.fraction} for g in growth],
        "counters": counters, "rates": [asdict(r) for r in rates],
        "bag": asdict(bag), "samples": [asdict(s) for s in samples]}, indent=1, default=str))
    return 0 if all(ok is not False for ok in verdict.values()) else 1
