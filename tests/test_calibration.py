"""Servo calibration on the emulated chip (issue 13): calibration mode on the pins, its timeout, PLAY
refused, the EEPROM record across a reset and in playback, a corrupt record, and the wizard (its
state machine on a real chip, and `watschel-bridge calibrate` driven by keys through a pty).

The chip is the real firmware on simavr (conftest_firmware.EmulatedChip); simavr keeps the EEPROM
across avr_reset (the harness's SIGUSR1), and --eeprom keeps it across processes.
"""
from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest_firmware import ROOT, EmulatedChip, reference_pulses, wait_until_holding
from watschel_core import protocol as P
from watschel_core.config import load_servos
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge import calibration as C
from watschel_servo_bridge.bridge import Bridge, BridgeError, NakError

TIMEOUT_FRAMES = P.CAL_TIMEOUT_MS // 20


def widths_from(chip, first: int, count: int, wait: float = 20.0) -> np.ndarray:
    """(count, 4) pulse widths (µs) of servo frames first..first+count-1, once the edge log has them."""
    end = time.monotonic() + wait
    while True:
        _, w = chip.frames()
        if len(w) >= first + count:
            return w[first:first + count]
        if time.monotonic() > end:
            raise AssertionError(f"edge log has {len(w)} frames, waited for {first + count}")
        time.sleep(0.05)


def other_calibration(servos, geometry):
    """Other points (up to 70 µs off the compiled default's), the limits those of the joint ranges, 5 µs wider."""
    c = C.calibration_from_points(servos, geometry, servos.pulse_a + np.array([30, -20, 25, -15]),
                                  servos.pulse_b + np.array([-40, 35, 60, -70]))
    return replace(c, pulse_min=c.pulse_min - 5, pulse_max=c.pulse_max + 5, source="other")


# The scripted wizard sessions below (keys -> expected pulses) are written against this calibration, not
# config/servos.yaml: any valid file serves the wizard, and the session's numbers follow from this one.
SESSION_SERVOS = """\
# A calibration for the scripted wizard sessions of tests/test_calibration.py: the one config/servos.yaml
# held before it took the authors' channel map (docs/sequence.md); the sessions' pulses follow from it.
frame_period: 0.020   # s, servo PWM frame (50 Hz); the firmware updates pulses once per frame
servos:
  right_hip_joint:        # delta11, range [-pi/4, 0]
    angle_a: 0.0
    pulse_a: 1650
    angle_b: -0.7853981633974483
    pulse_b: 1050
    pulse_min: 1050
    pulse_max: 1650
  right_knee_joint:       # delta12, range [0, pi/4]
    angle_a: 0.0
    pulse_a: 1450
    angle_b: 0.7853981633974483
    pulse_b: 2000
    pulse_min: 1450
    pulse_max: 2000
  left_hip_joint:         # delta21, range [-pi/4, 0], mounted mirrored
    angle_a: 0.0
    pulse_a: 1450
    angle_b: -0.7853981633974483
    pulse_b: 2000
    pulse_min: 1450
    pulse_max: 2000
  left_knee_joint:        # delta22, range [0, pi/4], mounted mirrored
    angle_a: 0.0
    pulse_a: 1450
    angle_b: 0.7853981633974483
    pulse_b: 1050
    pulse_min: 1050
    pulse_max: 1450
"""


@pytest.fixture
def slow_chip(tmp_path):
    """Paced to the wall clock: the 5 s calibration timeout is 5 s of the test's time."""
    c = EmulatedChip(tmp_path, speed=1.0)
    yield c
    c.stop()


@pytest.fixture
def cal_bridge(slow_chip, servos):
    b = Bridge(slow_chip.port, timeout=0.5, retries=3, calibration=servos, check_limits=False)
    b.open()
    yield b
    b.close()


