"""Private network namespaces joined by veth pairs through a bridge: a stand-in for several hosts.

    star = make_star("pi2mh12345", leaves=("a", "b"))   # namespaces pi2mh12345_hub, _a, _b
    try:
        subprocess.Popen(star.exec("a", ["python3", ...]), env=env)
    finally:
        star.delete()                                       # kills what runs inside, then removes them

Topology: a Linux bridge ``br0`` in the hub namespace holds the hub ends of one veth pair per leaf
(``veth_<leaf>``); the other end is ``eth0`` in the leaf's namespace.  One private /24 (hub .1,
leaves .2, .3, ...), ``lo`` up everywhere, a multicast route (224.0.0.0/4) on the namespace's one
real interface so that DDS multicast discovery works, and no default route.  No interface is ever
created in (or moved to) the root namespace, so nothing sent inside can leave: ``check_sealed``
verifies that from the kernel's view (every veth's peer is one of ours, nothing routes elsewhere,
no interface of the root namespace is linked into ours).

Needs root (CAP_NET_ADMIN and CAP_SYS_ADMIN for ``ip netns exec``'s mounts) and iproute2;
``make_star`` raises ``NetnsUnavailable`` saying which step failed when the machine cannot.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field

__all__ = ["NetnsUnavailable", "Star", "make_star"]

HUB = "hub"


class NetnsUnavailable(RuntimeError):
    """This machine (or this user) cannot make the namespaces; the message names the failing step."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if check and p.returncode != 0:
        raise subprocess.CalledProcessError(p.returncode, ["ip", *args], p.stdout, p.stderr)
    return p


def _ip_json(*args: str) -> list[dict]:
    out = _ip("-j", *args).stdout.strip()
    return json.loads(out) if out else []


@dataclass
class Star:
    prefix: str
    leaves: tuple[str, ...]
    subnet: str  # "10.213.x" (a /24)
    names: dict[str, str] = field(default_factory=dict)  # role (hub, a, b, ...) -> namespace name
    addresses: dict[str, str] = field(default_factory=dict)  # role -> IPv4 address

    # -- use ---------------------------------------------------------------------------------------
    def exec(self, role: str, cmd: list[str]) -> list[str]:
        """``cmd`` run inside ``role``'s namespace (``ip netns exec`` execs it: same pid)."""
        return ["ip", "netns", "exec", self.names[role], *cmd]

    def interface(self, role: str) -> str:
        """The namespace's one interface towards the others."""
        return "br0" if role == HUB else "eth0"

    def links(self, role: str) -> list[dict]:
        """``ip -d -s -j link`` of the namespace (interfaces, kinds, peers, byte counters)."""
        return _ip_json("-n", self.names[role], "-d", "-s", "link", "show")

    def counters(self, role: str, ifname: str | None = None) -> dict[str, int]:
        """rx/tx bytes and packets of an interface of the namespace (default: its interface towards the others)."""
        ifname = ifname or self.interface(role)
        link = next(x for x in self.links(role) if x["ifname"] == ifname)
        s = link["stats64"]
        return {
            "rx_bytes": s["rx"]["bytes"],
            "tx_bytes": s["tx"]["bytes"],
            "rx_packets": s["rx"]["packets"],
            "tx_packets": s["tx"]["packets"],
        }

    def udp_errors(self, role: str) -> dict[str, int]:
        """The namespace's UDP counters (/proc/net/snmp as seen from inside: InErrors, RcvbufErrors, ...)."""
        lines = [
            ln.split()
            for ln in subprocess.run(
                self.exec(role, ["cat", "/proc/net/snmp"]), capture_output=True, text=True, timeout=10
            ).stdout.splitlines()
            if ln.startswith("Udp:")
        ]
        return {k: int(v) for k, v in zip(lines[0][1:], lines[1][1:])} if len(lines) >= 2 else {}

    def owns(self, role: str, pid: int) -> bool:
        """The process ``pid`` runs in ``role``'s namespace."""
        try:
            return os.stat(f"/proc/{pid}/ns/net").st_ino == os.stat(f"/run/netns/{self.names[role]}").st_ino
        except OSError:
            return False

    def pids(self) -> dict[str, list[int]]:
        """Every process in each namespace (``ip netns pids``)."""
        out = {}
        for role, ns in self.names.items():
            p = _ip("netns", "pids", ns, check=False)
            out[role] = [int(x) for x in p.stdout.split()] if p.returncode == 0 else []
        return out

    # -- the seal ----------------------------------------------------------------------------------
    def check_sealed(self) -> list[str]:
        """What would let traffic leave the namespaces (empty: nothing).  Checks that each namespace
        has exactly its expected interfaces, that every veth's peer is the expected end in one of our
        namespaces, that no route (IPv4 or IPv6, any table) has a gateway or is a default route, and
        that no interface of ours appears in the root namespace."""
        problems: list[str] = []
        ifindex: dict[tuple[str, str], int] = {}
        links: dict[str, list[dict]] = {role: self.links(role) for role in self.names}
        for role, ls in links.items():
            for x in ls:
                ifindex[(role, x["ifname"])] = x["ifindex"]
        for role, ls in links.items():
            ns = self.names[role]
            want = {"lo", "br0", *(f"veth_{leaf}" for leaf in self.leaves)} if role == HUB else {"lo", "eth0"}
            got = {x["ifname"] for x in ls}
            if got != want:
                problems.append(f"{ns}: interfaces {sorted(got)}, expected {sorted(want)}")
            nsids = {e["nsid"]: e.get("name") for e in _ip_json("-n", ns, "netns", "list-id")}
            for x in ls:
                kind = x.get("linkinfo", {}).get("info_kind")
                if x["ifname"] == "lo" or kind == "bridge":
                    continue
                if kind != "veth":
                    problems.append(f"{ns}: {x['ifname']} is a {kind!r}, not a veth")
                    continue
                peer_ns = nsids.get(x.get("link_netnsid"))
                if role == HUB:
                    leaf = x["ifname"][len("veth_") :]
                    expect = (self.names.get(leaf), ifindex.get((leaf, "eth0")))
                    if x.get("master") != "br0":
                        problems.append(f"{ns}: {x['ifname']} is not a port of br0")
                else:
                    expect = (self.names[HUB], ifindex.get((HUB, f"veth_{role}")))
                if (peer_ns, x.get("link_index")) != expect:
                    problems.append(
                        f"{ns}: {x['ifname']}'s peer is ifindex {x.get('link_index')} in "
                        f"{peer_ns or 'a namespace not ours (root?)'}, expected {expect}"
                    )
            for family in ("-4", "-6"):
                for r in _ip_json("-n", ns, family, "route", "show", "table", "all"):
                    if r.get("dst") == "default" or r.get("gateway") or r.get("via"):
                        problems.append(f"{ns}: route {r}")
        # and from the root namespace's side: no interface of it is a peer of anything in ours
        root_nsids = {e["nsid"]: e.get("name") for e in _ip_json("netns", "list-id")}
        ours = set(self.names.values())
        for x in _ip_json("-d", "link", "show"):
            if "link_netnsid" in x and root_nsids.get(x["link_netnsid"]) in ours:
                problems.append(f"root namespace: {x['ifname']} is linked into {root_nsids[x['link_netnsid']]}")
        return problems

    # -- teardown ----------------------------------------------------------------------------------
    def kill_all(self, grace: float = 3.0) -> list[int]:
        """SIGINT, then after ``grace`` s SIGKILL, to every process still inside our namespaces
        (nobody else's can be there: the namespaces are this run's own).  Returns the pids found."""
        found = sorted({pid for pids in self.pids().values() for pid in pids})
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGKILL, 2.0)):
            alive = [pid for pids in self.pids().values() for pid in pids]
            for pid in alive:
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            while alive and time.monotonic() < deadline:
                time.sleep(0.05)
                alive = [pid for pids in self.pids().values() for pid in pids]
            if not alive:
                break
        return found

    def delete(self) -> list[str]:
        """Kill what runs inside, then delete every namespace (the veths and the bridge go with
        them).  Safe to call twice.  Returns the namespaces that could not be deleted."""
        self.kill_all()
        left = []
        for ns in list(self.names.values())[::-1]:
            if os.path.exists(f"/run/netns/{ns}"):
                p = _ip("netns", "del", ns, check=False)
                if p.returncode != 0:
                    left.append(f"{ns}: {p.stderr.strip()}")
        return left


