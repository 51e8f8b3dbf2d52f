"""Hosts on one machine: a Linux network namespace each, wired to a switch namespace.

Every host gets one address on a private test subnet that exists only inside these
namespaces (the machine's own namespace has none of it), a veth pair to a bridge in the
switch namespace, and its loopback. Cutting a host's link sets its switch-side veth down:
its packets are dropped, not refused, as behind a broken cable, so a peer that vanishes
answers nothing and only timeouts notice. Needs root (CAP_NET_ADMIN); `available()`
says why not where the namespaces cannot be made.
"""

from __future__ import annotations

import os
import secrets
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Host", "Network", "available"]

# 10.213.0.0/16 is used only inside the test's own namespaces; one /24 per network.
_PREFIX = "10.213"


def _ip(*args: str, namespace: str | None = None) -> None:
    command = ["ip", *(["-n", namespace] if namespace else []), *args]
    subprocess.run(command, check=True, capture_output=True, timeout=30)


def available() -> str | None:
    """None when this process can make network namespaces; else the reason it cannot."""
    if os.geteuid() != 0:
        return "network namespaces need root (CAP_NET_ADMIN); this test runs as a user"
    probe = f"gl-probe-{secrets.token_hex(3)}"
    try:
        _ip("netns", "add", probe)
    except (OSError, subprocess.SubprocessError) as exc:
        detail = getattr(exc, "stderr", b"") or b""
        return f"`ip netns add` failed here: {detail.decode(errors='replace').strip() or exc}"
    _ip("netns", "del", probe)
    return None


@dataclass
class Host:
    """One namespace with one address; `port` is the switch-side end of its link."""

    name: str
    namespace: str
    address: str
    port: str
    procs: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def command(self, argv: Sequence[str], user: str | None = None) -> list[str]:
        """`argv` run inside this host (as `user` when given)."""
        inner = ["runuser", "-u", user, "--", *argv] if user else list(argv)
        return ["ip", "netns", "exec", self.namespace, *inner]

    def popen(
        self,
        argv: Sequence[str],
        *,
        env: Mapping[str, str],
        log: Path,
        cwd: Path | None = None,
        user: str | None = None,
    ) -> subprocess.Popen[bytes]:
        """A process on this host logging to `log`, in a process group of its own."""
        with open(log, "ab") as out:
            proc = subprocess.Popen(
                self.command(argv, user),
                env=dict(env),
                cwd=cwd,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self.procs.append(proc)
        return proc

    def run(
        self,
        argv: Sequence[str],
        *,
        env: Mapping[str, str],
        cwd: Path | None = None,
        timeout: float = 120,
        user: str | None = None,
    ) -> str:
        """Run `argv` on this host to its end; its standard output (fails on exit != 0)."""
        done = subprocess.run(
            self.command(argv, user),
            env=dict(env),
            cwd=cwd,
            capture_output=True,
            timeout=timeout,
        )
        if done.returncode != 0:
            raise AssertionError(
                f"{argv[:3]} on {self.name} exited {done.returncode}: "
                f"{done.stderr.decode(errors='replace')[-2000:]}"
            )
        return done.stdout.decode()


class Network:
    """Hosts on a switch; `cut(name)` and `mend(name)` take a host's link down and up."""

    def __init__(self, names: Sequence[str]) -> None:
        tag = secrets.token_hex(2)
        self.tag = tag
        self.subnet = f"{_PREFIX}.{int(tag, 16) % 250 + 1}"
        self.switch = f"gl-{tag}-sw"
        self.hosts: dict[str, Host] = {}
        _ip("netns", "add", self.switch)
        try:
            _ip("link", "add", "br0", "type", "bridge", namespace=self.switch)
            _ip("link", "set", "br0", "up", namespace=self.switch)
            for index, name in enumerate(names, start=2):
                self._add(name, index)
        except BaseException:
            self.close()
            raise

    def _add(self, name: str, index: int) -> None:
        namespace = f"gl-{self.tag}-{name}"
        inside, port = f"gl{self.tag}h{index}", f"gl{self.tag}p{index}"
        _ip("netns", "add", namespace)
        _ip("link", "set", "lo", "up", namespace=namespace)
        _ip("link", "add", inside, "type", "veth", "peer", "name", port, namespace=self.switch)
        _ip("link", "set", inside, "netns", namespace, namespace=self.switch)
        _ip("link", "set", port, "master", "br0", namespace=self.switch)
        _ip("link", "set", port, "up", namespace=self.switch)
        address = f"{self.subnet}.{index}"
        _ip("addr", "add", f"{address}/24", "dev", inside, namespace=namespace)
        _ip("link", "set", inside, "up", namespace=namespace)
        self.hosts[name] = Host(name, namespace, address, port)

    def __getitem__(self, name: str) -> Host:
        return self.hosts[name]

    def cut(self, name: str) -> None:
        """Take `name`'s link down: everything it sends or is sent is dropped."""
        _ip("link", "set", self.hosts[name].port, "down", namespace=self.switch)

    def mend(self, name: str) -> None:
        _ip("link", "set", self.hosts[name].port, "up", namespace=self.switch)

    def close(self) -> None:
        """Stop every process started on the hosts, then delete every namespace."""
        for host in self.hosts.values():
            for proc in host.procs:
                _stop(proc)
        for host in self.hosts.values():
            subprocess.run(["ip", "netns", "del", host.namespace], capture_output=True)
        subprocess.run(["ip", "netns", "del", self.switch], capture_output=True)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, 15)
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        proc.wait(timeout=10)
    except ProcessLookupError:
        pass