def test_jog_on_the_pins_and_the_limits_back(slow_chip, cal_bridge, servos):
    b, home = cal_bridge, [int(v) for v in servos.to_pulse(np.zeros(4))]
    assert b.info.calibration_text == "default"
    with pytest.raises(NakError) as e:   # not in calibration mode
        b.request(P.Msg.CAL_JOG, bytes([1, 0x60, 0x09]))
    assert e.value.code == P.Err.NOT_CALIBRATING
    C.enter(b)
    assert b.status().calibrating
    f = C.jog(b, 1, 2400)                      # right knee: limits 1050-1450, jogged to 2400
    w = widths_from(slow_chip, f, 5)
    assert np.all(w[:, 1] == 2400) and np.all(w[:, [0, 2, 3]] == np.array(home)[[0, 2, 3]])
    f = C.jog(b, 1, 2500)
    f2 = C.jog(b, 3, 500)                      # another servo: the first one back
    w = widths_from(slow_chip, f, f2 - f + 5)
    assert np.all(w[: f2 - f, 1] == 2500)
    assert np.all(w[f2 - f:, 3] == 500) and np.all(w[f2 - f:, 1] == home[1])
    for servo, pulse in ((0, 2501), (2, 499)):
        with pytest.raises(NakError) as e:
            b.request(P.Msg.CAL_JOG, bytes([servo, pulse & 0xFF, pulse >> 8]))
        assert e.value.code == P.Err.PULSE_LIMIT and e.value.nak.extra == servo and e.value.nak.detail == pulse
    with pytest.raises(ValueError, match="pulse must be in"):
        C.jog(b, 0, 2600)                      # the library checks first
    f3 = C.leave(b)
    w = widths_from(slow_chip, f3, 5)
    assert np.all(w == np.array(home)), "the normal limits (and the held pose) after CAL_EXIT"
    s = b.status()
    assert not s.calibrating and s.pulses == tuple(home) and s.stack_free >= 100


def test_timeout_and_reset_leave_calibration(chip, servos):
    """Flat-out emulation: 5 s of chip time pass in a fraction of a second of the test's."""
    b = Bridge(chip.port, timeout=0.5, retries=3, calibration=servos, check_limits=False)
    b.open()
    try:
        C.enter(b)
        f = C.jog(b, 0, 600)                   # right hip: limits 1450-2000
        end = time.monotonic() + 30
        while b.status().calibrating:
            assert time.monotonic() < end, "calibration mode did not time out"
            time.sleep(0.05)
        w = widths_from(chip, f, TIMEOUT_FRAMES + 3)
        home0 = int(servos.to_pulse(np.zeros(4))[0])
        # exactly CAL_TIMEOUT_MS after the last jog: frames f .. f+249 at 600 us, then the limits again
        assert np.all(w[:TIMEOUT_FRAMES, 0] == 600) and np.all(w[TIMEOUT_FRAMES:, 0] == home0)
        with pytest.raises(NakError) as e:
            b.request(P.Msg.CAL_JOG, bytes([0, 0x58, 0x02]))
        assert e.value.code == P.Err.NOT_CALIBRATING
        # a reset (brown-out) leaves it too
        C.enter(b)
        C.jog(b, 2, 2500)
        chip.reset()
        time.sleep(0.2)
        s = b.status()
        assert not s.calibrating and s.reset_text == "brown-out"
        assert s.pulses == tuple(int(v) for v in servos.to_pulse(np.zeros(4)))
    finally:
        b.close()


def test_play_refused_while_calibrating(slow_chip, cal_bridge, geometry):
    b = cal_bridge
    seq = KeyframeSequence([0.2, 0.4], np.array([[-0.2, 0.2, -0.2, 0.2], [-0.4, 0.4, -0.4, 0.4]])).validate(geometry)
    sid = b.upload(seq)
    C.enter(b)
    with pytest.raises(NakError) as e:
        b.play(sid)
    assert e.value.code == P.Err.CALIBRATING and "calibration mode" in str(e.value)
    assert not b.status().playing
    C.leave(b)
    b.play(sid)
    wait_until_holding(b)
    with pytest.raises(NakError) as e:         # CAL_ENTER while playing: BUSY
        b.play(sid, 0)
        C.enter(b)
    assert e.value.code == P.Err.BUSY
    b.stop()