def make_star(prefix: str, leaves: tuple[str, ...] = ("a", "b"), subnet: str | None = None) -> Star:
    """Create the hub and one namespace per leaf (``<prefix>_<role>``), wired as described above.
    On failure everything made so far is removed and ``NetnsUnavailable`` says which step failed."""
    if shutil.which("ip") is None:
        raise NetnsUnavailable("cannot create network namespaces: no 'ip' command (iproute2) on PATH")
    if subnet is None:
        subnet = f"10.213.{os.getpid() % 250 + 1}"  # private to the namespaces: cannot clash with the host's
    star = Star(prefix=prefix, leaves=tuple(leaves), subnet=subnet)
    roles = (HUB, *leaves)
    steps: list[tuple[str, ...]] = []
    for role in roles:
        star.names[role] = f"{prefix}_{role}"
    for i, role in enumerate(roles):
        star.addresses[role] = f"{subnet}.{i + 1}"
    hub = star.names[HUB]
    for role in roles:
        steps.append(("netns", "add", star.names[role]))
    steps.append(("-n", hub, "link", "add", "br0", "type", "bridge"))
    for leaf in leaves:
        # both ends are created inside our namespaces: none ever exists in the root namespace
        steps.append(
            (
                "-n",
                hub,
                "link",
                "add",
                f"veth_{leaf}",
                "type",
                "veth",
                "peer",
                "name",
                "eth0",
                "netns",
                star.names[leaf],
            )
        )
        steps.append(("-n", hub, "link", "set", f"veth_{leaf}", "master", "br0"))
        steps.append(("-n", hub, "link", "set", f"veth_{leaf}", "up"))
    for role in roles:
        ns, dev = star.names[role], star.interface(role)
        steps += [
            ("-n", ns, "link", "set", "lo", "up"),
            ("-n", ns, "addr", "add", f"{star.addresses[role]}/24", "dev", dev),
            ("-n", ns, "link", "set", dev, "up"),
            ("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev),
        ]
    try:
        for step in steps:
            try:
                _ip(*step)
            except subprocess.CalledProcessError as exc:
                raise NetnsUnavailable(
                    f"cannot create network namespaces: ip {' '.join(step)}: "
                    f"{(exc.stderr or '').strip() or f'exit {exc.returncode}'}"
                ) from None
        for role in roles:  # ip netns exec needs to mount (a fresh /sys) as well
            p = subprocess.run(star.exec(role, ["true"]), capture_output=True, text=True, timeout=20)
            if p.returncode != 0:
                raise NetnsUnavailable(
                    f"cannot run in a network namespace: ip netns exec {star.names[role]} true: "
                    f"{p.stderr.strip() or f'exit {p.returncode}'}"
                )
    except BaseException:
        star.delete()
        raise
    return star
