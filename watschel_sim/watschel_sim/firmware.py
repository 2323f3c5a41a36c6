"""Firmware in the loop: the real firmware ELF on an emulated ATmega328P, in lockstep with the twin.

    lock = Lockstep(load_servos(), timestep=0.001)   # firmware/build/watschel.elf on libwatschel_fil.so
    lock.power_on(hold=[1350, 1700, 1700, 1250])     # boots, then holds those pulses
    lock.play(seq)                                   # UPLOAD + PLAY: the bridge's bytes (watschel_core.protocol)
    lock.begin()                                     # sim t = 0 at the start of PLAY's first frame
    us = lock.step()                                 # one physics step of CPU cycles; latest pulse per servo (µs)

The chip (firmware/sim/fil.c, built by `make -C firmware fil`) runs exactly F_CPU x timestep cycles
per physics step (16000 per 1 ms), cycle-exact, in C; Python pays one ctypes call per step. The
sequence reaches it through UART0 as the same frames the bridge sends (UPLOAD chunks, PLAY; one
request at a time, each answered before the next goes out), at the UART's real byte rate. The servo
pulses are measured on D8-D11 (PB0-PB3, JOINT_NAMES order) from rising to falling edge. `hooks` are
called once per chip step before the chip runs it, with the Lockstep: the place for peripherals
that the twin's state feeds (an IMU on TWI).

Clock alignment: until `begin()` (the first physics step) the chip runs alone: power-on, boot, and
the requests sent meanwhile take CPU time but no physics time (the robot is switched on and loaded
before it is put down). `begin()` runs to the first rising edge of D8 of the frame the last PLAY
starts at (or of the next frame), and that cycle is sim t = 0: servo frame n of the playback starts
at n x 20 ms of sim time, as in watschel_core.frames (F2).

Hand-over (`handover`), which pulse the servo gets in the physics step from t:
- "frame" (default): the pulse of the frame playing at t, measured on the pin, from the frame's start
  on: the servo timing of the Python path (targets="frames"). A pulse is measured only at its falling
  edge (D11's up to 7.1 ms into the frame), so the chip runs one frame (`lead` steps) ahead of the
  physics; a peripheral hook then sees the twin's state that much late.
- "edge": the latest pulse whose falling edge came before t: strictly causal, the chip at the
  physics' time (lead 0); each servo then acts on a frame's pulse 1 to 7 ms after the frame's start.
"""
from __future__ import annotations

import ctypes
import os
from collections import deque
from pathlib import Path

import numpy as np

from watschel_core import protocol as P
from watschel_core.config import ServoCalibration
from watschel_core.frames import frame_ms, wire_keyframes
from watschel_core.share import REPO_ROOT

F_CPU = 16_000_000
PINS = 4                      # D8-D11 = PB0-PB3, JOINT_NAMES order
FIRST_PIN = 8
MAKE_TARGET = "make -C firmware fil"
BUILD_ENV = "WATSCHEL_FIRMWARE_BUILD"   # folder holding watschel.elf and libwatschel_fil.so
BOOT_LIMIT_S = 5.0            # s of chip time a request may take before the chip alone (no physics)
HOLD_ID = 1                   # sequence ids: the held pose, then 2, 3, ... for sequences
ALL = 2**64 - 1               # "before" no cycle: the latest pulse of all
HANDOVERS = ("frame", "edge")


class FirmwareMissing(FileNotFoundError):
    """The firmware ELF or the lockstep library is not built: the message names the make target."""


class FirmwareError(RuntimeError):
    """The emulated firmware refused a request (NAK), did not answer, or crashed."""


def build_dir() -> Path:
    return Path(os.environ.get(BUILD_ENV) or REPO_ROOT / "firmware" / "build")