def test_stored_calibration_survives_a_reset_and_plays(tmp_path, servos, geometry):
    other = other_calibration(servos, geometry)
    ee = tmp_path / "eeprom.bin"
    chip = EmulatedChip(tmp_path, eeprom=ee)
    b = Bridge(chip.port, timeout=0.5, retries=3, calibration=servos, check_limits=False)
    b.open()
    try:
        # the chip checks the record itself: a range over 1023 us is refused, naming servo and field
        lo = other.pulse_min.copy()
        lo[2] = other.pulse_max[2] - 1024
        wide = replace(other, pulse_min=lo)
        rec = bytearray(C.encode_record(other, geometry))
        rec[2 * P.CAL_SERVO_LEN:2 * P.CAL_SERVO_LEN + 2] = int(lo[2]).to_bytes(2, "little")
        with pytest.raises(NakError) as e:
            b.request(P.Msg.CAL_STORE, b"\0" + bytes(rec))
        assert e.value.code == P.Err.BAD_CALIBRATION and e.value.nak.extra == 2
        assert "servo 2" in str(e.value) and "1023" in str(e.value)
        with pytest.raises(C.CalibrationError, match="left_hip_joint: pulse_max - pulse_min = 1024 us"):
            C.store(b, wide, geometry)
        assert C.store(b, other, geometry) == P.CAL_EEPROM
        assert b.info.pulse_min == tuple(int(v) for v in other.pulse_min)
        chip.reset()
        time.sleep(0.2)
    finally:
        b.close()
    # after the reset: in force from the EEPROM; a bridge with the old servos.yaml is refused
    with pytest.raises(BridgeError, match="calibrate"):
        Bridge(chip.port, calibration=servos).open()
    b = Bridge(chip.port, timeout=0.5, retries=3, calibration=other)
    b.open()
    try:
        assert b.info.calibration_text == "eeprom" and b.info.pulse_max == tuple(int(v) for v in other.pulse_max)
        cal = C.read(b)
        assert cal.source_text == "eeprom"
        assert [s.pulse_a for s in cal.servos] == [int(v) for v in other.pulse_a]
        np.testing.assert_allclose([s.angle_b for s in cal.servos], other.angle_b, atol=1e-6)
        s = b.status()
        assert s.reset_text == "brown-out" and s.pulses == tuple(int(v) for v in C.home_pulses(other, geometry))
    finally:
        b.close()
        chip.stop()
    # a power cycle (the EEPROM file of the stopped chip), then playback: frames counted from this boot
    chip = EmulatedChip(tmp_path, eeprom=ee)
    b = Bridge(chip.port, timeout=0.5, retries=3, calibration=other)
    b.open()
    try:
        assert b.info.calibration_text == "eeprom"
        # playback with it: joint angles -> the new pulses, some outside the default's limits
        q = np.array([[-0.7853981633974483, 0.7853981633974483, -0.7853981633974483, 0.7853981633974483],
                      [0.0, 0.0, 0.0, 0.0], [-0.3, 0.5, -0.6, 0.2]])
        seq = KeyframeSequence([0.3, 0.6, 1.0], q).validate(geometry)
        assert np.any((other.to_pulse(q) < servos.pulse_min) | (other.to_pulse(q) > servos.pulse_max))
        sid = b.upload(seq)
        held = b.status().pulses
        ack = b.play(sid, 1)
        wait_until_holding(b)
        frames = np.arange(ack.start_frame, ack.start_frame + 60)
        got = widths_from(chip, int(frames[0]), len(frames))
        want = reference_pulses(seq, other, ack.start_frame, frames, held)
        assert np.abs(got - want).max() <= 1.0
        assert tuple(got[-1].astype(int)) == tuple(int(v) for v in other.to_pulse(q[-1]))
    finally:
        b.close()
        chip.stop()


def test_corrupt_eeprom_falls_back_to_the_default(tmp_path, servos, geometry):
    ee = tmp_path / "eeprom.bin"
    with EmulatedChip(tmp_path, eeprom=ee) as c:
        b = Bridge(c.port, timeout=0.5, retries=3, check_limits=False)
        b.open()
        C.store(b, other_calibration(servos, geometry), geometry)
        b.close()
    data = bytearray(ee.read_bytes())
    assert data[944:946] == b"WC"
    data[944 + 4 + 7] ^= 0x01   # one bit of servo 0's pulse_a: the CRC no longer matches
    ee.write_bytes(bytes(data))
    with EmulatedChip(tmp_path, eeprom=ee) as c:
        r = subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", "info", "--port", c.port],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert "calibration: default (eeprom corrupt)" in r.stdout
        b = Bridge(c.port, timeout=0.5, retries=3, calibration=servos)   # the default limits again
        b.open()
        assert b.info.calibration == P.CAL_DEFAULT_CORRUPT
        assert C.read(b).source_text == "default (eeprom corrupt)"
        assert b.status().flags & P.FLAG_CAL_CORRUPT
        # storing the default again (CAL_STORE_DEFAULT) erases the record: plain "default"
        assert C.store(b, None, geometry) == P.CAL_DEFAULT
        b.close()


