"""The Python protocol against the spec and the C header: CRC, frames, decoder, constants."""
from __future__ import annotations

import re
import struct

import numpy as np
import pytest

from conftest_firmware import FIRMWARE
from watschel_core import protocol as P
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge.bridge import CapacityError, SequenceRejected, to_wire


def header_defines() -> dict:
    text = (FIRMWARE / "core" / "ws_protocol.h").read_text()
    out = {}
    for name, value in re.findall(r"^#define[ \t]+(WS_\w+)[ \t]+(.+?)[ \t]*(?:/\*.*)?$", text, re.M):
        out[name] = value
    return out


def c_value(defs, name):
    v = defs[name]
    for k, x in defs.items():   # expand the few derived constants
        v = re.sub(rf"\b{k}\b", f"({x})", v)
    return int(eval(v, {}))     # noqa: S307 - constant arithmetic from our own header


def test_constants_match_the_c_header():
    d = header_defines()
    assert c_value(d, "WS_SYNC0") == P.SYNC0 and c_value(d, "WS_SYNC1") == P.SYNC1
    # every number of the header has its twin in protocol.py (the firmware's own version excepted)
    names = {k[3:] for k in d if not k.startswith(("WS_MSG_", "WS_ERR_", "WS_PROTOCOL_H", "WS_FW_VERSION_"))}
    assert {"SAVE_AUTOPLAY", "SAVE_ERASE", "ACK_UPLOAD_LEN", "ACK_PLAY_LEN", "ACK_STOP_LEN", "ACK_SAVE_LEN",
            "PLAY_LEN", "SAVE_LEN", "RESET_BROWN_OUT", "STATUS_LEN"} <= names
    for name in sorted(names):
        assert hasattr(P, name), f"WS_{name} has no {name} in protocol.py"
        assert c_value(d, f"WS_{name}") == getattr(P, name), name
    for m in P.Msg:
        assert c_value(d, f"WS_MSG_{m.name}") == m.value, m.name
    for e in P.Err:
        assert c_value(d, f"WS_ERR_{e.name}") == e.value, e.name
    assert {k for k in d if k.startswith("WS_MSG_")} == {f"WS_MSG_{m.name}" for m in P.Msg}
    assert {k for k in d if k.startswith("WS_ERR_")} == {f"WS_ERR_{e.name}" for e in P.Err}
    assert set(P.ERROR_TEXT) == set(P.Err)


def test_crc_vector():
    assert P.crc16(b"123456789") == 0x29B1


def test_frame_roundtrip_and_resync():
    a = P.encode_frame(P.Msg.PLAY, 7, P.encode_play(513, 3))
    b = P.encode_frame(P.Msg.STATUS, 8)
    assert a[:2] == b"\xa5\x5a" and a[5] == 4 and len(a) == P.FRAME_OVERHEAD + 4
    dec = P.FrameDecoder()
    bad = bytearray(a)
    bad[7] ^= 0x10                       # flipped bit: dropped, counted
    frames = dec.feed(b"\x00\xa5junk" + bytes(bad) + a[:5])
    assert frames == [] and dec.crc_errors == 1
    frames = dec.feed(a[5:] + b)         # the rest arrives later
    assert [(f.type, f.tag) for f in frames] == [(P.Msg.PLAY, 7), (P.Msg.STATUS, 8)]
    assert struct.unpack("<HH", frames[0].payload) == (513, 3)


def test_upload_payloads_chunking():
    t = np.arange(19) * 20 + 100
    p = np.tile([1300, 1600, 1700, 1200], (19, 1))
    pl = P.upload_payloads(9, t, p, chunk=8)
    assert [len(x) for x in pl] == [9 + 96, 9 + 96, 9 + 36]
    wire = P.encode_keyframes(t, p)
    for i, x in enumerate(pl):
        sid, total, first, count, crc = struct.unpack_from("<HHHBH", x)
        assert (sid, total, first, count, crc) == (9, 19, 8 * i, min(8, 19 - 8 * i), P.crc16(wire))
    with pytest.raises(ValueError):
        P.upload_payloads(1, t, p, chunk=9)
    with pytest.raises(ValueError):
        P.encode_keyframes([-1], [[1500] * 4])


def test_status_decode():
    fields = [1, P.FLAG_SEQUENCE, 0, 0, 7, 16, 7, 3, 1, 1234, 99, 1500, 1600, 1700, 1200] + list(range(10))
    p = struct.pack("<4B5H2I4H10HB", *fields, P.RESET_BROWN_OUT | P.RESET_EXTERNAL)
    s = P.Status.decode(p)
    assert len(p) == P.STATUS_LEN and s.playing and s.has_sequence and s.pulses == (1500, 1600, 1700, 1200)
    assert (s.rx_frames, s.rx_overruns, s.tx_dropped) == (0, 8, 9) and s.reset_text == "reset pin, brown-out"
    with pytest.raises(ValueError, match="51 bytes"):
        P.Status.decode(p[:-1])


def test_nak_reason_names_the_error():
    n = P.Nak.decode(bytes([P.Msg.UPLOAD, P.Err.PULSE_LIMIT, 13, 0, 2]))
    assert "UPLOAD refused: PULSE_LIMIT" in n.reason and "detail=13" in n.reason and "extra=2" in n.reason
    with pytest.raises(ValueError):
        P.Nak.decode(b"\x00")


def test_to_wire_checks_before_sending(servos, geometry):
    q = np.zeros((3, 4))
    w = to_wire(KeyframeSequence([0.1, 0.2, 0.3004], q), servos)
    assert list(w.times_ms) == [100, 200, 300]
    assert w.pulses.tolist() == [[int(v) for v in servos.to_pulse(np.zeros(4))]] * 3
    with pytest.raises(SequenceRejected, match="whole ms"):
        to_wire(KeyframeSequence([0.1, 0.1004, 0.3], q), servos)
    with pytest.raises(SequenceRejected, match="65535 ms"):
        to_wire(KeyframeSequence([0.1, 70.0, 70.1], q), servos)
    q_bad = q.copy()
    q_bad[1, 0] = 0.3                     # right hip past its upper limit: outside the pulse range
    with pytest.raises(SequenceRejected, match="right_hip_joint"):
        to_wire(KeyframeSequence([0.1, 0.2, 0.3], q_bad), servos)
    info = P.Info((1, 0), 1, 4, 5, 10, 5, 8, 20, 20000, (1050, 1450, 1450, 1050), (1650, 2000, 2000, 1450))
    with pytest.raises(CapacityError, match="at most 5"):
        to_wire(KeyframeSequence(np.arange(1, 7) * 0.1, np.zeros((6, 4))), servos, info)
