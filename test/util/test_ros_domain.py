"""util.ros_domain: distinct ids for concurrent claimants, released on close."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from uav_corridor.util import ros_domain
from uav_corridor.util.ros_domain import NoFreeDomainError, claim_domain_id, isolate_ros_domain


@pytest.fixture
def lock_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(ros_domain, "LOCK_DIR", tmp_path)
    return tmp_path


def test_claims_in_one_pool_are_distinct_until_it_is_exhausted(lock_dir: Path) -> None:
    claims = [claim_domain_id(range(10, 14), seed=1) for _ in range(4)]
    assert sorted(c.domain_id for c in claims) == [10, 11, 12, 13]
    with pytest.raises(NoFreeDomainError, match=r"no free ROS_DOMAIN_ID in 10\.\.13"):
        claim_domain_id(range(10, 14))
    claims[2].release()
    assert claim_domain_id(range(10, 14)).domain_id == claims[2].domain_id


def test_another_process_holding_an_id_keeps_it_from_us(lock_dir: Path) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, fcntl; h = open(sys.argv[1], 'w'); "
         "fcntl.flock(h, fcntl.LOCK_EX); print('held', flush=True); sys.stdin.read()",
         str(lock_dir / "uav_corridor_ros_domain_20.lock")],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        assert claim_domain_id(range(20, 22)).domain_id == 21
    finally:
        holder.communicate("")


def test_isolation_sets_the_environment_the_nodes_inherit(lock_dir: Path) -> None:
    env = {"ROS_LOCALHOST_ONLY": "1", "ROS_DOMAIN_ID": "0"}
    claim = isolate_ros_domain(env)
    assert env == {"ROS_DOMAIN_ID": str(claim.domain_id),
                   "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert claim.domain_id in ros_domain.POOL and claim.domain_id != 0