def firmware_files(elf=None, lib=None) -> tuple[Path, Path]:
    """(ELF, library) paths; FirmwareMissing (one line naming the make target) if either is absent."""
    d = build_dir()
    elf = Path(elf) if elf else d / "watschel.elf"
    lib = Path(lib) if lib else d / "libwatschel_fil.so"
    for what, p in (("firmware ELF", elf), ("lockstep library", lib)):
        if not p.is_file():
            raise FirmwareMissing(f"{what} {p} not found: run `{MAKE_TARGET}` (needs gcc-avr and libsimavr-dev)")
    return elf, lib


_U8P = ctypes.POINTER(ctypes.c_uint8)
_U32P = ctypes.POINTER(ctypes.c_uint32)
_U64P = ctypes.POINTER(ctypes.c_uint64)
_SIGNATURES = {
    "fil_open": (ctypes.c_void_p, [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t]),
    "fil_close": (None, [ctypes.c_void_p]),
    "fil_power_on": (None, [ctypes.c_void_p]),
    "fil_cycle": (ctypes.c_uint64, [ctypes.c_void_p]),
    "fil_write": (ctypes.c_size_t, [ctypes.c_void_p, _U8P, ctypes.c_size_t]),
    "fil_read": (ctypes.c_size_t, [ctypes.c_void_p, _U8P, ctypes.c_size_t]),
    "fil_run_to": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint64]),
    "fil_run_until_rise": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint64, ctypes.c_uint64]),
    "fil_rise_cycle": (ctypes.c_uint64, [ctypes.c_void_p, ctypes.c_int]),
    "fil_step": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint64, ctypes.c_uint64, _U32P]),
    "fil_latest_before": (None, [ctypes.c_void_p, ctypes.c_uint64, _U32P]),
    "fil_latest": (None, [ctypes.c_void_p, _U32P, _U64P, _U64P]),
    "fil_pulses": (ctypes.c_size_t, [ctypes.c_void_p, ctypes.c_int, _U64P, _U32P, ctypes.c_size_t]),
    "fil_pulses_lost": (ctypes.c_uint64, [ctypes.c_void_p, ctypes.c_int]),
}
_libs: dict = {}


def _load(lib: Path):
    key = str(lib.resolve())
    if key not in _libs:
        so = ctypes.CDLL(key)
        for name, (res, args) in _SIGNATURES.items():
            fn = getattr(so, name)
            fn.restype, fn.argtypes = res, args
        _libs[key] = so
    return _libs[key]


