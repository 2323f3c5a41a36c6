#!/usr/bin/env python3
"""Inputs for fuzz_parser in its (ctl, byte) format: valid request sequences (seeds) and the request
sequences of past bugs (the regression corpus, committed as fuzz/corpus/*.bin).

    make_seeds.py OUTDIR              the seeds (make fuzz writes them to build/seeds)
    make_seeds.py --corpus OUTDIR     the regression inputs (fuzz/corpus: rerun after a protocol change)

ctl: bits 0-4 ms before the byte arrives, 0x80 compute the servo frames of that time first, 0x40 let
the main loop poll first, 0x20 on a frame's first CRC byte: the fuzzer recomputes the CRC, so that
mutations of a seed still reach the request handling (fuzz/fuzz_parser.c).
"""
import struct
import sys
from dataclasses import replace
from pathlib import Path

from watschel_core import protocol as P
from watschel_core.config import load_geometry, load_servos
from watschel_servo_bridge.calibration import encode_record

FRAMES = 0x80
POLL = 0x40
FIX_CRC = 0x20
SYNC = bytes([P.SYNC0, P.SYNC1])


def pairs(frames: list[bytes], gap: int = 1, fix_crc: bool = False) -> bytes:
    """Every byte `gap` ms after the previous one, servo frames computed as time passes; with fix_crc
    the first CRC byte of each whole frame says "recompute" (not where the body holds a SYNC pair)."""
    out = bytearray()
    for f in frames:
        crc_at = len(f) - P.CRC_LEN if fix_crc and f[:2] == SYNC and SYNC not in f[2:-1] else -1
        for i, b in enumerate(f):
            out += bytes([FRAMES | gap | (FIX_CRC if i == crc_at else 0), b])
    return bytes(out)


def at_line_rate(data: bytes) -> bytes:
    """Bytes back to back at 115200 baud (11.5 per ms), servo frames computed in between."""
    return b"".join(bytes([FRAMES | (1 if i % 11 == 10 else 0), b]) for i, b in enumerate(data))


def limits():
    s = load_servos()
    return tuple(int(v) for v in s.pulse_min), tuple(int(v) for v in s.pulse_max)


def upload(seq_id, t, p, tag0=1):
    return [P.encode_frame(P.Msg.UPLOAD, (tag0 + k) % 256, pl) for k, pl in enumerate(P.upload_payloads(seq_id, t, p))]


def calibration_frames(tag0: int = 40) -> list[bytes]:
    """Calibration mode (jogs in and out of 500-2500 us, a PLAY refused), then CAL_STORE of a record with
    other limits, CAL_READ, a record refused, and the compiled default again."""
    s, g = load_servos(), load_geometry()
    other = replace(s, pulse_min=s.pulse_min - 40, pulse_max=s.pulse_max + 40, pulse_a=s.pulse_a + 5)
    rec = encode_record(other, g)
    bad = bytearray(rec)
    bad[2:4] = struct.pack("<H", 2600)   # servo 0 pulse_max
    msgs = [(P.Msg.CAL_JOG, struct.pack("<BH", 0, 1500)), (P.Msg.CAL_ENTER, b""),
            (P.Msg.CAL_JOG, struct.pack("<BH", 1, 2500)), (P.Msg.CAL_JOG, struct.pack("<BH", 2, 2501)),
            (P.Msg.CAL_JOG, struct.pack("<BH", 3, 500)), (P.Msg.PLAY, P.encode_play(7, 1)),
            (P.Msg.CAL_EXIT, b""), (P.Msg.CAL_STORE, b"\x00" + rec), (P.Msg.HELLO, b""),
            (P.Msg.CAL_READ, b"\x02"), (P.Msg.CAL_STORE, b"\x00" + bytes(bad)),
            (P.Msg.CAL_STORE, bytes([P.CAL_STORE_DEFAULT]) + bytes(P.CAL_RECORD_LEN)), (P.Msg.CAL_READ, b"\x05")]
    return [P.encode_frame(m, (tag0 + k) % 256, pl) for k, (m, pl) in enumerate(msgs)]


