"""A firmware of another protocol version (built from a copy of firmware/ with another
WS_PROTOCOL_VERSION and firmware version 9.7, run on the emulated chip) meets this host: the bridge
refuses it with one line naming both versions and what to do; the CLI exits 2; the link (the node's
logic) and servo_bridge_node log it once, keep running and send nothing, so the robot does not move."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import spin_for
from conftest_firmware import FIRMWARE, EmulatedChip, build_firmware
from watschel_core import protocol as P
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge.bridge import Bridge, VersionError
from watschel_servo_bridge.link import Link, settings

VERSIONS = {"newer": P.PROTOCOL_VERSION + 1, "older": P.PROTOCOL_VERSION - 1}


_built: dict = {}


def build_other(name: str, tmp_path_factory):
    """(protocol, ELF) of the firmware built for another protocol version, nothing else changed."""
    if name in _built:
        return _built[name]
    build_firmware()
    version = VERSIONS[name]
    fw = tmp_path_factory.mktemp(f"fw-{name}") / "firmware"
    shutil.copytree(FIRMWARE, fw, ignore=shutil.ignore_patterns("build", "fuzz"))
    h = fw / "core" / "ws_protocol.h"
    text, n = re.subn(r"(#define WS_PROTOCOL_VERSION )\d+", rf"\g<1>{version}", h.read_text())
    text, m = re.subn(r"(#define WS_FW_VERSION_MAJOR )\d+", r"\g<1>9", text)
    text, k = re.subn(r"(#define WS_FW_VERSION_MINOR )\d+", r"\g<1>7", text)
    assert (n, m, k) == (1, 1, 1)
    h.write_text(text)
    r = subprocess.run(["make", "-s", "-C", str(fw), "build/watschel.elf"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    _built[name] = version, fw / "build" / "watschel.elf"
    return _built[name]


@pytest.fixture(params=sorted(VERSIONS))
def other_elf(request, tmp_path_factory):
    return build_other(request.param, tmp_path_factory)


def expected(version: int, port: str) -> str:
    head = f"firmware 9.7 on {port} speaks protocol {version}, this host (watschel_servo_bridge) speaks " \
           f"protocol {P.PROTOCOL_VERSION}: "
    if version > P.PROTOCOL_VERSION:
        return head + ("update the host package (git pull && make install) or flash this checkout's firmware "
                       f"(make -C firmware flash PORT={port})")
    return head + (f"flash this checkout's firmware (make -C firmware flash PORT={port}) or update the host "
                   f"package to one that speaks protocol {version}")


def assert_nothing_moved(chip, servos):
    _, widths = chip.frames()
    home = servos.to_pulse(np.zeros(4))       # every frame at the home pose: nothing was played
    assert len(widths) > 10 and np.abs(widths - home).max() <= 0.5


def test_bridge_and_cli_name_both_versions(tmp_path, other_elf, servos):
    version, elf = other_elf
    with EmulatedChip(tmp_path, elf=elf) as chip:
        b = Bridge(chip.port, calibration=servos, reset_wait=0)
        with pytest.raises(VersionError) as e:
            b.open()
        assert str(e.value) == expected(version, chip.port)
        assert (e.value.chip_protocol, e.value.chip_firmware) == (version, (9, 7)) and b.ser is None
        r = subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", "info", "--port", chip.port,
                            "--reset-wait", "0"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.strip() == f"watschel-bridge: {expected(version, chip.port)}"
        assert_nothing_moved(chip, servos)


def test_link_logs_it_once_and_sends_nothing(tmp_path, other_elf, servos, geometry):
    version, elf = other_elf
    logged = []
    t = [0.0]
    with EmulatedChip(tmp_path, elf=elf) as chip:
        link = Link(settings({"port": chip.port, "reset_wait": 0, "reconnect_min": 0.5, "reconnect_max": 1.0}),
                    servos, clock=lambda: t[0], log=lambda level, text: logged.append((level, text)))
        seq = KeyframeSequence([0.2, 0.4], np.tile(np.array(geometry.upper) * 0.5, (2, 1)))
        assert link.submit(seq)
        for _ in range(4):                    # four tries, one second apart
            link.tick()
            t[0] += 1.0
        assert link.attempts == 4 and link.bridge is None and link.level == "error"
        assert link.state == "disconnected" and link.message.startswith(expected(version, chip.port))
        assert logged == [("error", expected(version, chip.port) + "; nothing is sent to it")]
        assert link.pending is not None and link.uploaded == 0
        assert_nothing_moved(chip, servos)


def test_node_logs_it_and_keeps_running(tmp_path, tmp_path_factory, servos, geometry, start_node, ros_node):
    version, elf = build_other("newer", tmp_path_factory)   # the same handling for both: once is enough
    from trajectory_msgs.msg import JointTrajectory
    node, _, ex = ros_node
    port = tmp_path / "ttyWATSCHEL"
    with EmulatedChip(tmp_path, elf=elf, link=port) as chip:
        pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
        proc = start_node("watschel_servo_bridge.servo_bridge_node",
                          {"port": str(port), "reset_wait": 0, "reconnect_min": 0.2, "reconnect_max": 0.5})
        assert proc.wait_for_output(f"speaks protocol {version}", 30), proc.output()
        seq = KeyframeSequence([0.2, 0.4], np.tile(np.array(geometry.upper) * 0.5, (2, 1)))
        assert spin_for(ex, lambda: pub.get_subscription_count() >= 1, 20), proc.output()
        pub.publish(seq.to_msg())
        spin_for(ex, lambda: False, 2.0)      # several reconnects at reconnect_max
        assert proc.proc.poll() is None, proc.output()
        out = proc.output()
        assert out.count(expected(version, str(port))) == 1, out
        assert_nothing_moved(chip, servos)
        assert proc.stop() == 0

