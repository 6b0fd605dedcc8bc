"""A DDS domain of this run's own, so that graphs flown side by side never hear each other.

`--free-ports` separates the UDP links of two flights on one machine, not their DDS graphs:
two graphs on one ROS_DOMAIN_ID exchange every topic (a recorder then writes both flights
into one bag, a radio bridge forwards the other controller's commands). `claim_domain_id`
takes an id from a pool by an exclusive `flock` on a file per id, held until the claim is
released or the process ends, so every claimant on the machine (test runs, demos, fault
flights) gets a distinct one. The node processes a run starts inherit it through the
environment (`isolate_ros_domain`). The ROS client libraries have no such pool: written by
hand on fcntl.
"""

from __future__ import annotations

import fcntl
import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import IO

#: the pool of ids claimed by flock (DDS allows 0..232 on Linux; 0 stays the user's default)
POOL = range(1, 101)
LOCK_DIR = Path("/tmp")


class NoFreeDomainError(RuntimeError):
    """Every id of the pool is held by another process."""


@dataclass
class DomainClaim:
    domain_id: int
    _handle: IO[str]

    def release(self) -> None:
        self._handle.close()  # closing drops the flock


def _lock_path(domain_id: int) -> Path:
    return LOCK_DIR / f"uav_corridor_ros_domain_{domain_id}.lock"


def claim_domain_id(pool: range = POOL, seed: int | None = None) -> DomainClaim:
    """An id of `pool` that no other process holds, held by this one (tried in an order
    shuffled by `seed`, default the pid, so that claimants rarely try the same ids)."""
    candidates = list(pool)
    random.Random(os.getpid() if seed is None else seed).shuffle(candidates)
    for domain_id in candidates:
        handle = _lock_path(domain_id).open("w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return DomainClaim(domain_id, handle)
    raise NoFreeDomainError(f"no free ROS_DOMAIN_ID in {pool.start}..{pool.stop - 1}")


def isolate_ros_domain(environ: dict[str, str] | None = None) -> DomainClaim:
    """Claim an id and set it in `environ` (default os.environ, which the node processes
    inherit), with discovery limited to this host."""
    env = os.environ if environ is None else environ
    claim = claim_domain_id()
    env["ROS_DOMAIN_ID"] = str(claim.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    return claim