def seeds() -> dict:
    lo, hi = limits()
    t = [100 + 97 * i for i in range(20)]
    p = [[lo[j] + (i * 37 + j * 11) % (hi[j] - lo[j]) for j in range(4)] for i in range(20)]
    up = upload(7, t, p)
    # two max_keyframes sequences: the stored one must survive the second until it is complete
    n = load_geometry().max_keyframes
    tn = [40 + 20 * i for i in range(n)]
    pa = [[lo[j] + (i * 53 + j * 7) % (hi[j] - lo[j]) for j in range(4)] for i in range(n)]
    pb = [[hi[j] - (i * 29 + j * 5) % (hi[j] - lo[j]) for j in range(4)] for i in range(n)]
    big_a, big_b = upload(8, tn, pa, 20), upload(9, tn, pb, 130)
    frames = {
        "replace_max": big_a + big_b[:-1] + [P.encode_frame(P.Msg.PLAY, 5, P.encode_play(8, 1))] + big_b[-1:]
        + [P.encode_frame(P.Msg.PLAY, 6, P.encode_play(9, 1))],
        "replace_max_playing": big_a + [P.encode_frame(P.Msg.PLAY, 5, P.encode_play(8, 0))] + big_b
        + big_a + [P.encode_frame(P.Msg.STOP, 7)] + big_a,
        "hello": [P.encode_frame(P.Msg.HELLO, 1)],
        "status": [P.encode_frame(P.Msg.STATUS, 2)],
        "upload_play": up + [P.encode_frame(P.Msg.PLAY, 9, P.encode_play(7, 2)),
                             P.encode_frame(P.Msg.STATUS, 10), P.encode_frame(P.Msg.STOP, 11)],
        "upload_save": up + [P.encode_frame(P.Msg.SAVE, 12, P.encode_save(True, 1))],
        "calibrate": up + calibration_frames() + up + [P.encode_frame(P.Msg.PLAY, 70, P.encode_play(7, 1))],
        "bad": [P.encode_frame(0x33, 1), P.encode_frame(P.Msg.PLAY, 2, b"\x01"),
                P.encode_frame(P.Msg.HELLO, 3, version=9)],
    }
    return {name: pairs(f, fix_crc=True) for name, f in frames.items()}


def corpus() -> dict:
    """The request sequences that showed issue 12's items 1-3 (see firmware/README.md)."""
    lo, hi = limits()
    t = [100 + 100 * i for i in range(16)]
    pa = [[lo[j] + (i * 37 + j * 11) % (hi[j] - lo[j]) for j in range(4)] for i in range(16)]
    pb = [[hi[j] - (i * 23 + j * 13) % (hi[j] - lo[j]) for j in range(4)] for i in range(16)]
    a = upload(7, t, pa)
    status = [P.encode_frame(P.Msg.STATUS, 1 + i % 250) for i in range(300)]
    play = P.encode_frame(P.Msg.PLAY, 90, P.encode_play(7, 0))
    cut_upload = P.encode_frame(P.Msg.UPLOAD, 91, bytes(range(P.MAX_PAYLOAD)))
    out = {
        # 1: STATUS requests back to back during playback: replies dropped and counted, never waited for
        "item1-status-flood": pairs(a + [play]) + at_line_rate(b"".join(status)),
        # 2: the stored sequence's id and count, other content, only its last chunk: no commit
        "item2-last-chunk-of-another": pairs(a + upload(7, t, pb)[-1:] + a[-1:] + [play]),
        # 3: a cut-off PLAY, then STATUS at once; a cut UPLOAD header, then STATUS and HELLO 5 ms later
        "item3-cut-then-request": pairs([play[:8] + P.encode_frame(P.Msg.STATUS, 92)])
        + pairs([cut_upload[:6]]) + bytes([5, P.SYNC0]) + pairs([P.encode_frame(P.Msg.STATUS, 93)[1:],
                                                                  P.encode_frame(P.Msg.HELLO, 94)])
        + pairs([cut_upload[:40], P.encode_frame(P.Msg.STATUS, 95)])
        + pairs([a[0][:-1], P.encode_frame(P.Msg.STATUS, 96)]),
        # issue 13: calibration mode, its timeout (40 ms steps past the 5 s), CAL_STORE with other limits
        # while a sequence is stored, then the same sequence again (now outside them) and PLAY
        "cal-jog-timeout-store": pairs(a + calibration_frames()[:5]) + bytes([0x80 | 31, 0]) * 200
        + pairs([P.encode_frame(P.Msg.CAL_JOG, 60, struct.pack("<BH", 1, 2400))] + calibration_frames()[6:]
                + a + [play]),
    }
    return out


def main(argv) -> int:
    if len(argv) == 2 and argv[0] == "--corpus":
        out, inputs = Path(argv[1]), corpus()
    elif len(argv) == 1:
        out, inputs = Path(argv[0]), seeds()
    else:
        print(__doc__, file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    for name, data in inputs.items():
        (out / (f"{name}.bin" if argv[0] == "--corpus" else name)).write_bytes(data)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
