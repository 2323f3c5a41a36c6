"""watschel-bridge: talk to the Watschel firmware from the command line.

    watschel-bridge info   --port /dev/ttyUSB0
    watschel-bridge upload --port /dev/ttyUSB0 --gait paper --profile real [--cycles 4]
    watschel-bridge play   --port /dev/ttyUSB0 --gait paper --profile real [--repeat 2]   (upload + play)
    watschel-bridge play   --port /dev/ttyUSB0 --seq-id 1234                          (the stored one)
    watschel-bridge stop   --port /dev/ttyUSB0
    watschel-bridge status --port /dev/ttyUSB0
    watschel-bridge save   --port /dev/ttyUSB0 [--no-autoplay] [--repeat 0]   (EEPROM; plays at boot)
    watschel-bridge calibrate --port /dev/ttyUSB0 [--servos config/servos.yaml] [--yes]   (the wizard)
Opening the port of a Nano resets it: every command first waits --reset-wait s (default 2) for its
bootloader, then handshakes; --reset-wait 0 for a port that does not reset the chip (the emulator).
Exit status: 0 ok, 1 refused or failed (the message says why; calibrate: quit, nothing written), 2 bad arguments, the port is in use,
or the firmware speaks another protocol version (the line names both and what to do).
"""
from __future__ import annotations

import argparse
import os
import select
import sys
import termios
import time
import tty
from contextlib import contextmanager
from pathlib import Path

from watschel_core import protocol as P
from watschel_core.cli import Parser, option, pipe_safe
from watschel_core.config import SERVOS_FILE, ConfigError, config_dir, load_geometry, load_servos
from watschel_core.sequence import SequenceError, check_count
from watschel_keyframes.gait import load_gait

from . import calibration as C
from .bridge import (
    BAUD,
    DEFAULT_RESET_WAIT,
    DEFAULT_RETRIES,
    DEFAULT_TIMEOUT,
    RESET_WAIT,
    RETRIES,
    TIMEOUT,
    Bridge,
    BridgeError,
    PortInUseError,
    VersionError,
)


def parser(max_keyframes: int) -> argparse.ArgumentParser:
    """The options with their ranges: a bad value is one line, exit status 2 (watschel_core.cli).
    No gait plays more cycles than the firmware holds keyframes; the gait's own count is checked later."""
    ap = Parser(prog="watschel-bridge", description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=["info", "upload", "play", "stop", "status", "save", "calibrate"])
    ap.add_argument("--port", required=True, help="serial port (or the pty of firmware/build/avr_sim)")
    ap.add_argument("--baud", type=option(integer=True, **BAUD), default=P.BAUD)
    ap.add_argument("--timeout", type=option(**TIMEOUT), default=DEFAULT_TIMEOUT, help="s per request")
    ap.add_argument("--retries", type=option(integer=True, **RETRIES), default=DEFAULT_RETRIES)
    ap.add_argument("--reset-wait", type=option(**RESET_WAIT), default=DEFAULT_RESET_WAIT,
                    help="s to wait after opening the port while a Nano's auto-reset and bootloader run "
                         f"(default {DEFAULT_RESET_WAIT:g}; 0 if the port does not reset the board)")
    ap.add_argument("--gait", help="gait name in config/gaits or a YAML file")
    ap.add_argument("--profile", default="real", help="timing profile of the gait (default: real)")
    ap.add_argument("--cycles", type=option(integer=True, low=0, high=max_keyframes), default=None,
                    help="gait cycles (default: the gait's own); at most what sequence.max_keyframes holds")
    ap.add_argument("--seq-id", type=option(integer=True, low=0, high=0xFFFF), default=None,
                    help="sequence id (play: the stored one)")
    ap.add_argument("--repeat", type=option(integer=True, low=0, high=0xFFFF), default=1,
                    help="playbacks, 0 = forever (save: at boot)")
    ap.add_argument("--no-autoplay", action="store_true", help="save: do not play at boot")
    ap.add_argument("--servos", help="calibrate: the servos.yaml to start from and write (default: config/servos.yaml)")
    ap.add_argument("--yes", action="store_true", help="calibrate: take the standing pose check as confirmed")
    return ap


def load_sequence(args, max_keyframes: int):
    """The gait's joint sequence, its size checked against the firmware's capacity before it is built
    (SequenceError naming --cycles or the gait file's sequence.cycles)."""
    gait = load_gait(args.gait)
    cycles = gait.cycles if args.cycles is None else args.cycles
    what = (f"argument --cycles: {cycles} cycles" if args.cycles is not None
            else f"{gait.source}: sequence.cycles = {cycles}")
    check_count(len(gait.start) + len(gait.cycle) * cycles + len(gait.end), max_keyframes,
                f"{what} of gait '{gait.name}'")
    return gait.joint_sequence(args.profile, cycles=cycles)


