#!/usr/bin/env python3
"""Seed inputs for fuzz_parser: valid request sequences in its (gap, byte) input format.

    make_seeds.py OUTDIR
"""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "watschel_servo_bridge"))
sys.path.insert(0, str(ROOT / "watschel_ik"))
from watschel_core.config import load_geometry  # noqa: E402
from watschel_servo_bridge import protocol as P  # noqa: E402


def pairs(frames: list[bytes], gap: int = 0x81) -> bytes:
    """Every byte 1 ms after the previous one, servo frames computed as time passes."""
    return b"".join(bytes([gap, b]) for f in frames for b in f)


def main() -> int:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    lo, hi = (1050, 1450, 1450, 1050), (1650, 2000, 2000, 1450)
    t = [100 + 97 * i for i in range(20)]
    p = [[lo[j] + (i * 37 + j * 11) % (hi[j] - lo[j]) for j in range(4)] for i in range(20)]
    upload = [P.encode_frame(P.Msg.UPLOAD, k + 1, pl) for k, pl in enumerate(P.upload_payloads(7, t, p))]
    # two max_keyframes sequences: the stored one must survive the second until it is complete
    n = load_geometry().max_keyframes
    tn = [40 + 20 * i for i in range(n)]
    pa = [[lo[j] + (i * 53 + j * 7) % (hi[j] - lo[j]) for j in range(4)] for i in range(n)]
    pb = [[hi[j] - (i * 29 + j * 5) % (hi[j] - lo[j]) for j in range(4)] for i in range(n)]
    big_a = [P.encode_frame(P.Msg.UPLOAD, 20 + k % 100, pl) for k, pl in enumerate(P.upload_payloads(8, tn, pa))]
    big_b = [P.encode_frame(P.Msg.UPLOAD, 130 + k % 100, pl) for k, pl in enumerate(P.upload_payloads(9, tn, pb))]
    seeds = {
        "replace_max": big_a + big_b[:-1] + [P.encode_frame(P.Msg.PLAY, 5, P.encode_play(8, 1))] + big_b[-1:]
        + [P.encode_frame(P.Msg.PLAY, 6, P.encode_play(9, 1))],
        "replace_max_playing": big_a + [P.encode_frame(P.Msg.PLAY, 5, P.encode_play(8, 0))] + big_b
        + big_a + [P.encode_frame(P.Msg.STOP, 7)] + big_a,
        "hello": [P.encode_frame(P.Msg.HELLO, 1)],
        "status": [P.encode_frame(P.Msg.STATUS, 2)],
        "upload_play": upload + [P.encode_frame(P.Msg.PLAY, 9, P.encode_play(7, 2)),
                                 P.encode_frame(P.Msg.STATUS, 10), P.encode_frame(P.Msg.STOP, 11)],
        "upload_save": upload + [P.encode_frame(P.Msg.SAVE, 12, P.encode_save(True, 1))],
        "bad": [P.encode_frame(0x33, 1), P.encode_frame(P.Msg.PLAY, 2, b"\x01"),
                P.encode_frame(P.Msg.HELLO, 3, version=9)],
    }
    for name, frames in seeds.items():
        (out / name).write_bytes(pairs(frames))
    return 0


if __name__ == "__main__":
    sys.exit(main())
