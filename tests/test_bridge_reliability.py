"""Hostile traffic against the real firmware on the emulated ATmega328P (issue 12, items 1-3, 5, 7):
a request flood during playback, a last chunk of another sequence, truncated frames followed at once
by a request, the emulator's wall-clock pacing, a second client on the port."""
from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from conftest_firmware import EmulatedChip, reference_pulses, wait_until_holding
from watschel_core import protocol as P
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge.bridge import Bridge, PortError, to_wire

FRAME_CYCLES = 320_000   # 20 ms at 16 MHz


def seq_of(geometry, n, step=0.1, seed=3):
    rng = np.random.default_rng(seed)
    return KeyframeSequence(0.1 + step * np.arange(n), rng.uniform(geometry.lower, geometry.upper, (n, 4)))


def raw(bridge, msg_type, payload=b"", tag=200, wait=0.3):
    bridge.ser.write(P.encode_frame(msg_type, tag, payload))
    bridge._pending = []
    return bridge._receive({tag}, time.monotonic() + wait)


class Reader(threading.Thread):
    """Collects every byte the chip sends while the test writes without waiting for replies."""

    def __init__(self, ser):
        super().__init__(daemon=True)
        self.ser, self.data, self.done = ser, bytearray(), threading.Event()

    def run(self):
        while not self.done.is_set():
            self.data += self.ser.read(4096)

    def stop(self, quiet=0.3):
        n = -1
        while n != len(self.data):   # until the chip has said everything
            n = len(self.data)
            time.sleep(quiet)
        self.done.set()
        self.join()
        return bytes(self.data)


def check_pulses(chip, servos, seq, ack, held):
    """Every frame of the playback equals the reference and every frame period is 320000 cycles."""
    time.sleep(0.1)
    starts, widths = chip.frames()
    f0 = ack.start_frame
    end = f0 + ack.duration_ms // 20 + 10
    assert len(starts) > end, "edge log shorter than the playback"
    frames = np.arange(f0 - 1, end)
    want = reference_pulses(seq, servos, f0, frames, held)
    err = np.abs(widths[frames] - want)
    i = int(np.argmax(err.max(axis=1)))
    assert err.max() <= 1, f"frame {frames[i]}: {widths[frames[i]]} us, want {want[i]} (frozen or jumped)"
    periods = np.diff(starts[f0 - 1:end])
    assert np.all(periods == FRAME_CYCLES), f"frame periods {periods.min()}..{periods.max()} cycles"


def test_status_flood_does_not_stall_the_servos(chip, bridge, servos, geometry):
    """Item 1: STATUS requests sent back to back without waiting for the replies, during playback.
    Every frame is computed and armed on time; the replies that do not fit are dropped and counted."""
    seq = seq_of(geometry, 30, step=0.1, seed=11)                  # 3.0 s of movement
    seq_id = bridge.upload(seq)
    s0 = bridge.status()
    ack = bridge.play(seq_id, repeat=1)
    reader = Reader(bridge.ser)
    reader.start()
    burst = b"".join(P.encode_frame(P.Msg.STATUS, 1 + i % 250) for i in range(8))
    flood = b"".join(P.encode_frame(P.Msg.STATUS, 1 + i % 250) for i in range(1500))   # 1.04 s of line
    bridge.ser.write(burst)
    time.sleep(0.01)
    bridge.ser.write(flood)
    replies = P.FrameDecoder().feed(reader.stop())
    bridge._pending = []
    s = wait_until_holding(bridge)
    check_pulses(chip, servos, seq, ack, s0.pulses)
    assert s.late_frames == 0 and s.late_edges == 0 and s.rx_overruns == 0 and s.stack_free >= 100
    assert all(f.type == P.Msg.STATUS_REPLY for f in replies)
    n = len(burst + flood) // P.FRAME_OVERHEAD
    # every request was taken; each got its reply or was counted as a dropped reply
    assert s.rx_frames - s0.rx_frames >= n and s.crc_errors == s0.crc_errors
    assert s.tx_dropped - s0.tx_dropped > 0
    assert len(replies) + s.tx_dropped - s0.tx_dropped == n


def drop_writes(ser, lost):
    """The real port, with chosen writes lost on their way to the chip (a frame that never arrived)."""
    class Lossy:
        writes = 0

        def write(self, data):
            Lossy.writes += 1
            return len(data) if Lossy.writes in lost else ser.write(data)

        def __getattr__(self, name):
            return getattr(ser, name)

        def __setattr__(self, name, value):
            setattr(ser, name, value)
    return Lossy()


def test_last_chunk_of_another_sequence_is_no_commit(chip, bridge, servos, geometry):
    """Item 2: the stored sequence's id and keyframe count, other content, only the last chunk."""
    a, b = seq_of(geometry, 16, seed=1), seq_of(geometry, 16, seed=2)
    wa, wb = to_wire(a, servos, bridge.info), to_wire(b, servos, bridge.info)
    for k, pl in enumerate(P.upload_payloads(7, wa.times_ms, wa.pulses)):
        assert raw(bridge, P.Msg.UPLOAD, pl, tag=100 + k).type == P.Msg.ACK
    last_b = P.upload_payloads(7, wb.times_ms, wb.pulses)[-1]
    r = raw(bridge, P.Msg.UPLOAD, last_b, tag=110)               # b's chunk 0 was lost
    assert r.type == P.Msg.NAK, "the last chunk of another sequence was ACKed as a commit"
    n = P.Nak.decode(r.payload)
    assert (n.code, n.detail) == (P.Err.BAD_INDEX, 0)
    last_a = P.upload_payloads(7, wa.times_ms, wa.pulses)[-1]
    r = raw(bridge, P.Msg.UPLOAD, last_a, tag=111)               # a's own last chunk again: its ACK was lost
    assert r.type == P.Msg.ACK and r.payload[-1] == 1
    s = bridge.status()
    assert s.stored_id == 7 and s.stack_free >= 100, f"only {s.stack_free} bytes of stack never used"