class Chip:
    """The emulated ATmega328P running the ELF (libwatschel_fil.so): cycles, UART bytes, servo pulses."""

    def __init__(self, elf=None, lib=None):
        self.elf, self.lib_path = firmware_files(elf, lib)
        self._lib = _load(self.lib_path)
        err = ctypes.create_string_buffer(256)
        self._h = self._lib.fil_open(str(self.elf).encode(), err, len(err))
        if not self._h:
            raise FirmwareError(f"lockstep library: {err.value.decode()}")
        self._w = np.zeros(PINS, np.uint32)
        self._wp = self._w.ctypes.data_as(_U32P)
        self._buf = (ctypes.c_uint8 * 4096)()

    def close(self) -> None:
        if getattr(self, "_h", None):
            self._lib.fil_close(self._h)
            self._h = None

    def __del__(self):
        self.close()

    def power_on(self) -> None:
        self._lib.fil_power_on(self._h)

    @property
    def cycle(self) -> int:
        return int(self._lib.fil_cycle(self._h))

    def write(self, data: bytes) -> None:
        buf = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
        if self._lib.fil_write(self._h, buf, len(data)) != len(data):
            raise FirmwareError("the UART input queue is full")

    def read(self) -> bytes:
        out = b""
        while True:
            n = self._lib.fil_read(self._h, self._buf, len(self._buf))
            out += bytes(self._buf[:n])
            if n < len(self._buf):
                return out

    def _ok(self, r: int) -> int:
        if r < 0:
            raise FirmwareError(f"the emulated firmware crashed or stopped at cycle {self.cycle}")
        return r

    def run_to(self, cycle: int) -> None:
        self._ok(self._lib.fil_run_to(self._h, cycle))

    def step(self, cycle: int, before: int = ALL) -> np.ndarray:
        """Run to `cycle`; per servo pin the latest completed pulse that rose before cycle `before`, in
        cycles (0: none). A view, overwritten by the next call."""
        self._ok(self._lib.fil_step(self._h, cycle, before, self._wp))
        return self._w

    def latest_before(self, before: int = ALL) -> np.ndarray:
        """Per servo pin the width (cycles) of the latest completed pulse that rose before `before`. A view."""
        self._lib.fil_latest_before(self._h, before, self._wp)
        return self._w

    def run_until_rise(self, pin: int, count: int, max_cycle: int) -> int | None:
        """Run until servo pin `pin` (0-3) rose `count` times since power-on; that edge's cycle, or None."""
        if not self._ok(self._lib.fil_run_until_rise(self._h, pin, count, max_cycle)):
            return None
        return int(self._lib.fil_rise_cycle(self._h, pin))

    def latest(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(width cycles, rise cycle, pulses completed), each (4,), of the latest completed pulse per pin."""
        w, r, c = np.zeros(PINS, np.uint32), np.zeros(PINS, np.uint64), np.zeros(PINS, np.uint64)
        self._lib.fil_latest(self._h, w.ctypes.data_as(_U32P), r.ctypes.data_as(_U64P), c.ctypes.data_as(_U64P))
        return w, r, c

    def pulses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Drain the pulse log: per pin (rise cycles (M,) uint64, widths (M,) cycles uint32), oldest first."""
        out = []
        for pin in range(PINS):
            if self._lib.fil_pulses_lost(self._h, pin):
                raise FirmwareError(f"pulse log of D{FIRST_PIN + pin} overflowed: drain it more often")
            rises, widths = [], []
            while True:
                r, w = np.zeros(1024, np.uint64), np.zeros(1024, np.uint32)
                n = self._lib.fil_pulses(self._h, pin, r.ctypes.data_as(_U64P), w.ctypes.data_as(_U32P), 1024)
                rises.append(r[:n])
                widths.append(w[:n])
                if n < 1024:
                    break
            out.append((np.concatenate(rises), np.concatenate(widths)))
        return out


class Lockstep:
    """The chip, its UART requests and its servo pulses, stepped with the physics (module docstring).

    calibration: the pulse <-> angle map (config/servos.yaml; its frame period is the firmware's).
    timestep: the physics step (s); F_CPU x timestep must be a whole number of cycles.
    hooks: callables hook(lockstep) run before the chip runs each step (peripherals fed by the twin).
    """

    def __init__(self, calibration: ServoCalibration, timestep: float, elf=None, lib=None):
        cps = F_CPU * float(timestep)
        if cps < 1 or abs(cps - round(cps)) > 1e-6:
            raise ValueError(f"timestep {timestep} s is not a whole number of {F_CPU} Hz CPU cycles")
        self.calibration = calibration
        self.cycles_per_step = int(round(cps))
        self.frame_cycles = frame_ms(calibration) * F_CPU // 1000
        self.frame_steps = self.frame_cycles // self.cycles_per_step
        self.chip = Chip(elf, lib)
        self.hooks: list = []
        self.handover = "frame"
        self.decoder = P.FrameDecoder()
        self.power_on()

    # ------------------------------------------------------------------ power and clock
    def power_on(self, hold=None) -> None:
        """Start the chip again (RAM lost: nothing stored, home pose); with `hold` (4,) µs, it then holds
        those pulses (a one-keyframe sequence played at once). The chip alone: no physics time passes."""
        self.chip.power_on()
        self.decoder = P.FrameDecoder()
        self._queue: deque = deque()     # (msg type, payload, on_reply) not yet sent
        self._inflight = None            # (tag, msg type, on_reply, frame bytes) sent, reply not yet seen
        self._tag = 0
        self._next_id = HOLD_ID
        self.origin = None               # chip cycle at sim t = 0 (begin())
        self.steps = 0                   # physics steps since begin()
        self.lead = 0                    # steps the chip runs ahead of the physics (handover)
        self.play_frame = None           # frame (since boot) at which the last PLAY starts
        self.last_play = None            # its ACK: (start frame, duration ms)
        self.latest_us = np.zeros(PINS)  # latest completed pulse per servo, µs
        self._rises = [[] for _ in range(PINS)]
        self._widths = [[] for _ in range(PINS)]
        if hold is not None:
            self.hold(hold)

    def begin(self) -> None:
        """Fix sim t = 0: the chip runs alone to the start of the last PLAY's first frame (or the next
        frame), then `lead` steps on (handover "frame": one frame)."""
        if self.origin is not None:
            return
        if self.handover not in HANDOVERS:
            raise ValueError(f"handover must be one of {list(HANDOVERS)}, got {self.handover!r}")
        self.settle()
        _, _, count = self.chip.latest()
        frame = self.play_frame if self.play_frame is not None else 0
        have = int(count[0])   # frames whose D8 pulse completed (frame k's pulse: the (k+1)-th)
        want = max(frame, have) + 1
        limit = self.chip.cycle + (want - have + 2) * self.frame_cycles
        c = self.chip.run_until_rise(0, want, limit)
        if c is None:
            raise FirmwareError(f"no servo frame began on D{FIRST_PIN} within {limit} cycles")
        self.origin, self.steps = c, 0
        self.origin_frame = want - 1
        self.lead = self.frame_steps if self.handover == "frame" else 0
        for k in range(1, self.lead + 1):
            for hook in self.hooks:
                hook(self)
            self.chip.run_to(self.origin + k * self.cycles_per_step)
        self.latest_us = self.chip.latest_before(self._before()) / (F_CPU / 1e6)
        self._check_latest()

    def frame_of(self, cycle) -> np.ndarray:
        """Playback frame index (0 at sim t = 0) of chip cycles within it."""
        return (np.asarray(cycle, dtype=np.int64) - self.origin) // self.frame_cycles

    @property
    def time(self) -> float:
        """Sim time (s) of the physics: steps x timestep since begin() (the chip is `lead` steps on)."""
        return self.steps * self.cycles_per_step / F_CPU

    def _before(self) -> int:
        """The hand-over's cycle limit for the physics step now: pulses rising before it count."""
        if self.handover == "edge":
            return ALL
        frame = self.steps * self.cycles_per_step // self.frame_cycles   # (F2) the frame playing now
        return self.origin + (frame + 1) * self.frame_cycles

    def _check_latest(self) -> None:
        if not np.all(self.latest_us > 0):
            raise FirmwareError(f"no servo pulse measured on D{FIRST_PIN}-D{FIRST_PIN + PINS - 1} by cycle "
                                f"{self.chip.cycle}")

    # ------------------------------------------------------------------ requests
    def _send_next(self) -> None:
        if self._inflight is not None or not self._queue:
            return
        msg, payload, on_reply = self._queue.popleft()
        self._tag = self._tag % 255 + 1
        data = P.encode_frame(msg, self._tag, payload)
        self._inflight = (self._tag, msg, on_reply, data)
        self.chip.write(data)

    def _receive(self) -> None:
        data = self.chip.read()
        if not data:
            return
        for f in self.decoder.feed(data):
            if self._inflight is None or f.tag != self._inflight[0]:
                continue   # a reply to nothing asked: dropped, as the bridge drops stale tags
            _, msg, on_reply, _ = self._inflight
            self._inflight = None
            if f.type == P.Msg.NAK:
                raise FirmwareError(f"the emulated firmware refused: {P.Nak.decode(f.payload).reason}")
            if on_reply is not None:
                on_reply(f)
            self._send_next()

    def request(self, msg: int, payload: bytes = b"", on_reply=None) -> None:
        """Queue one request; it is sent after every earlier one was answered (NAK: FirmwareError)."""
        self._queue.append((int(msg), bytes(payload), on_reply))
        self._send_next()

    @property
    def busy(self) -> bool:
        """A request is queued or waits for its reply."""
        return self._inflight is not None or bool(self._queue)

    def settle(self) -> None:
        """Before begin(): run the chip alone until every request was answered."""
        if self.origin is not None:
            raise RuntimeError("settle() runs the chip without the physics: only before begin()")
        limit = self.chip.cycle + int(BOOT_LIMIT_S * F_CPU)
        while self.busy:
            if self.chip.cycle >= limit:
                what = P.Msg(self._inflight[1]).name if self._inflight else "a queued request"
                raise FirmwareError(f"the emulated firmware did not answer {what} within {BOOT_LIMIT_S:g} s")
            self.chip.run_to(self.chip.cycle + 1600)   # 0.1 ms
            self._receive()

    def play(self, seq, repeat: int = 1) -> int:
        """UPLOAD `seq` (its wire keyframes, F1) and PLAY it: the bridge's frames. Returns the sequence id.

        Before begin() the chip takes them at once (settle); afterwards they go out during the steps,
        and the playback starts at the frame the PLAY's ACK names (last_play)."""
        t, p = wire_keyframes(seq, self.calibration)   # (F1), the bridge's to_wire
        return self._play_wire(t, p, repeat)

    def hold(self, pulses) -> int:
        """Hold pulses (4,) µs from the next PLAY frame on: a one-keyframe sequence at t = 0 (F6)."""
        return self._play_wire(np.zeros(1, np.int64), np.asarray(pulses, dtype=np.int64).reshape(1, PINS))

    def _play_wire(self, times_ms, pulses, repeat: int = 1) -> int:
        seq_id = self._next_id
        self._next_id = self._next_id % 0xFFFF + 1
        for payload in P.upload_payloads(seq_id, times_ms, pulses, P.MAX_CHUNK):
            self.request(P.Msg.UPLOAD, payload)

        def played(f):
            start, duration = np.frombuffer(f.payload[1:9], dtype="<u4")
            self.play_frame, self.last_play = int(start), (int(start), int(duration))

        self.request(P.Msg.PLAY, P.encode_play(seq_id, repeat), played)
        if self.origin is None:
            self.settle()
        return seq_id

    # ------------------------------------------------------------------ stepping
    def step(self) -> np.ndarray:
        """One physics step: hooks, then the chip runs one step's cycles; returns the pulse per servo (µs,
        (4,)) it hands over for the next physics step (`latest_us`, see `handover`)."""
        for hook in self.hooks:
            hook(self)
        self.steps += 1
        w = self.chip.step(self.origin + (self.steps + self.lead) * self.cycles_per_step, self._before())
        if self._queue or self._inflight is not None:
            self._receive()
        self.latest_us = w / (F_CPU / 1e6)
        return self.latest_us

    def drain(self) -> None:
        """Move the chip's pulse log into this Lockstep's record (call at least every 4096 frames)."""
        for pin, (r, w) in enumerate(self.chip.pulses()):
            self._rises[pin].append(r)
            self._widths[pin].append(w)

    def frame_pulses(self) -> tuple[np.ndarray, np.ndarray]:
        """The pulses measured since power-on, per playback frame: (frames (F,) int64, 0 at sim t = 0,
        negative before; widths (F, 4) µs float). Only frames whose four pulses completed."""
        self.drain()
        frames, widths = None, []
        for pin in range(PINS):
            r = np.concatenate(self._rises[pin]).astype(np.int64)
            w = np.concatenate(self._widths[pin]) / (F_CPU / 1e6)
            f = self.frame_of(r)
            if frames is None:
                frames = f
            n = min(len(frames), len(f))
            if n and not np.array_equal(frames[:n], f[:n]):
                raise FirmwareError(f"D{FIRST_PIN + pin}: its pulses are not one per frame beside D{FIRST_PIN}'s")
            widths.append(w)
        n = min(len(w) for w in widths)
        return frames[:n], np.stack([w[:n] for w in widths], axis=1)
