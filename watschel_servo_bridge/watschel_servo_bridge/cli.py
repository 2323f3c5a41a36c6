"""watschel-bridge: talk to the Watschel firmware from the command line.

    watschel-bridge info   --port /dev/ttyUSB0
    watschel-bridge upload --port /dev/ttyUSB0 --gait paper --profile real [--cycles 4]
    watschel-bridge play   --port /dev/ttyUSB0 --gait paper --profile real [--repeat 2]   (upload + play)
    watschel-bridge play   --port /dev/ttyUSB0 --seq-id 1234                          (the stored one)
    watschel-bridge stop   --port /dev/ttyUSB0
    watschel-bridge status --port /dev/ttyUSB0
    watschel-bridge save   --port /dev/ttyUSB0 [--no-autoplay] [--repeat 0]   (EEPROM; plays at boot)
Exit status: 0 ok, 1 refused or failed (the message says why), 2 bad arguments.
"""
from __future__ import annotations

import argparse
import sys

from . import protocol as P
from .bridge import Bridge, BridgeError


def load_sequence(args):
    from watschel_keyframes.gait import load_gait
    gait = load_gait(args.gait)
    return gait.joint_sequence(args.profile, cycles=args.cycles)


def print_status(s: P.Status) -> None:
    err = P.Err(s.last_error).name if s.last_error in set(P.Err) else str(s.last_error)
    print(f"state: {'playing' if s.playing else 'holding'}  stored: {s.stored_id if s.has_sequence else '-'} "
          f"({s.stored_keyframes} keyframes)  playing id: {s.playing_id}  keyframe: {s.keyframe}  "
          f"cycle: {s.cycle}  t: {s.playback_ms} ms  frame: {s.frame}")
    print(f"pulses: {' '.join(f'{p} us' for p in s.pulses)}")
    print(f"rx frames: {s.rx_frames}  crc errors: {s.crc_errors}  dropped: {s.dropped}  garbage bytes: "
          f"{s.garbage}  naks: {s.naks}  last error: {err}  late frames: {s.late_frames}  "
          f"rx overruns: {s.rx_overruns}  stack free: {s.stack_free} B  eeprom: {'yes' if s.flags & P.FLAG_EEPROM else 'no'}"
          f"{' (autoplay)' if s.flags & P.FLAG_AUTOPLAY else ''}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="watschel-bridge", description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=["info", "upload", "play", "stop", "status", "save"])
    ap.add_argument("--port", required=True, help="serial port (or the pty of firmware/build/avr_sim)")
    ap.add_argument("--baud", type=int, default=115200)
    ap.add_argument("--timeout", type=float, default=0.5, help="s per request")
    ap.add_argument("--retries", type=int, default=3)
    ap.add_argument("--gait", help="gait name in config/gaits or a YAML file")
    ap.add_argument("--profile", default="real", help="timing profile of the gait (default: real)")
    ap.add_argument("--cycles", type=int, default=None, help="gait cycles (default: the gait's own)")
    ap.add_argument("--seq-id", type=int, default=None, help="sequence id (play: the stored one)")
    ap.add_argument("--repeat", type=int, default=1, help="playbacks, 0 = forever (save: at boot)")
    ap.add_argument("--no-autoplay", action="store_true", help="save: do not play at boot")
    args = ap.parse_args(argv)
    if args.command == "upload" and not args.gait:
        ap.error("upload needs --gait")
    if args.command == "play" and not args.gait and args.seq_id is None:
        ap.error("play needs --gait (upload and play) or --seq-id (the stored sequence)")
    if not 0 <= args.repeat <= 0xFFFF:
        ap.error(f"--repeat must be 0..65535, got {args.repeat}")
    if args.seq_id is not None and not 0 <= args.seq_id <= 0xFFFF:
        ap.error(f"--seq-id must be 0..65535, got {args.seq_id}")
    try:
        seq = load_sequence(args) if args.gait and args.command in ("upload", "play") else None
    except ValueError as e:   # GaitError, SequenceError: file, key and reason
        print(f"watschel-bridge: {e}", file=sys.stderr)
        return 1
    try:
        with Bridge(args.port, args.baud, args.timeout, args.retries) as b:
            if args.command == "info":
                i = b.info
                print(f"firmware {i.fw_version[0]}.{i.fw_version[1]}, protocol {i.protocol}, {i.servo_count} servos, "
                      f"capacity {i.capacity} keyframes (arena {i.arena}, EEPROM {i.eeprom_capacity}), "
                      f"frame {i.frame_period_us} us, chunk {i.max_chunk}")
                print("pulse limits: " + ", ".join(f"[{lo}, {hi}] us" for lo, hi in zip(i.pulse_min, i.pulse_max)))
            elif args.command == "upload":
                sid = b.upload(seq, args.seq_id)
                print(f"uploaded sequence {sid}: {len(seq)} keyframes, {seq.duration:.3f} s")
            elif args.command == "play":
                sid = b.upload(seq, args.seq_id) if seq is not None else args.seq_id
                ack = b.play(sid, args.repeat)
                print(f"playing sequence {sid}: {ack.duration_ms} ms x {args.repeat or 'forever'}, "
                      f"from servo frame {ack.start_frame}")
            elif args.command == "stop":
                print(f"stopped; holding the pose of frame {b.stop()}")
            elif args.command == "status":
                print_status(b.status())
            else:
                n = b.save(autoplay=not args.no_autoplay, repeat=args.repeat)
                print(f"saved {n} bytes to EEPROM{'' if args.no_autoplay else ', plays at boot'}")
    except BridgeError as e:
        print(f"watschel-bridge: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