def test_wizard_on_the_chip(slow_chip, cal_bridge, servos, geometry, tmp_path):
    """The state machine with its keys on a real chip: a refused recording, a refused pose, a write."""
    path = tmp_path / "servos.yaml"
    original = SESSION_SERVOS
    path.write_text(original)
    dev = C.ChipDevice(cal_bridge, geometry)
    w = C.Wizard(load_servos(path), geometry, dev, path)
    assert w.phase == "jog" and "[1/8] right_hip_joint" in w.prompt() and "+0.0 deg" in w.prompt()
    w.key("right")
    w.key("right")          # 50 us steps
    for _ in range(3):
        w.key("up")
    time.sleep(0.06)        # the next frame shows it (STATUS: the last frame computed)
    assert w.pulse == 1800 and cal_bridge.status().pulses[0] == 1800   # outside the limit 1650: jogged
    w.key("left")
    w.key("-")
    assert w.pulse == 1790
    w.key("enter")
    assert "[2/8]" in w.prompt() and "-45.0 deg" in w.prompt() and w.pulse == 1050
    for _ in range(6):
        w.key("enter")
    assert "[8/8] left_knee_joint" in w.prompt() and w.pulse == 1050 and w.step == 1
    for _ in range(20):     # left knee: pulse_b up to its pulse_a (1450): no slope
        w.key("up")
        w.key("+")
    assert w.pulse == 1450
    w.key("enter")
    assert w.phase == "jog" and "record left_knee_joint again" in w.message and "[7/8]" in w.prompt()
    w.key("enter")
    for _ in range(39):
        w.key("down")
    w.key("enter")          # 1060 us at 45 deg
    assert w.phase == "pose" and "does the robot stand" in w.prompt()
    info = cal_bridge.info
    assert info.calibration_text == "eeprom" and info.pulse_max[0] == 1790
    time.sleep(1.3)
    assert tuple(cal_bridge.status().pulses) == tuple(int(v) for v in w.pose_pulses)
    w.key("n")              # refused: the chip's calibration as before, nothing written
    assert w.phase == "jog" and cal_bridge.info.calibration_text == "default" and path.read_text() == original
    for _ in range(8):
        w.key("enter")      # the recorded points are kept as the start
    assert w.phase == "pose"
    w.key("y")
    assert w.phase == "done"
    new = load_servos(path)
    assert list(new.pulse_a) == [1790, 1450, 1450, 1450] and list(new.pulse_b) == [1050, 2000, 2000, 1060]
    assert list(new.pulse_min) == [1050, 1450, 1450, 1060] and list(new.pulse_max) == [1790, 2000, 2000, 1450]
    text = path.read_text()
    for line in original.splitlines():         # every comment and untouched line kept byte for byte
        if line.lstrip().startswith("#") or "angle_" in line or "frame_period" in line:
            assert line in text.splitlines(), line
    assert C.read(cal_bridge).source == P.CAL_EEPROM


def test_servos_writer_refuses_and_keeps_the_file(tmp_path, servos, geometry):
    path = tmp_path / "servos.yaml"
    path.write_text(SESSION_SERVOS)
    servos = load_servos(path)
    before = path.read_bytes()
    bad = replace(servos, pulse_min=servos.pulse_min - np.array([0, 0, 600, 0]))   # 850..2000: 1150 us
    with pytest.raises(C.CalibrationError, match=r"not saved, .*unchanged: .*left_hip_joint.*1023"):
        C.write_servos(path, bad, geometry)
    bad = replace(servos, pulse_min=servos.pulse_min - np.array([600, 0, 0, 0]))    # 450 us < 500
    with pytest.raises(C.CalibrationError, match="right_hip_joint: pulse_min 450 us is below 500"):
        C.write_servos(path, bad, geometry)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["servos.yaml"]
    C.write_servos(path, servos, geometry)     # nothing changed: the same bytes
    assert path.read_bytes() == before


def read_until(fd: int, what: str, seen: list, timeout: float = 30.0) -> str:
    end = time.monotonic() + timeout
    while what not in "".join(seen):
        left = end - time.monotonic()
        assert left > 0, f"no {what!r} in the wizard's output: {''.join(seen)[-1500:]}"
        if select.select([fd], [], [], left)[0]:
            try:
                seen.append(os.read(fd, 4096).decode(errors="replace"))
            except OSError:
                break
    return "".join(seen)


