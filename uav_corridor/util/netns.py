"""Two test hosts on one machine: Linux network namespaces joined by a veth pair.

The ground station and the vehicle are separate machines in the lab. `TwoHosts` builds that
setup with iproute2 (root needed): two namespaces, each with its own loopback and one end of
a veth pair (default 10.77.0.1/24 and 10.77.0.2/24), a multicast route on the link (DDS
discovery with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET multicasts) and nothing else: no route
to the machine's other interfaces. Names carry the process id and a random tag, so parallel
runs never collide, and `close()` (or leaving the `with` block) deletes both namespaces,
which takes the veth pair with them. No library wraps iproute2 here; it is run as a
subprocess.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO

IP = "ip"


class NetnsError(RuntimeError):
    """An `ip` command failed (not root, no netns support, name taken, ...)."""


def _ip(*args: str, timeout_s: float = 10.0) -> str:
    try:
        done = subprocess.run([IP, *args], capture_output=True, text=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise NetnsError(f"ip {' '.join(args)}: {exc}") from None
    if done.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {done.stderr.strip() or done.returncode}")
    return done.stdout


def unavailable_reason() -> str | None:
    """Why namespaces cannot be built here (None when they can): probes with a throw-away
    namespace, so a missing capability is found before a test relies on it."""
    if shutil.which(IP) is None:
        return "iproute2 ('ip') is not installed"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"uavc_probe_{os.getpid()}_{secrets.token_hex(3)}"
    try:
        _ip("netns", "add", probe)
    except NetnsError as exc:
        return f"'ip netns add' is not permitted: {exc}"
    try:
        _ip("netns", "exec", probe, IP, "link", "set", "lo", "up")
    except NetnsError as exc:
        return f"'ip netns exec' is not permitted: {exc}"
    finally:
        _ip("netns", "del", probe)
    return None


@dataclass(frozen=True)
class Host:
    """One namespace: its name, the veth end inside it and that end's address."""

    namespace: str
    interface: str
    address: str

    def command(self, argv: Sequence[str]) -> list[str]:
        """`argv` run inside this host's namespace."""
        return [IP, "netns", "exec", self.namespace, *argv]


class TwoHosts:
    """Namespaces `a` and `b` joined by a veth pair; use as a context manager."""

    def __init__(self, subnet_prefix: str = "10.77.0", prefix_len: int = 24) -> None:
        tag = f"{os.getpid() % 100000}{secrets.token_hex(2)}"
        self.a = Host(f"uavc_{tag}_gs", f"uvc{tag}a"[:15], f"{subnet_prefix}.1")
        self.b = Host(f"uavc_{tag}_veh", f"uvc{tag}b"[:15], f"{subnet_prefix}.2")
        self.prefix_len = prefix_len
        self._created: list[str] = []
        self._processes: list[subprocess.Popen] = []

    def __enter__(self) -> TwoHosts:
        try:
            self._build()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _build(self) -> None:
        for host in (self.a, self.b):
            _ip("netns", "add", host.namespace)
            self._created.append(host.namespace)
        _ip("link", "add", self.a.interface, "type", "veth", "peer", "name", self.b.interface)
        for host in (self.a, self.b):
            ns = host.namespace
            _ip("link", "set", host.interface, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{host.address}/{self.prefix_len}", "dev",
                host.interface)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", host.interface, "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", host.interface)

    def addresses(self, host: Host) -> str:
        """`ip addr` inside a namespace (for failure messages)."""
        return _ip("-n", host.namespace, "-brief", "addr")

    def popen(self, host: Host, argv: Sequence[str], log_path: Path,
              env: Mapping[str, str] | None = None, cwd: Path | None = None
              ) -> subprocess.Popen:
        """Start `argv` inside `host`, output to `log_path`; stopped by `close()`."""
        log: IO[bytes] = log_path.open("wb")
        proc = subprocess.Popen(host.command(argv), stdout=log, stderr=subprocess.STDOUT,
                                env={**os.environ, **(env or {})}, cwd=cwd)
        log.close()  # the child holds its own descriptor
        self._processes.append(proc)
        return proc

    def run(self, host: Host, argv: Sequence[str], timeout_s: float = 30.0
            ) -> subprocess.CompletedProcess:
        return subprocess.run(host.command(argv), capture_output=True, text=True,
                              timeout=timeout_s)

    def stop_processes(self, grace_s: float = 5.0) -> None:
        """SIGINT every started process (clean rclpy shutdown), SIGKILL after `grace_s`."""
        import signal

        for proc in self._processes:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self._processes:
            try:
                proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self._processes.clear()

    def close(self) -> None:
        """Stop the processes and delete both namespaces (the veth pair goes with them)."""
        self.stop_processes()
        if len(self._created) == 2:  # a veth end left in the root namespace by a failed build
            subprocess.run([IP, "link", "del", self.a.interface], capture_output=True,
                           timeout=10.0)
        for namespace in reversed(self._created):
            with contextlib.suppress(NetnsError):  # already gone: nothing to clean
                _ip("netns", "del", namespace)
        self._created.clear()
