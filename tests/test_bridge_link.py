"""watschel_servo_bridge.link without ROS: the settings check, the reconnect backoff on a fake clock
(with the real Bridge and the emulated chip), and a chip reset noticed and acted on (issue 12 item 6)."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml

from conftest_firmware import ROOT, EmulatedChip
from watschel_core import protocol as P
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge.link import PARAMETERS, Link, ParameterError, Settings, settings


class FakeClock:
    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t


def test_settings_take_ints_refuse_nan_and_name_the_parameter():
    assert settings({n: d for n, (d, _) in PARAMETERS.items()}) == Settings()
    s = settings({"timeout": 1, "reconnect_min": 1, "reconnect_max": 2, "diagnostics_period": 2})
    assert s.timeout == 1.0 and isinstance(s.timeout, float) and s.reconnect_max == 2.0
    for bad, text in [({"timeout": math.nan}, "parameter 'timeout' must be a finite number in (0, 60] s, got nan"),
                      ({"reconnect_min": math.nan}, "parameter 'reconnect_min' must be a finite number"),
                      ({"timeout": math.inf}, "parameter 'timeout' must be a finite number"),
                      ({"timeout": 0}, "parameter 'timeout' must be in (0, 60] s, got 0"),
                      ({"retries": -1}, "parameter 'retries' must be an integer in [0, 100]"),
                      ({"retries": 1.5}, "parameter 'retries' must be an integer"),
                      ({"baud": True}, "parameter 'baud' must be an integer"),
                      ({"repeat": 70000}, "parameter 'repeat' must be an integer in [0, 65535]"),
                      ({"reconnect_min": 2.0, "reconnect_max": 1.0}, "parameter 'reconnect_max' must be in [2, 3600] s"),
                      ({"port": ""}, "parameter 'port' must be a non-empty string"),
                      ({"autoplay": 1}, "parameter 'autoplay' must be true or false"),
                      ({"on_reset": "reboot"}, "parameter 'on_reset' must be one of 'report', 'upload', 'resume'"),
                      ({"reset_wait": 10.5}, "parameter 'reset_wait' must be in [0, 10] s, got 10.5"),
                      ({"reset_wait": -1}, "parameter 'reset_wait' must be in [0, 10] s"),
                      ({"reset_wait": math.nan}, "parameter 'reset_wait' must be a finite number")]:
        with pytest.raises(ParameterError) as e:
            settings(bad)
        assert text in str(e.value), (bad, str(e.value))


def test_backoff_on_a_fake_clock(tmp_path, servos):
    """No port: tries at t = 0, 0.25, 0.75, 1.75, 2.75 (doubling from reconnect_min up to reconnect_max);
    the port appears: connected at the next try, the delay back at reconnect_min; lost: retried after it."""
    clock = FakeClock()
    link_path = tmp_path / "ttyWATSCHEL"
    link = Link(settings({"port": str(link_path), "reset_wait": 0, "reconnect_min": 0.25, "reconnect_max": 1.0}), servos,
                clock=clock)
    t0, tries = clock.t, []
    for _ in range(48):                       # 3 s in steps of 1/16 s
        n = link.attempts
        link.tick()
        if link.attempts != n:
            tries.append(clock.t - t0)
        clock.t += 0.0625
    assert tries == [0.0, 0.25, 0.75, 1.75, 2.75]
    assert link.state == "disconnected" and "retrying in 1.0 s" in link.message
    with EmulatedChip(tmp_path, link=link_path):
        clock.t = t0 + 3.5                    # before the next try (3.75): not even tried
        link.tick()
        assert link.attempts == 5 and link.bridge is None
        clock.t = t0 + 3.75
        link.tick()
        assert link.attempts == 6 and link.state == "connected" and link.backoff == 0.25
        assert link.status is not None and link.level == "ok"
    link.poll()                               # the chip went away
    assert link.state == "disconnected" and link.bridge is None and link.next_try == clock.t + 0.25
    link.close()


def test_reset_wait_on_a_fake_clock(tmp_path, servos):
    """The port opens at once; the handshake comes reset_wait later, tick() never blocks on it, and
    nothing reaches the chip before (its first STATUS shows the one HELLO and that STATUS)."""
    clock = FakeClock()
    with EmulatedChip(tmp_path) as chip:
        link = Link(settings({"port": chip.port, "reset_wait": 1.5}), servos, clock=clock)
        t0 = time.monotonic()
        link.tick()
        assert link.opening is not None and link.bridge is None and link.attempts == 1
        assert "waiting 1.5 s for the board's reset" in link.message
        clock.t += 1.25
        link.tick()
        assert link.bridge is None and link.attempts == 1
        assert time.monotonic() - t0 < 1.0   # the 1.25 s passed on the fake clock only: nothing slept
        clock.t += 0.25
        link.tick()
        assert link.state == "connected" and link.level == "ok", link.message
        assert link.status.rx_frames == 2 and link.status.garbage == 0
        link.close()


def play_and_reset(tmp_path, servos, geometry, on_reset):
    rng = np.random.default_rng(8)
    seq = KeyframeSequence(0.2 + 0.2 * np.arange(20), rng.uniform(geometry.lower, geometry.upper, (20, 4)))
    chip = EmulatedChip(tmp_path, speed=1)    # 4.0 s of playback in wall time
    link = Link(settings({"port": chip.port, "reset_wait": 0, "on_reset": on_reset}), servos)
    link.tick()
    assert link.submit(seq)
    link.tick()
    assert link.state == "playing", link.message
    first = link.seq_id
    time.sleep(0.5)
    link.poll()
    assert link.status.playing
    chip.reset()                              # a brown-out while it plays
    time.sleep(0.3)
    link.poll()
    return chip, link, first


def test_reset_during_playback_is_reported(tmp_path, servos, geometry):
    chip, link, first = play_and_reset(tmp_path, servos, geometry, "report")
    try:
        assert link.resets == 1 and link.level == "error" and link.state == "connected"
        assert f"chip reset (brown-out) while playing sequence {first}" in link.message, link.message
        assert "holds no sequence" in link.message and "played" not in link.message
        assert link.seq_id is None and link.pending is None
        assert link.values()["resets"] == 1 and link.values()["last_reset"] == "brown-out"
        link.poll()                           # a later poll does not report it twice
        assert link.resets == 1 and not link.status.playing and link.status.reset_cause == P.RESET_BROWN_OUT
    finally:
        link.close()
        chip.stop()


@pytest.mark.parametrize("on_reset", ["upload", "resume"])
def test_reset_during_playback_reuploads(tmp_path, servos, geometry, on_reset):
    chip, link, first = play_and_reset(tmp_path, servos, geometry, on_reset)
    try:
        assert link.resets == 1 and "the last sequence again (on_reset)" in link.message
        link.tick()                           # delivered again
        st = link.bridge.status()
        assert st.has_sequence and st.stored_id == link.seq_id != first and link.uploaded == 2
        assert st.playing == (on_reset == "resume") and link.state == ("playing" if st.playing else "connected")
    finally:
        link.close()
        chip.stop()


def test_parameter_file_matches_the_node():
    """watschel_bringup/config/servo_bridge.yaml sets every parameter, and only those, to the defaults:
    the link's (link.PARAMETERS) and the node's own `record`."""
    from watschel_servo_bridge.servo_bridge_node import RECORD
    data = yaml.safe_load((ROOT / "watschel_bringup" / "config" / "servo_bridge.yaml").read_text())
    values = data["/**"]["ros__parameters"]
    assert set(values) == set(PARAMETERS) | set(RECORD)
    assert values["record"] == RECORD["record"][0]
    link_values = {n: v for n, v in values.items() if n in PARAMETERS}
    assert settings(link_values) == Settings() == settings({n: d for n, (d, _) in PARAMETERS.items()})