def run_wizard(port: str, servos_path: Path, keys: list[bytes], *extra: str):
    master, slave = os.openpty()
    p = subprocess.Popen([sys.executable, "-m", "watschel_servo_bridge.cli", "calibrate", "--port", port,
                          "--servos", str(servos_path), *extra], stdin=slave, stdout=slave, stderr=slave,
                         close_fds=True)
    os.close(slave)
    seen: list = []
    try:
        read_until(master, "[1/8]", seen)
        for k in keys:
            os.write(master, k)
            time.sleep(0.03)
        rc = p.wait(60)
        try:
            while select.select([master], [], [], 0.2)[0]:
                seen.append(os.read(master, 4096).decode(errors="replace"))
        except OSError:
            pass
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        os.close(master)
    return rc, "".join(seen)


def test_calibrate_cli_through_a_pty(slow_chip, servos, geometry, tmp_path):
    path = tmp_path / "servos.yaml"
    original = (ROOT / "config" / "servos.yaml").read_text()
    path.write_text(original)
    # q: quits, nothing written, the chip as it was
    rc, out = run_wizard(slow_chip.port, path, [b"\x1b[A", b"\x1b[A", b"\r", b"q"])
    assert rc == 1 and "not written" in out and path.read_text() == original
    # every point +48 us: right, right (50 us), up, left, left (1 us), down, -, enter; the pose confirmed (--yes)
    keys = [b"\x1b[C", b"\x1b[C", b"\x1b[A", b"\x1b[D", b"\x1b[D", b"\x1b[B", b"-", b"\r"] * 8
    rc, out = run_wizard(slow_chip.port, path, keys, "--yes")
    assert rc == 0, out
    assert "calibration in force on the chip: default" in out and "wrote" in out
    new = load_servos(path)
    np.testing.assert_array_equal(new.pulse_a, servos.pulse_a + 48)
    np.testing.assert_array_equal(new.pulse_b, servos.pulse_b + 48)
    np.testing.assert_array_equal(new.pulse_min, servos.pulse_min + 48)
    text = path.read_text()
    assert all(line in text.splitlines() for line in original.splitlines() if line.lstrip().startswith("#"))
    assert "# delta11, range [-pi/4, 0]" in text
    with Bridge(slow_chip.port, calibration=new) as b:   # the chip has it: the limits agree
        assert b.info.calibration_text == "eeprom"
        time.sleep(1.2)
        assert b.status().pulses == tuple(int(v) for v in C.standing_pulses(new, geometry))
    # rejections: one line, exit 2
    r = subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", "calibrate", "--port", slow_chip.port,
                        "--servos", str(tmp_path / "missing.yaml")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--servos" in r.stderr


def test_studio_calibrate_page(slow_chip, servos, geometry, tmp_path):
    """The studio's Calibrate tab on a real viser server and the emulated chip: buttons -> the wizard."""
    import viser

    from watschel_studio.calibrate_page import CalibrationPage

    path = tmp_path / "servos.yaml"
    path.write_text(SESSION_SERVOS)
    server = viser.ViserServer(host="127.0.0.1", port=18000 + os.getpid() % 1000, verbose=False)
    messages = []
    try:
        page = CalibrationPage(server.gui, geometry, lambda text, error=False: messages.append((text, error)), path)
        assert "Start" in page.prompt.content
        page._guard(page.press, "Record")                      # before Start: refused, said so
        assert messages[-1][1] and "Start first" in messages[-1][0]
        page._guard(page.start, slow_chip.port, path)
        assert "calibration: default" in messages[-1][0] and "[1/8]" in page.prompt.content
        for b in ("+50", "+10", "-1"):
            page._guard(page.press, b)
        assert page.wizard.pulse == 1650 + 59 and "pulse 1709 us" in page.prompt.content
        time.sleep(6.0)                                        # > the chip's 5 s: the keepalive holds the mode
        with page._lock:                                       # the keepalive thread shares the port: one reader at a time
            s = page.bridge.status()
        assert s.calibrating and s.pulses[0] == 1709
        for _ in range(8):
            page._guard(page.press, "Record")
        assert page.wizard.phase == "pose" and "does the robot stand" in page.prompt.content
        page._guard(page.press, "Stands: write")
        assert page.wizard.phase == "done" and page.bridge is None and not messages[-1][1]
        assert load_servos(path).pulse_a[0] == 1709 and load_servos(path).pulse_max[0] == 1709
    finally:
        server.stop()
