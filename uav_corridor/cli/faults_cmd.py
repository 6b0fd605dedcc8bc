"""`uav-corridor faults`: fly fault scenarios in the closed loop and judge the recorded flights.

    uav-corridor faults --list
    uav-corridor faults ride_through mocap_lost radio_lost --out out/faults
    uav-corridor faults --script my_faults.yaml --name my_test --radio mavlink

Each scenario is one flight of the demo graph (fast mode, short corridor, free ports, a
ROS_DOMAIN_ID of its own: `util.ros_domain`) with
the fault proxy and relay spliced into its links (`uav_corridor.faults`). The output
directory of each flight holds the bag, the node logs and faults.json (what was injected
when, the proxy counters, the thresholds and every check with its measured value). Exit
code 0 when every check of every flight passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from uav_corridor.tools.errors import UsageError
from uav_corridor.util.ros_domain import isolate_ros_domain

if TYPE_CHECKING:
    from uav_corridor.faults.scenarios import Scenario


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from uav_corridor.faults.scenarios import SCENARIOS

    parser.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                        help=f"scenarios to fly (default: all): {', '.join(SCENARIOS)}")
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    parser.add_argument("--script", type=Path, metavar="YAML",
                        help="fly a fault script instead (faults.script format)")
    parser.add_argument("--name", default="script", help="name of a --script flight")
    parser.add_argument("--radio", choices=("", "dsm2", "mavlink"), default="",
                        help="radio link (default: the scenario's)")
    parser.add_argument("--vehicle", default="quad_plus", help="demo vehicle")
    parser.add_argument("--wall-limit", type=float, default=300.0, metavar="S",
                        help="wall-clock limit of each flight [s]")
    parser.add_argument("--out", type=Path, default=Path("out/faults"),
                        help="parent directory of the flights' output directories")
    parser.add_argument("--quiet", action="store_true", help="no live status line")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.faults.scenarios import SCENARIOS, Scenario
    from uav_corridor.faults.schedule import FaultScriptError
    from uav_corridor.faults.script import load_script

    if args.list:
        for scenario in SCENARIOS.values():
            print(f"{scenario.name}: {scenario.summary}\n    expected: {scenario.expected}")
            for step in scenario.steps:
                print(f"    - {step.describe()}")
        return 0
    if args.script is not None:
        try:
            steps = load_script(args.script.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise UsageError(f"cannot read {args.script}: {exc}") from None
        except FaultScriptError as exc:
            raise UsageError(f"{args.script}: {exc}") from None
        restart = tuple((s.node, "on-failure") for s in steps if s.is_kill)
        scenarios = [Scenario(args.name, f"script {args.script}", "no collision", steps,
                              restart=restart)]
    else:
        unknown = sorted(set(args.scenarios) - set(SCENARIOS))
        if unknown:
            raise UsageError(f"unknown scenarios {unknown} (one of {sorted(SCENARIOS)})")
        scenarios = [SCENARIOS[n] for n in (args.scenarios or SCENARIOS)]
    claim = isolate_ros_domain()  # flights side by side on one machine never mix
    print(f"faults: ROS_DOMAIN_ID {claim.domain_id}")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    failed = 0
    for scenario in scenarios:
        failed += not fly(scenario, args.out.resolve() / f"{stamp}-{scenario.name}", args)
    print(f"faults: {len(scenarios) - failed} of {len(scenarios)} flights as expected")
    return 1 if failed else 0


def fly(scenario: Scenario, out_dir: Path, args: argparse.Namespace) -> bool:
    """One flight, judged; prints the checks, writes them into faults.json."""
    from uav_corridor.tools.flights.evidence import read_evidence
    from uav_corridor.tools.flights.faults import FaultFlight, FlightOptions
    from uav_corridor.tools.flights.outcomes import evaluate

    options = FlightOptions(vehicle=args.vehicle, radio=args.radio,
                            wall_limit_s=args.wall_limit)

    def status(line: str) -> None:
        if not args.quiet:
            print("\r" + line[:150].ljust(150), end="", flush=True)

    flight = FaultFlight(scenario, out_dir, options, status=status)
    print(f"faults: {flight.scenario.name}: {flight.scenario.summary}; output in {out_dir}",
          flush=True)
    record = flight.run()
    if not args.quiet:
        print()
    print(f"  flown: {record.sim_end_s:.1f} s sim in {record.wall_s:.0f} s, stopped: "
          f"{record.stop_reason}")
    if not record.bag:
        print("  FAIL  no bag was recorded", file=sys.stderr)
        return False
    checks = evaluate(record, read_evidence(Path(record.bag), flight.corridor))
    record.checks = [c.as_dict() for c in checks]
    record.write(out_dir / "faults.json")
    for c in checks:
        print(f"  {'pass' if c.passed else 'FAIL'}  {c.name}: {c.measured}"
              + ("" if c.passed else f" (expected {c.expected})"))
    ok = all(c.passed for c in checks) and not record.failure
    if record.failure:
        print(f"  FAIL  {record.failure}")
    return ok

