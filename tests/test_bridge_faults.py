"""Faults on the wire and at the chip, against the emulated firmware: flipped bits, truncated frames,
garbage, a reset in the middle of an upload, oversized and out-of-limit sequences. None is played,
each is answered or counted, and a retry succeeds."""
from __future__ import annotations

import time

import numpy as np
import pytest

from conftest_firmware import reference_pulses, wait_until_holding
from watschel_core import protocol as P
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge.bridge import (
    Bridge,
    CapacityError,
    NakError,
    NoAnswerError,
    PortError,
    SequenceRejected,
    to_wire,
)


def seq_of(geometry, n, step=0.1, seed=3):
    rng = np.random.default_rng(seed)
    return KeyframeSequence(0.1 + step * np.arange(n), rng.uniform(geometry.lower, geometry.upper, (n, 4)))


def raw(bridge, msg_type, payload=b"", tag=200, mangle=None):
    """Write one frame (optionally mangled) straight to the port; return the reply frame or None."""
    data = bytearray(P.encode_frame(msg_type, tag, payload))
    if mangle:
        data = mangle(data)
    bridge.ser.write(bytes(data))
    bridge._pending = []
    return bridge._receive({tag}, time.monotonic() + 0.3)


def home(servos):
    return tuple(int(v) for v in servos.to_pulse(np.zeros(4)))


def assert_nothing_played(chip, servos, since=0):
    """Every servo frame (from frame `since` of the edge log on) shows the home pose."""
    time.sleep(0.05)
    _, widths = chip.frames()
    widths = widths[since:]
    bad = np.flatnonzero(np.any(widths != np.array(home(servos)), axis=1))
    assert len(widths) > 5 and len(bad) == 0, f"servos moved in frames {bad[:5]}: {widths[bad[:5]]}"