def print_status(s: P.Status) -> None:
    err = P.Err(s.last_error).name if s.last_error in set(P.Err) else str(s.last_error)
    print(f"state: {'playing' if s.playing else 'holding'}  stored: {s.stored_id if s.has_sequence else '-'} "
          f"({s.stored_keyframes} keyframes)  playing id: {s.playing_id}  keyframe: {s.keyframe}  "
          f"cycle: {s.cycle}  t: {s.playback_ms} ms  frame: {s.frame}  last reset: {s.reset_text}")
    print(f"pulses: {' '.join(f'{p} us' for p in s.pulses)}")
    print(f"rx frames: {s.rx_frames}  crc errors: {s.crc_errors}  dropped: {s.dropped}  garbage bytes: "
          f"{s.garbage}  naks: {s.naks}  last error: {err}  late frames: {s.late_frames}  "
          f"rx overruns: {s.rx_overruns}  replies dropped: {s.tx_dropped}  stack free: {s.stack_free} B  "
          f"eeprom: {'yes' if s.flags & P.FLAG_EEPROM else 'no'}{' (autoplay)' if s.flags & P.FLAG_AUTOPLAY else ''}")


def run(args, seq) -> None:
    with Bridge(args.port, args.baud, args.timeout, args.retries, reset_wait=args.reset_wait) as b:
        if args.command == "info":
            i = b.info
            print(f"firmware {i.fw_version[0]}.{i.fw_version[1]}, protocol {i.protocol}, {i.servo_count} servos, "
                  f"capacity {i.capacity} keyframes (arena {i.arena}, EEPROM {i.eeprom_capacity}), "
                  f"frame {i.frame_period_us} us, chunk {i.max_chunk}")
            print("pulse limits: " + ", ".join(f"[{lo}, {hi}] us" for lo, hi in zip(i.pulse_min, i.pulse_max))
                  + f"; calibration: {i.calibration_text}")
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


KEYS = {b"\x1b[A": "up", b"\x1b[B": "down", b"\x1b[C": "right", b"\x1b[D": "left", b"+": "+", b"=": "+",
        b"-": "-", b"\r": "enter", b"\n": "enter", b"q": "q", b"Q": "q", b"y": "y", b"Y": "y", b"n": "n",
        b"N": "n", b"\x03": "q"}


@contextmanager
def raw_keys(fd: int):
    """The terminal at fd one key at a time, no echo (restored afterwards); yields read(timeout) -> key name
    or None (nothing pressed: the wizard's keepalive). A pipe is read as it is."""
    old = termios.tcgetattr(fd) if os.isatty(fd) else None
    if old is not None:
        tty.setcbreak(fd)
    buf = bytearray()

    def read(timeout: float):
        end = time.monotonic() + timeout
        while True:
            for seq, name in KEYS.items():
                if buf.startswith(seq):
                    del buf[:len(seq)]
                    return name
            if buf and not (buf[:1] == b"\x1b" and len(buf) < 3):
                del buf[:1]   # a key the wizard does not use
                continue
            left = end - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                return None
            data = os.read(fd, 16)
            if not data:
                raise EOFError("the terminal closed")
            buf.extend(data)

    try:
        yield read
    finally:
        if old is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)


def calibrate(args, servos_path: Path) -> int:
    """The terminal wizard (calibration.Wizard): 0 when servos.yaml was written, 1 when quit."""
    geometry = load_geometry()
    start = load_servos(servos_path)
    with Bridge(args.port, args.baud, args.timeout, args.retries, calibration=start, check_limits=False) as b:
        print(f"calibration in force on the chip: {b.info.calibration_text}", flush=True)
        dev = C.ChipDevice(b, geometry)
        with raw_keys(sys.stdin.fileno()) as read:
            w = C.Wizard(start, geometry, dev, servos_path)
            shown = None
            while w.phase not in ("done", "quit"):
                text = (w.message + "\n" if w.message else "") + w.prompt()
                if text != shown:
                    print(text, flush=True)
                    shown = text
                try:
                    k = read(C.KEEPALIVE_S)
                except (KeyboardInterrupt, EOFError):
                    k = "q"
                if k is None:
                    w.keepalive()
                    continue
                w.key(k)
                if args.yes and w.phase == "pose":
                    print(w.prompt(), flush=True)
                    w.key("y")
        print(w.message, flush=True)
    return 0 if w.phase == "done" else 1


@pipe_safe
def main(argv=None) -> int:
    try:
        cap = load_geometry().max_keyframes
    except ConfigError as e:
        print(f"watschel-bridge: error: {e}", file=sys.stderr)
        return 2
    ap = parser(cap)
    args = ap.parse_args(argv)
    if args.command == "upload" and not args.gait:
        ap.error("upload needs --gait")
    if args.command == "play" and not args.gait and args.seq_id is None:
        ap.error("play needs --gait (upload and play) or --seq-id (the stored sequence)")
    try:
        seq = load_sequence(args, cap) if args.gait and args.command in ("upload", "play") else None
    except SequenceError as e:   # too many keyframes: a bad number, before anything was built
        ap.error(str(e))
    except ValueError as e:      # GaitError: file, key and reason
        print(f"watschel-bridge: {e}", file=sys.stderr)
        return 1
    servos_path = None
    if args.command == "calibrate":
        servos_path = Path(args.servos) if args.servos else config_dir() / SERVOS_FILE
        try:
            load_servos(servos_path)
        except ConfigError as e:
            ap.error(f"argument --servos: {e}")
    try:
        if args.command == "calibrate":
            return calibrate(args, servos_path)
        run(args, seq)
    except (PortInUseError, VersionError) as e:
        print(f"watschel-bridge: {e}", file=sys.stderr)
        return 2
    except (BridgeError, C.CalibrationError) as e:
        print(f"watschel-bridge: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
