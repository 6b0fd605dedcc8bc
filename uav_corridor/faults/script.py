"""Fault scripts: timed steps anchored on mission phases, in simulated time.

A `Step` acts on a link (`vicon`, `radio`, `camera`) with a fault of `schedule.Fault`, or on
a node process (`node:<name>`, kind `kill`: SIGKILL through the GraphRunner; the node's
restart policy decides what follows). It starts `after_s` of simulated time after the
mission first enters `phase` (`""`: the start of the flight, simulated time 0) and lasts
`duration_s`. The harness turns a step into an absolute `Fault` once its phase is reached
(`Step.fault(anchor_s)`).

As YAML (`uav-corridor faults --script FILE`), a list of mappings with the Step fields:

```yaml
- {target: vicon, kind: loss, probability: 0.2}              # the whole flight
- {target: vicon, kind: blackout, phase: hover_start, after_s: 1.5, duration_s: 0.3}
- {target: camera, kind: black, phase: corridor, after_s: 7, duration_s: 2}
- {target: "node:vanishing_point_node", kind: kill, phase: hover_start, after_s: 0.5}
```
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields
from typing import Any

import yaml

from uav_corridor.faults.schedule import (
    DATAGRAM_FAULTS,
    DIRECTIONS,
    FRAME_FAULTS,
    Fault,
    FaultScriptError,
)

LINKS = ("vicon", "radio", "camera")
NODE_PREFIX = "node:"
#: mission phases a step may be anchored on (uav_corridor.mission.sequencer.MissionPhase)
PHASES = ("", "preflight", "arming", "takeoff", "hover_start", "corridor", "hover_end",
          "return", "landing")
MAX_STEPS = 1000
_NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class Step:
    target: str
    kind: str
    phase: str = ""
    after_s: float = 0.0
    duration_s: float = math.inf
    probability: float = 1.0
    flips: int = 1
    hold: int = 1
    direction: str = "both"

    def __post_init__(self) -> None:
        where = f"step {self.target}/{self.kind}"
        if self.is_kill:
            if not _NODE_NAME.fullmatch(self.node):
                raise FaultScriptError(f"{where}: invalid node name {self.node!r}")
            if self.kind != "kill":
                raise FaultScriptError(f"{where}: a node step's kind must be 'kill'")
        elif self.target not in LINKS:
            raise FaultScriptError(f"{where}: target must be one of {', '.join(LINKS)} or "
                                   f"node:<name>")
        elif self.target == "camera" and self.kind not in FRAME_FAULTS:
            raise FaultScriptError(f"{where}: the camera link takes {', '.join(FRAME_FAULTS)}")
        elif self.target != "camera" and self.kind not in DATAGRAM_FAULTS:
            raise FaultScriptError(f"{where}: a UDP link takes {', '.join(DATAGRAM_FAULTS)}")
        if self.phase not in PHASES:
            raise FaultScriptError(f"{where}: unknown phase {self.phase!r} (one of "
                                   f"{', '.join(p or repr(p) for p in PHASES)})")
        if not (math.isfinite(self.after_s) and 0.0 <= self.after_s <= 1e5):
            raise FaultScriptError(f"{where}: after_s must be in 0..1e5 s, got {self.after_s}")
        if not self.is_kill:
            self.fault(0.0)  # validates the fault's own fields

    @property
    def is_kill(self) -> bool:
        return self.target.startswith(NODE_PREFIX)

    @property
    def node(self) -> str:
        return self.target[len(NODE_PREFIX):] if self.is_kill else ""

    def start_s(self, anchor_s: float) -> float:
        return anchor_s + self.after_s

    def fault(self, anchor_s: float) -> Fault:
        """The fault on the link's clock once the step's phase began at `anchor_s`."""
        return Fault(self.kind, self.start_s(anchor_s), self.duration_s, self.probability,
                     self.flips, self.hold, self.direction)

    def describe(self) -> str:
        when = f"{self.phase or 'start'} + {self.after_s:g} s"
        if self.is_kill:
            return f"kill {self.node} at {when}"
        span = "to the end" if math.isinf(self.duration_s) else f"for {self.duration_s:g} s"
        extra = f", p = {self.probability:g}" if self.probability < 1 else ""
        return f"{self.target} {self.kind} at {when} {span}{extra}"


_FIELDS = {f.name: f for f in fields(Step)}
_NUMBERS = {"after_s", "duration_s", "probability"}
_INTEGERS = {"flips", "hold"}
_STRINGS = {"target", "kind", "phase", "direction"}


def _step(raw: Any, index: int) -> Step:
    where = f"script[{index}]"
    if not isinstance(raw, dict):
        raise FaultScriptError(f"{where}: a step must be a mapping with target and kind")
    unknown = sorted(str(k) for k in raw if k not in _FIELDS)
    if unknown:
        raise FaultScriptError(f"{where}: unknown keys {unknown}")
    for key in ("target", "kind"):
        if key not in raw:
            raise FaultScriptError(f"{where}: '{key}' is required")
    values: dict[str, Any] = {}
    for key, value in raw.items():
        if key in _STRINGS:
            if not isinstance(value, str):
                raise FaultScriptError(f"{where}: {key} must be a string")
        elif key in _INTEGERS:
            if not isinstance(value, int) or isinstance(value, bool):
                raise FaultScriptError(f"{where}: {key} must be an integer")
        elif key in _NUMBERS:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise FaultScriptError(f"{where}: {key} must be a number")
            value = float(value)
        values[key] = value
    if values.get("direction", "both") not in DIRECTIONS:
        raise FaultScriptError(f"{where}: direction must be one of {', '.join(DIRECTIONS)}")
    try:
        return Step(**values)
    except FaultScriptError as exc:
        raise FaultScriptError(f"{where}: {exc}") from None


def parse_script(data: Any) -> tuple[Step, ...]:
    """A loaded YAML script (a list of step mappings) -> steps; FaultScriptError if not."""
    if not isinstance(data, list) or not data:
        raise FaultScriptError("a fault script must be a non-empty list of steps")
    if len(data) > MAX_STEPS:
        raise FaultScriptError(f"a fault script has at most {MAX_STEPS} steps")
    return tuple(_step(raw, i) for i, raw in enumerate(data))


def load_script(text: str) -> tuple[Step, ...]:
    """Parse a YAML fault script."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:  # one line: where and what, as a CLI prints it
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise FaultScriptError(f"fault script is not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise FaultScriptError("fault script is nested too deeply") from None
    return parse_script(data)