def test_upload_with_a_lost_first_chunk_stores_the_new_sequence(chip, bridge, servos, geometry):
    """Item 2 through the Bridge: a stored sequence with the same id and count, chunk 0 of the new one
    lost on the way: the upload ends with the new sequence stored (it plays b, not a)."""
    a, b = seq_of(geometry, 16, seed=1), seq_of(geometry, 16, seed=2)
    assert bridge.upload(a, seq_id=7) == 7
    real = bridge.ser
    bridge.ser = drop_writes(real, {1})
    try:
        assert bridge.upload(b, seq_id=7) == 7
    finally:
        bridge.ser = real
    s0 = bridge.status()
    ack = bridge.play(7, repeat=1)
    wait_until_holding(bridge)
    check_pulses(chip, servos, b, ack, s0.pulses)


def test_sequence_ids_unique_per_upload(chip, servos, geometry):
    """Item 2: ids never repeat, not even from two bridges within one second, nor the stored one."""
    seq = seq_of(geometry, 4)
    ids = []
    for _ in range(2):
        with Bridge(chip.port, calibration=servos, reset_wait=0) as b:
            ids += [b.upload(seq), b.upload(seq)]
            assert b.status().stored_id == ids[-1]
    assert len(set(ids)) == len(ids), ids


@pytest.mark.parametrize("cut", ["play", "upload_header", "upload_payload"])
def test_truncated_frame_does_not_swallow_the_next_request(chip, bridge, cut):
    """Item 3: a frame cut off, the next request right behind it (well within the 20 ms timeout)."""
    s0 = bridge.status()
    if cut == "play":
        head = P.encode_frame(P.Msg.PLAY, 201, P.encode_play(1, 1))[:8]        # header + 2 of 4 bytes
    else:
        full = P.encode_frame(P.Msg.UPLOAD, 201, bytes(range(P.MAX_PAYLOAD)))  # LEN = 105
        head = full[:6] if cut == "upload_header" else full[:40]
    bridge.ser.write(head + P.encode_frame(P.Msg.STATUS, 202))
    bridge._pending = []
    reply = bridge._receive({202}, time.monotonic() + 0.5)
    assert reply is not None and reply.type == P.Msg.STATUS_REPLY, "the request after the cut frame was lost"
    s = P.Status.decode(reply.payload)
    assert s.rx_frames == s0.rx_frames + 1                     # this STATUS (s0 counted its own)
    assert s.crc_errors + s.dropped == s0.crc_errors + s0.dropped + 1   # the cut frame, once
    assert bridge.status().state == P.STATE_HOLDING             # nothing of the cut PLAY applied


def test_truncated_frame_then_request_5ms_later(tmp_path, servos):
    """Item 3 on a chip paced to the wall clock: the STATUS comes 5 ms after the cut-off PLAY."""
    with EmulatedChip(tmp_path, speed=1) as c, Bridge(c.port, calibration=servos, reset_wait=0) as b:
        for tag, gap in ((50, 0.0), (51, 0.005)):
            b.ser.write(P.encode_frame(P.Msg.PLAY, tag, P.encode_play(1, 1))[:7])
            time.sleep(gap)
            b.ser.write(P.encode_frame(P.Msg.STATUS, tag + 100))
            b._pending = []
            reply = b._receive({tag + 100}, time.monotonic() + 0.5)
            assert reply is not None and reply.type == P.Msg.STATUS_REPLY, f"lost after a gap of {gap} s"


def test_speed_one_runs_at_the_wall_clock(tmp_path, servos):
    """Item 5: --speed 1 paces emulated time to the wall clock (within 3 %)."""
    with EmulatedChip(tmp_path, speed=1) as c, Bridge(c.port, calibration=servos, reset_wait=0) as b:
        f0, t0 = b.status().frame, time.monotonic()
        time.sleep(2.0)
        f1, t1 = b.status().frame, time.monotonic()
    rate = (f1 - f0) * 0.020 / (t1 - t0)
    assert 0.97 < rate < 1.03, f"emulated time ran at {rate:.2f} x the wall clock"


def cli(port, *args, timeout=60):
    return subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", *args, "--port", port, "--reset-wait", "0"],
                          capture_output=True, text=True, timeout=timeout)


def test_second_client_is_refused(chip, bridge):
    """Item 7: the port is opened exclusively; a second client gets one line, the first notices nothing."""
    s0 = bridge.status()
    with pytest.raises(PortError, match="in use"):
        Bridge(chip.port, calibration=bridge.calibration, reset_wait=0).open()
    r = cli(chip.port, "status")
    assert r.returncode == 2 and "in use" in r.stderr and chip.port in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    s = bridge.status()
    assert s.rx_frames == s0.rx_frames + 1 and s.crc_errors == s0.crc_errors and s.garbage == s0.garbage


def test_concurrent_cli_uploads(chip):
    """Item 7: three uploads at once: each one succeeds or is refused with "in use", none breaks another."""
    procs = [subprocess.Popen([sys.executable, "-m", "watschel_servo_bridge.cli", "upload", "--gait", "paper",
                               "--port", chip.port, "--reset-wait", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    results = [(p.wait(60), p.stdout.read(), p.stderr.read()) for p in procs]
    for rc, out, err in results:
        assert (rc == 0 and "uploaded sequence" in out) or (rc == 2 and "in use" in err), (rc, out, err)
    assert any(rc == 0 for rc, _, _ in results)
