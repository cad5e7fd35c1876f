"""Test hosts on this machine: network namespaces on one bridge, private addresses, nothing routed elsewhere.

``TestHosts(tag, names)`` makes a namespace ``<tag>-dock`` holding the bridge ``br0`` (address
``SUBNET.254``) and one namespace per host whose ``eth0`` (a veth) is a port of the bridge, with the
address ``SUBNET.<i>`` (1, 2, ... in the order given) and its loopback up (DDS opens sockets on it even
when it talks over eth0). No namespace has a default route: a packet to any other address has nowhere to
go. ``cut(host)`` and ``restore(host)`` take the host's bridge port down and up (a cable pulled at the
switch). ``remove()`` kills every process still in the namespaces and deletes them, and with them the
veths and the bridge; the tests call it at teardown, whatever happened (``three_hosts`` of
``tests/test_graph_hosts.py``).

``dds_env(hosts)``: what a ROS 2 process on a host needs to find the others over the bridge alone:
discovery on the subnet (multicast on the bridge), every host as a static peer (unicast discovery, for
links that drop multicast), and Fast DDS's UDPv4 transport only, so that no message takes shared memory
(which would cross namespaces on one machine but not hosts).

``call_in(ns, fn, *args)``: ``fn(*args)`` in a fresh Python process inside the namespace ``ns``, its result
(or its failure's traceback, as an AssertionError) back in the caller. A fresh process, because a process
that has made a DDS participant in one namespace discovers nothing with one it makes later in another
(Fast DDS keeps process-wide state from its first participant): a test process that has run other ROS
tests cannot listen in the dock itself.
"""

from __future__ import annotations

from collections.abc import Sequence
import ctypes
import multiprocessing
import os
from pathlib import Path
import shutil
import signal
import subprocess
import time
import traceback

SUBNET = "10.78.0"
DOCK_ADDRESS = 254
CLONE_NEWNET = 0x40000000


def ip(*args: str) -> str:
    return subprocess.run(["ip", *args], check=True, capture_output=True, text=True).stdout


def available() -> str:
    """Why namespaced hosts cannot be made here ("" when they can)."""
    if os.geteuid() != 0:
        return "needs root for network namespaces"
    if shutil.which("ip") is None:
        return "needs iproute2 (ip)"
    return ""


def namespace_pids(ns: str) -> list[int]:
    listed = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout
    return [int(p) for p in listed.split()]


def kill_all_in(ns: str, timeout_s: float = 20.0) -> None:
    """SIGKILL every process in ``ns`` and wait until none is left."""
    deadline = time.monotonic() + timeout_s
    while pids := namespace_pids(ns):
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if time.monotonic() > deadline:
            raise TimeoutError(f"processes {pids} of {ns} did not end")
        time.sleep(0.05)


class TestHosts:
    """The dock (the bridge) and one namespace per host, named ``<tag>-<host>``."""

    __test__ = False  # not a test class

    def __init__(self, tag: str, names: Sequence[str]):
        self.tag = tag
        self.names = list(names)
        self.dock = f"{tag}-dock"
        self.made: list[str] = []
        try:
            self._add(self.dock)
            ip("-n", self.dock, "link", "add", "br0", "type", "bridge")
            ip("-n", self.dock, "addr", "add", f"{SUBNET}.{DOCK_ADDRESS}/24", "dev", "br0")
            ip("-n", self.dock, "link", "set", "br0", "up")
            for host in self.names:
                ns = self.ns(host)
                self._add(ns)
                ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", host, "netns", self.dock)
                ip("-n", self.dock, "link", "set", host, "master", "br0", "up")
                ip("-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0")
                ip("-n", ns, "link", "set", "eth0", "up")
        except BaseException:
            self.remove()
            raise

    def _add(self, ns: str) -> None:
        ip("netns", "add", ns)
        self.made.append(ns)
        ip("-n", ns, "link", "set", "lo", "up")

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def address(self, host: str) -> str:
        return f"{SUBNET}.{self.names.index(host) + 1}"

    def addresses(self) -> list[str]:
        return [self.address(h) for h in self.names] + [f"{SUBNET}.{DOCK_ADDRESS}"]

    def command(self, host: str) -> list[str]:
        """The prefix that runs a command on ``host`` (it execs the command: signals reach it)."""
        return ["ip", "netns", "exec", self.ns(host)]

    def link_bytes(self, host: str) -> int:
        """Bytes the host's eth0 has sent and received."""
        stats = Path("/sys/class/net/eth0/statistics")
        out = subprocess.run([*self.command(host), "cat", str(stats / "rx_bytes"), str(stats / "tx_bytes")],
                             check=True, capture_output=True, text=True).stdout
        return sum(int(n) for n in out.split())

    def cut(self, host: str) -> None:
        ip("-n", self.dock, "link", "set", host, "down")

    def restore(self, host: str) -> None:
        ip("-n", self.dock, "link", "set", host, "up")

    def remove(self) -> None:
        for ns in reversed(self.made):
            kill_all_in(ns)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self.made.clear()


def dds_env(hosts: TestHosts) -> dict[str, str]:
    """The DDS settings of a ROS 2 process on one of ``hosts`` (or in the dock)."""
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": ";".join(hosts.addresses()),
            "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


class InNamespace:
    """This thread in a network namespace (sockets and threads it makes meanwhile stay in it), and back on
    ``leave()``."""

    def __init__(self, ns: str):
        self._libc = ctypes.CDLL(None, use_errno=True)
        self._home = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
        target = os.open(f"/run/netns/{ns}", os.O_RDONLY)
        try:
            self._setns(target)
        except BaseException:
            os.close(self._home)
            raise
        finally:
            os.close(target)

    def _setns(self, fd: int) -> None:
        if self._libc.setns(fd, CLONE_NEWNET) != 0:
            errno = ctypes.get_errno()
            raise OSError(errno, os.strerror(errno))

    def leave(self) -> None:
        self._setns(self._home)
        os.close(self._home)



def call_in(ns: str, fn, *args, timeout_s: float):
    """``fn(*args)`` in a fresh process in ``ns`` (``fn`` importable, its arguments and result picklable)."""
    context = multiprocessing.get_context("spawn")
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_call_entered, args=(send, ns, fn, args))
    process.start()
    send.close()
    answered = False
    try:
        if not receive.poll(timeout_s):
            raise TimeoutError(f"{fn.__name__} in {ns}: no answer within {timeout_s} s")
        ok, value = receive.recv()
        answered = True
    except EOFError:
        raise RuntimeError(f"{fn.__name__} in {ns} ended without an answer (exit code {process.exitcode})") from None
    finally:  # an answered process ends by itself (its own teardown done); any other is killed
        process.join(30.0 if answered else 0.0)
        if process.is_alive():
            process.kill()
            process.join()
    if not ok:
        raise AssertionError(f"{fn.__name__} in {ns}:\n{value}")
    return value


def _call_entered(send, ns: str, fn, args) -> None:
    try:
        InNamespace(ns)  # the process's only thread so far: all of it stays in ns
        send.send((True, fn(*args)))
    except BaseException:  # a test's failure (pytest's outcomes are BaseExceptions) goes back as its traceback
        send.send((False, traceback.format_exc()))
