"""Robots on two hosts: network namespaces this test makes, joined by a veth pair.

Host A runs the player, the bridge and agents 1-2; host B runs agents 3-4. Each keeps DDS
discovery on its own loopback and reaches the other only through ROS_STATIC_PEERS, so nothing
leaves the two namespaces. The lockstep run must give the same bits as on one host.
"""
import dataclasses
import os
import shutil
import subprocess
import sys
import uuid

import pytest

from experiments import ROOT, experiment
from processes import Process
from rospo_bringup.launcher import NodeSpec, executable_path
from rospo_estimator.cli.report import read_estimates
from test_graph_system import files, offline_estimates


def _ip(*args):
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def two_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 to make network namespaces")
    tag = uuid.uuid4().hex[:6]
    a, b = f"rospo_a_{tag}", f"rospo_b_{tag}"
    subnet = 16 + int(tag[:2], 16) % 200
    addr = {a: f"10.231.{subnet}.1", b: f"10.231.{subnet}.2"}
    try:
        _ip("netns", "add", a)
        _ip("netns", "add", b)
        _ip("link", "add", f"va{tag}", "netns", a, "type", "veth", "peer", "name", f"vb{tag}", "netns", b)
        for ns, dev in ((a, f"va{tag}"), (b, f"vb{tag}")):
            _ip("-n", ns, "addr", "add", f"{addr[ns]}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield a, b, addr
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def unicast_profile(path, own: str, peer: str, domain: int) -> str:
    """A Fast DDS profile with unicast discovery to both hosts' well-known ports and no multicast."""
    ports = [7400 + 250 * domain + 10 + 2 * pid for pid in range(12)]
    peers = "".join(f"<locator><udpv4><address>{a}</address><port>{p}</port></udpv4></locator>"
                    for a in (own, peer) for p in ports)
    path.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rospo_unicast" is_default_profile="true"><rtps><builtin>
    <metatrafficUnicastLocatorList><locator><udpv4><address>{own}</address></udpv4></locator></metatrafficUnicastLocatorList>
    <initialPeersList>{peers}</initialPeersList>
  </builtin>
  <defaultUnicastLocatorList><locator><udpv4><address>{own}</address></udpv4></locator></defaultUnicastLocatorList>
  </rtps></participant>
</profiles>
""")
    return str(path)


def test_lockstep_across_two_hosts_equals_one_host(two_hosts, tmp_path, ros_domain):
    host_a, host_b, addr = two_hosts
    exp = experiment("rospo_ideal", 8.0)
    bag, platform, graph = files(exp)
    profiles = {ns: unicast_profile(tmp_path / f"{ns}.xml", addr[ns], addr[other], ros_domain)
                for ns, other in ((host_a, host_b), (host_b, host_a))}

    def env(ns):
        # SYSTEM_DEFAULT: the rmw leaves discovery to the profile, which never multicasts
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT", "FASTRTPS_DEFAULT_PROFILES_FILE": profiles[ns]}

    remote = []
    for agent, neighbors in ((3, "[2,4]"), (4, "[3]")):
        spec = NodeSpec(f"agent_{agent}", "rospo_estimator", "agent", {
            "agent_id": agent, "neighbors": neighbors, "num_agents": 4, "mode": "lockstep", "sample_time": 0.01})
        remote.append(Process(["ip", "netns", "exec", host_b, str(executable_path(spec)), *spec.ros_args()],
                              f"host-b-agent{agent}", env(host_b)))
    try:
        play = subprocess.run(
            ["ip", "netns", "exec", host_a, sys.executable, "-m", "rospo_estimator.cli", "play", str(bag),
             "--platform", str(platform), "--graph", str(graph), "--out", str(tmp_path / "run"), "--lockstep",
             "--no-plots", "--external-agents", "3,4", "--startup-timeout", "40"],
            capture_output=True, text=True, timeout=300, cwd=ROOT, env={**os.environ, **env(host_a)})
        assert play.returncode == 0, play.stderr[-3000:] + "".join(p.output()[-1500:] for p in remote)
    finally:
        for p in remote:
            p.stop()
    played = read_estimates(tmp_path / "run" / "estimates")
    reference = offline_estimates(exp)
    for agent, rows in reference.items():
        assert len(played[agent]) == len(rows) == 801
        for ours, theirs in zip(played[agent], rows):
            assert repr(dataclasses.astuple(ours)) == repr(dataclasses.astuple(theirs))
    assert any("agent 3: 801 samples handled" in p.output() for p in remote)