class FlakySerial:
    """The real port, with chosen writes corrupted on their way to the chip (a noisy cable)."""

    def __init__(self, ser, corrupt_writes):
        self._ser, self._bad, self.writes = ser, set(corrupt_writes), 0

    def write(self, data):
        self.writes += 1
        if self.writes in self._bad:
            data = bytearray(data)
            data[len(data) // 2] ^= 0x04
        return self._ser.write(bytes(data))

    def __getattr__(self, name):
        return getattr(self._ser, name)

    def __setattr__(self, name, value):
        if name in ("_ser", "_bad", "writes"):
            object.__setattr__(self, name, value)
        else:
            setattr(self._ser, name, value)


def test_flipped_bits_dropped_counted_and_retried(chip, bridge, servos, geometry):
    seq = seq_of(geometry, 40)
    wire = to_wire(seq, servos, bridge.info)
    pl = P.upload_payloads(11, wire.times_ms, wire.pulses)
    for bit in (0, 17, 333, 8 * (P.FRAME_OVERHEAD + len(pl[0])) - 1):   # sync, version, payload, CRC
        def flip(d, bit=bit):
            d[bit // 8] ^= 1 << (bit % 8)
            return d
        assert raw(bridge, P.Msg.UPLOAD, pl[0], mangle=flip) is None   # dropped, no reply
    s = bridge.status()
    assert s.crc_errors >= 3 and s.garbage >= 1 and not s.has_sequence and s.staged == 0
    # the Bridge's own retries: corrupt the 2nd and 5th frame it writes during the upload
    bridge.ser = FlakySerial(bridge.ser, {2, 5})
    before = bridge.resends
    seq_id = bridge.upload(seq)
    assert bridge.resends > before
    bridge.ser = bridge.ser._ser
    s = bridge.status()
    assert s.stored_id == seq_id and s.stored_keyframes == 40 and s.state == P.STATE_HOLDING
    assert_nothing_played(chip, servos)
    ack = bridge.play(seq_id)
    wait_until_holding(bridge)
    _, widths = chip.frames()
    assert np.all(widths[ack.start_frame + round(seq.duration / 0.02) + 1] == servos.to_pulse(seq.positions[-1]))


def test_truncated_frames_and_garbage(chip, bridge, servos):
    s0 = bridge.status()
    frame = P.encode_frame(P.Msg.STATUS, 201)
    bridge.ser.write(frame[:5])                    # truncated: the rest never comes
    time.sleep(0.05)                               # > 20 ms of emulated time
    reply = raw(bridge, P.Msg.STATUS, tag=202)
    assert reply is not None and reply.type == P.Msg.STATUS_REPLY
    junk = bytes([0x00, 0xFF, 0x13, 0xA5, 0x00, 0x5A, 0x42]) * 10
    reply = raw(bridge, P.Msg.STATUS, tag=203, mangle=lambda d: bytearray(junk) + d + bytearray(junk))
    assert reply is not None
    s = P.Status.decode(reply.payload)
    # every junk byte but the 0xA5s (each a possible start of a frame) is counted
    assert s.dropped >= s0.dropped + 1 and s.garbage >= s0.garbage + 6 * 10
    # a length over the firmware's buffer is refused at the header, then the next frame is read
    big = bytes([P.SYNC0, P.SYNC1, 1, P.Msg.UPLOAD, 9, 250]) + bytes(250)
    bridge.ser.write(big)
    time.sleep(0.05)
    assert bridge.status().dropped >= s.dropped + 1
    assert_nothing_played(chip, servos)


def test_malformed_requests_are_naked(bridge):
    r = raw(bridge, 0x33, tag=210)
    assert r.type == P.Msg.NAK and P.Nak.decode(r.payload).code == P.Err.UNKNOWN_TYPE
    r = raw(bridge, P.Msg.PLAY, b"\x01\x02\x03", tag=211)
    assert P.Nak.decode(r.payload).code == P.Err.BAD_LENGTH
    bridge.ser.write(P.encode_frame(P.Msg.HELLO, 212, version=7))
    bridge._pending = []
    r = bridge._receive({212}, time.monotonic() + 0.3)
    n = P.Nak.decode(r.payload)
    assert n.code == P.Err.BAD_VERSION and n.detail == 7 and n.extra == P.PROTOCOL_VERSION
    with pytest.raises(NakError, match="NO_SEQUENCE"):
        bridge.play(1)
    with pytest.raises(NakError, match="NO_SEQUENCE"):
        bridge.save()
    assert bridge.status().naks >= 5


def test_reset_during_upload(chip, bridge, servos, geometry):
    seq = seq_of(geometry, geometry.max_keyframes, step=0.02)
    wire = to_wire(seq, servos, bridge.info)
    pl = P.upload_payloads(21, wire.times_ms, wire.pulses)
    for k in range(5):
        r = raw(bridge, P.Msg.UPLOAD, pl[k], tag=100 + k)
        assert r.type == P.Msg.ACK
    assert bridge.status().staged == 5 * P.MAX_CHUNK
    chip.reset()
    time.sleep(0.1)
    after_reset = len(chip.frames()[0]) + 1    # the pulse cut by the reset is before this frame
    r = raw(bridge, P.Msg.UPLOAD, pl[5], tag=120)      # the rest of the upload: the chip forgot it
    n = P.Nak.decode(r.payload)
    assert n.code == P.Err.BAD_INDEX and n.detail == 0
    with pytest.raises(NakError, match="NO_SEQUENCE"):
        bridge.play(21)
    s = bridge.status()
    assert not s.has_sequence and s.staged == 0 and s.pulses == home(servos)
    assert_nothing_played(chip, servos, since=after_reset)
    seq_id = bridge.upload(seq)                         # the retry succeeds
    assert bridge.status().stored_keyframes == geometry.max_keyframes
    bridge.play(seq_id)


def test_strict_replace_at_max_size(chip, bridge, servos, geometry):
    """A stored max_keyframes sequence keeps playing, unchanged, through an aborted and a refused
    max_keyframes upload; only the completed upload replaces it (arena = 2 x max_keyframes)."""
    n = geometry.max_keyframes
    a = seq_of(geometry, n, step=0.02, seed=5)
    b = seq_of(geometry, n, step=0.03, seed=6)
    id_a = bridge.upload(a)
    ack = bridge.play(id_a, repeat=0)
    wire = to_wire(b, servos, bridge.info)
    pl = P.upload_payloads(77, wire.times_ms, wire.pulses)
    for k in range(len(pl) - 1):                       # all but the last chunk, then the host goes away
        r = raw(bridge, P.Msg.UPLOAD, pl[k], tag=140 + k % 50)
        assert r.type == P.Msg.ACK
    s = bridge.status()
    assert s.staged == (len(pl) - 1) * P.MAX_CHUNK and s.stored_id == id_a and s.stored_keyframes == n
    n_ = P.Nak.decode(raw(bridge, P.Msg.PLAY, P.encode_play(77, 1), tag=199).payload)
    assert n_.code == P.Err.UNKNOWN_SEQUENCE and n_.detail == id_a
    bad = wire.pulses.copy()                           # a restart whose last chunk is out of limit
    bad[n - 1, 2] = bridge.info.pulse_max[2] + 1
    plb = P.upload_payloads(78, wire.times_ms, bad)
    for k, p in enumerate(plb):
        r = raw(bridge, P.Msg.UPLOAD, p, tag=100 + k % 40)
        if r.type != P.Msg.ACK:
            break
    n_ = P.Nak.decode(r.payload)
    assert (n_.code, n_.detail, n_.extra) == (P.Err.PULSE_LIMIT, n - 1, 2)
    s = bridge.status()
    assert s.playing and s.playing_id == id_a and s.stored_id == id_a and s.stored_keyframes == n
    assert s.staged == 0 and s.late_frames == 0
    # every frame so far is a's, repeated: nothing of either upload reached the servos
    end = ack.start_frame + round(a.duration / 0.02) + 10       # into a's second cycle
    deadline = time.monotonic() + 20
    while len(chip.frames()[0]) <= end + 1 and time.monotonic() < deadline:
        time.sleep(0.1)
    starts, widths = chip.frames()
    frames = np.arange(ack.start_frame, len(starts) - 1)
    want = reference_pulses(a, servos, ack.start_frame, frames, widths[ack.start_frame - 1], repeat=0)
    assert len(frames) > end - ack.start_frame and np.abs(widths[frames] - want).max() <= 1
    id_b = bridge.upload(b)                            # complete and valid: now it replaces a
    s = bridge.status()
    assert s.stored_id == id_b and s.stored_keyframes == n and s.playing_id == id_a
    assert bridge.play(id_b, repeat=1).duration_ms == round(b.duration * 1000)
    assert s.stack_free >= 100, f"only {s.stack_free} bytes of stack never used"


def test_oversized_and_out_of_limit(chip, bridge, servos, geometry):
    good = bridge.upload(seq_of(geometry, 10))
    cap = bridge.info.capacity
    big = seq_of(geometry, cap + 1, step=0.02)
    sent = bridge.bytes_sent
    with pytest.raises(CapacityError):
        bridge.upload(big)
    assert bridge.bytes_sent == sent                    # refused before sending
    q = np.zeros((3, 4))
    q[1, 1] = 1.0                                       # knee past 45 deg: past its pulse limit
    with pytest.raises(SequenceRejected, match="right_knee_joint"):
        bridge.upload(KeyframeSequence([0.1, 0.2, 0.3], q))
    assert bridge.bytes_sent == sent
    # ... and at the firmware, for a sender that does not check
    t = np.arange(cap + 1) * 20 + 20
    p = np.tile(home(servos), (cap + 1, 1))
    r = raw(bridge, P.Msg.UPLOAD, P.upload_payloads(30, t, p)[0], tag=220)
    assert P.Nak.decode(r.payload).code == P.Err.TOO_MANY
    p = np.tile(home(servos), (12, 1))
    p[9, 3] = bridge.info.pulse_max[3] + 1
    pls = P.upload_payloads(31, t[:12], p)
    assert raw(bridge, P.Msg.UPLOAD, pls[0], tag=221).type == P.Msg.ACK
    n = P.Nak.decode(raw(bridge, P.Msg.UPLOAD, pls[1], tag=222).payload)
    assert (n.code, n.detail, n.extra) == (P.Err.PULSE_LIMIT, 9, 3)
    t2 = t[:12].copy()
    t2[4] = t2[3]
    n = P.Nak.decode(raw(bridge, P.Msg.UPLOAD, P.upload_payloads(32, t2, np.tile(home(servos), (12, 1)))[0],
                         tag=223).payload)
    assert (n.code, n.detail) == (P.Err.BAD_TIME, 4)
    s = bridge.status()
    assert s.stored_id == good and s.stored_keyframes == 10   # the stored sequence is untouched
    assert s.stack_free >= 100, f"only {s.stack_free} bytes of stack never used"
    assert_nothing_played(chip, servos)


def test_port_errors(tmp_path, servos):
    with pytest.raises(PortError, match="cannot open"):
        Bridge(str(tmp_path / "no-such-port"), calibration=servos).open()
    import os
    import pty
    master, slave = pty.openpty()                      # a port nobody answers on
    try:
        b = Bridge(os.ttyname(slave), timeout=0.1, retries=1, calibration=servos, reset_wait=0.3)
        t0 = time.monotonic()
        with pytest.raises(NoAnswerError, match="HELLO"):
            b.open()
        assert 0.5 <= time.monotonic() - t0 < 3.0   # waited out the reset (0.3 s), then 2 tries of 0.1 s
        assert os.read(master, 100).count(bytes([P.SYNC0, P.SYNC1])) == 2   # nothing sent during the wait
        assert b.ser is None                         # and closed the port
    finally:
        os.close(master)
        os.close(slave)


def test_save_and_boot_autoplay(tmp_path, servos, geometry):
    from conftest_firmware import EmulatedChip, reference_pulses
    ee = tmp_path / "eeprom.bin"
    seq = seq_of(geometry, 16, step=0.12, seed=9)
    with EmulatedChip(tmp_path, eeprom=ee) as c:
        with Bridge(c.port, calibration=servos, reset_wait=0) as b:
            seq_id = b.upload(seq)
            assert b.save(autoplay=True, repeat=1) == 16 + 16 * 7
            assert b.status().flags & P.FLAG_EEPROM
    assert ee.stat().st_size == 1024
    with EmulatedChip(tmp_path, eeprom=ee) as c:       # power on without a PC: it plays by itself
        time.sleep(0.1)
        with Bridge(c.port, calibration=servos, reset_wait=0) as b:
            s = wait_until_holding(b)
            assert s.flags & P.FLAG_BOOTED_EEPROM and s.stored_id == seq_id
            starts, widths = c.frames()
            frames = np.arange(0, 1 + round(seq.duration / 0.02) + 5)
            want = reference_pulses(seq, servos, 1, frames, home(servos))
            assert np.abs(widths[frames] - want).max() <= 1
            b.erase()
    with EmulatedChip(tmp_path, eeprom=ee) as c:       # erased: holds home
        with Bridge(c.port, calibration=servos, reset_wait=0) as b:
            s = b.status()
            assert not s.has_sequence and not s.flags & P.FLAG_EEPROM
