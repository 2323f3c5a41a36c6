"""Bridge: a KeyframeSequence to the Watschel firmware over a serial port (pyserial).

    with Bridge("/dev/ttyUSB0") as b:          # opens, waits out the Nano's auto-reset, HELLO -> INFO
        seq_id = b.upload(seq)                 # windowed chunks, each ACKed, retried on loss
        b.play(seq_id, repeat=4)

Radians become integer µs through config/servos.yaml (watschel_core.config.ServoCalibration);
times become integer ms. Everything that can be checked before sending is checked here.
"""
from __future__ import annotations

import errno
import itertools
import secrets
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import serial

from watschel_core import protocol as P
from watschel_core.config import load_servos
from watschel_core.frames import wire_times
from watschel_core.numbers import number

# Accepted ranges of the link settings (watschel_core.numbers.number() keywords), for the Bridge, the
# CLI options and the node parameters alike.
BAUD = {"low": 1, "high": 921600}
TIMEOUT = {"low": 0, "low_open": True, "high": 60, "unit": "s"}     # per request
RETRIES = {"low": 0, "high": 100}
RESET_WAIT = {"low": 0, "high": 10, "unit": "s"}
DEFAULT_TIMEOUT = 0.5     # s per request
DEFAULT_RETRIES = 3
# Opening the USB port of a Nano/Uno resets it (DTR through a 100 nF capacitor to RESET) and its
# bootloader listens for avrdude before it starts the firmware (measured on the emulated chip:
# docs/robot.md); what the host sends meanwhile goes to the bootloader. 0 for a port that does not
# reset the chip (the emulator without --reset-on-open, a board with the auto-reset cut).
DEFAULT_RESET_WAIT = 2.0  # s
HOST_PACKAGE = "watschel_servo_bridge"


class BridgeError(Exception):
    """Base of every bridge failure."""


class PortError(BridgeError):
    """The serial port is missing, cannot be opened, or went away."""


class PortInUseError(PortError):
    """Another program holds the port (it is opened exclusively: two clients would mix their frames)."""


class VersionError(BridgeError):
    """The firmware speaks another protocol version than this host; the message names both and what to do."""

    def __init__(self, message: str, chip_protocol: int, chip_firmware: tuple | None):
        super().__init__(message)
        self.chip_protocol, self.chip_firmware = chip_protocol, chip_firmware


class NoAnswerError(BridgeError):
    """The firmware did not answer within the timeout, after every retry."""


class NakError(BridgeError):
    """The firmware refused a request; .nak holds the code, .reason the text."""

    def __init__(self, nak: P.Nak):
        self.nak = nak
        self.code = nak.code
        super().__init__(nak.reason)


class CapacityError(BridgeError):
    """The sequence has more keyframes than the firmware can store (checked before sending)."""


class SequenceRejected(BridgeError):
    """The sequence cannot be sent as it is: a pulse past a hard limit, or times the firmware cannot hold."""


@dataclass(frozen=True)
class WireSequence:
    """A sequence in the firmware's units: times (N,) in ms, pulses (N, 4) in µs."""

    times_ms: np.ndarray
    pulses: np.ndarray


@dataclass(frozen=True)
class PlayAck:
    seq_id: int
    start_frame: int     # the servo frame (since boot) at which t = 0
    duration_ms: int


def to_wire(seq, calibration=None, info: P.Info | None = None) -> WireSequence:
    """KeyframeSequence -> WireSequence; SequenceRejected/CapacityError name the keyframe and joint."""
    if calibration is None:
        calibration = load_servos()
    times = np.asarray(seq.times, dtype=float)
    n = len(times)
    if n == 0:
        raise SequenceRejected("sequence has no keyframes")
    if info is not None and n > info.capacity:
        raise CapacityError(f"sequence has {n} keyframes; the firmware stores at most {info.capacity}")
    if not np.all(np.isfinite(times)) or times[0] < 0:
        raise SequenceRejected("keyframe times must be finite and >= 0")
    t_ms = wire_times(times)
    steps = np.diff(np.concatenate([[0], t_ms]))
    bad = np.flatnonzero((steps <= 0)[1:]) + 1 if n > 1 else []
    if len(bad):
        k = int(bad[0])
        raise SequenceRejected(f"keyframe {k}: {times[k]} s is not 1 ms after keyframe {k - 1} "
                               f"({times[k - 1]} s); the firmware keeps times in whole ms")
    if np.any(steps > P.MAX_DT_MS):
        k = int(np.argmax(steps > P.MAX_DT_MS))
        raise SequenceRejected(f"keyframe {k}: {steps[k]} ms after the previous one; at most {P.MAX_DT_MS} ms")
    try:
        pulses = calibration.to_pulse(np.asarray(seq.positions, dtype=float))
    except ValueError as e:
        raise SequenceRejected(str(e)) from None
    if info is not None:
        lo, hi = np.array(info.pulse_min), np.array(info.pulse_max)
        out = (pulses < lo) | (pulses > hi)
        if out.any():
            k, j = (int(v) for v in np.argwhere(out)[0])
            raise SequenceRejected(f"keyframe {k}: pulse {pulses[k, j]} us of servo {j} is outside the "
                                   f"firmware's limits [{lo[j]}, {hi[j]}] us")
    return WireSequence(t_ms, pulses)


class Bridge:
    """One serial connection to the firmware. Not thread-safe: one caller at a time."""

    def __init__(self, port: str, baud: int = P.BAUD, timeout: float = DEFAULT_TIMEOUT, retries: int = DEFAULT_RETRIES,
                 calibration=None, window: int = 4, check_limits: bool = True,
                 reset_wait: float = DEFAULT_RESET_WAIT):
        """reset_wait: s that open() stays silent after opening the port, while the board's auto-reset
        and bootloader run; then it drains what came meanwhile and handshakes (HELLO, with retries).
        Bad numbers raise ValueError naming the argument and its range (BAUD, TIMEOUT, RETRIES, RESET_WAIT)."""
        self.port = port
        self.baud = number(baud, "baud", integer=True, **BAUD)
        self.timeout = number(timeout, "timeout", **TIMEOUT)
        self.retries = number(retries, "retries", integer=True, **RETRIES)
        self.window = number(window, "window", integer=True, low=1, high=16)
        self.reset_wait = number(reset_wait, "reset_wait", **RESET_WAIT)
        self.calibration = calibration
        self.check_limits = check_limits
        self.ser = None
        self.info: P.Info | None = None
        self.decoder = P.FrameDecoder()
        self._tags = itertools.cycle(range(1, 256))
        self._last_id = 0
        self._pending: list = []
        self.bytes_sent = 0
        self.bytes_received = 0
        self.resends = 0
        self.boot_noise = 0       # bytes drained after the reset wait

    # --- connection ---
    def open(self) -> P.Info:
        """Open the port exclusively (PortInUseError if another program has it), wait `reset_wait` s
        for the board's auto-reset, drain the bytes that came meanwhile, handshake (VersionError if
        the firmware speaks another protocol)."""
        self.open_port()
        time.sleep(self.reset_wait)
        try:
            return self.handshake()
        except BridgeError:
            self.close()
            raise

    def open_port(self) -> None:
        """Only open the port (this resets a Nano: handshake() after `reset_wait`)."""
        try:
            self.ser = serial.Serial(self.port, self.baud, timeout=self.timeout, write_timeout=5 * self.timeout,
                                     exclusive=True)
        except (serial.SerialException, OSError) as e:
            if getattr(e, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in str(e):
                raise PortInUseError(f"port {self.port} is in use by another program (a servo_bridge_node or "
                                     f"another watschel-bridge)") from None
            raise PortError(f"cannot open serial port {self.port}: {e}") from None

    def drain(self) -> int:
        """Drop what arrived since the port opened (bootloader replies, line noise); returns the bytes dropped."""
        n = 0
        try:
            while self.ser.in_waiting:
                n += len(self.ser.read(self.ser.in_waiting))
            self.ser.reset_input_buffer()
        except (serial.SerialException, OSError, TypeError) as e:
            raise PortError(f"serial port {self.port} failed on read: {e}") from None
        self.boot_noise += n
        self.decoder = P.FrameDecoder()
        return n

    def handshake(self) -> P.Info:
        """Drain, HELLO -> INFO (retried), and check the firmware: protocol version, servo count, limits.
        The port stays open on failure (open() closes it)."""
        self.drain()
        try:
            info = self.hello()
        except NakError as e:
            if e.code != P.Err.BAD_VERSION:
                raise
            chip = e.nak.extra   # the version the chip speaks
            raise self._version_error(chip, self._firmware_version(chip)) from None
        self._check_info(info)
        self.info = info
        return info

    def _firmware_version(self, version: int) -> tuple | None:
        """(major, minor) of a firmware that speaks protocol `version`: HELLO in its version; every
        version's INFO begins with firmware major, minor, protocol. None if it does not answer so."""
        self._pending = []
        tag = self._send(P.Msg.HELLO, version=version)
        f = self._receive({tag}, time.monotonic() + self.timeout)
        if f is None or f.type != P.Msg.INFO or len(f.payload) < 3 or f.payload[2] != version:
            return None
        return f.payload[0], f.payload[1]

    def _version_error(self, chip: int, firmware: tuple | None) -> VersionError:
        fw = f"firmware {firmware[0]}.{firmware[1]}" if firmware else "the firmware"
        todo = (f"flash this checkout's firmware (make -C firmware flash PORT={self.port}) or update the host "
                f"package to one that speaks protocol {chip}")
        if chip > P.PROTOCOL_VERSION:   # the chip is newer: the host is the one to update first
            todo = (f"update the host package (git pull && make install) or flash this checkout's firmware "
                    f"(make -C firmware flash PORT={self.port})")
        return VersionError(f"{fw} on {self.port} speaks protocol {chip}, this host ({HOST_PACKAGE}) speaks "
                            f"protocol {P.PROTOCOL_VERSION}: {todo}", chip, firmware)

    def _check_info(self, info: P.Info) -> None:
        if info.protocol != P.PROTOCOL_VERSION:
            raise self._version_error(info.protocol, info.fw_version)
        if info.servo_count != P.SERVO_COUNT:
            raise BridgeError(f"firmware {info.fw_version[0]}.{info.fw_version[1]} drives {info.servo_count} "
                              f"servos; this bridge drives {P.SERVO_COUNT}")
        if self.check_limits:
            cal = self._calibration()
            if (tuple(int(v) for v in cal.pulse_min) != info.pulse_min
                    or tuple(int(v) for v in cal.pulse_max) != info.pulse_max):
                self.close()
                raise BridgeError(f"firmware pulse limits {info.pulse_min}..{info.pulse_max} (calibration: "
                                  f"{info.calibration_text}) differ from {cal.source} "
                                  f"{tuple(int(v) for v in cal.pulse_min)}..{tuple(int(v) for v in cal.pulse_max)}: "
                                  f"calibrate (watschel-bridge calibrate), or rebuild and flash the firmware "
                                  f"(make -C firmware flash PORT={self.port})")

    def close(self) -> None:
        if self.ser is not None:
            try:
                self.ser.close()
            except (serial.SerialException, OSError):
                pass
            self.ser = None

    def __enter__(self) -> "Bridge":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _calibration(self):
        if self.calibration is None:
            self.calibration = load_servos()
        return self.calibration

    # --- frames ---
    def _send(self, msg_type: int, payload: bytes = b"", version: int = P.PROTOCOL_VERSION) -> int:
        if self.ser is None:
            raise PortError(f"serial port {self.port} is not open")
        tag = next(self._tags)
        data = P.encode_frame(msg_type, tag, payload, version)
        try:
            self.ser.write(data)
        except (serial.SerialException, OSError) as e:
            raise PortError(f"serial port {self.port} failed on write: {e}") from None
        self.bytes_sent += len(data)
        return tag

    def _receive(self, tags, deadline: float) -> P.Frame | None:
        """The next reply whose tag is in `tags` (others are stale and dropped), or None at the deadline."""
        while True:
            while self._pending:
                f = self._pending.pop(0)
                if f.tag in tags:
                    return f
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                self.ser.timeout = remaining
                data = self.ser.read(1)
                if data and self.ser.in_waiting:
                    data += self.ser.read(self.ser.in_waiting)
            except (serial.SerialException, OSError, TypeError) as e:
                raise PortError(f"serial port {self.port} failed on read: {e}") from None
            self.bytes_received += len(data)
            self._pending.extend(self.decoder.feed(data))

    def request(self, msg_type: int, payload: bytes = b"", timeout: float | None = None) -> P.Frame:
        """Send, wait for the reply with the same tag; resend on silence. NAK -> NakError."""
        self._pending = []
        for attempt in range(self.retries + 1):
            tag = self._send(msg_type, payload)
            f = self._receive({tag}, time.monotonic() + (timeout or self.timeout))
            if f is None:
                if attempt < self.retries:
                    self.resends += 1
                continue
            if f.type == P.Msg.NAK:
                raise NakError(P.Nak.decode(f.payload))
            return f
        raise NoAnswerError(f"no answer to {P.Msg(msg_type).name} on {self.port} after "
                            f"{self.retries + 1} tries of {timeout or self.timeout} s")

    # --- requests ---
    def hello(self) -> P.Info:
        f = self.request(P.Msg.HELLO)
        if f.type != P.Msg.INFO:
            raise BridgeError(f"HELLO answered with message 0x{f.type:02x}, expected INFO")
        return P.Info.decode(f.payload)

    def status(self) -> P.Status:
        f = self.request(P.Msg.STATUS)
        if f.type != P.Msg.STATUS_REPLY:
            raise BridgeError(f"STATUS answered with message 0x{f.type:02x}")
        return P.Status.decode(f.payload)

    def play(self, seq_id: int, repeat: int = 1) -> PlayAck:
        f = self._ack(self.request(P.Msg.PLAY, P.encode_play(seq_id, repeat)), P.Msg.PLAY, P.ACK_PLAY_LEN)
        start, duration = np.frombuffer(f[1:], dtype="<u4")
        return PlayAck(seq_id, int(start), int(duration))

    def stop(self) -> int:
        """Hold the current pose; returns the last servo frame of the movement."""
        f = self._ack(self.request(P.Msg.STOP), P.Msg.STOP, P.ACK_STOP_LEN)
        return int(np.frombuffer(f[1:], dtype="<u4")[0])

    def save(self, autoplay: bool = True, repeat: int = 0) -> int:
        """Store the sequence in EEPROM (plays at boot when autoplay); returns bytes written."""
        f = self._ack(self.request(P.Msg.SAVE, P.encode_save(autoplay, repeat), timeout=max(5.0, self.timeout)),
                      P.Msg.SAVE, P.ACK_SAVE_LEN)
        return int(f[1] | f[2] << 8)

    def erase(self) -> None:
        """Invalidate the EEPROM copy (no playback at boot)."""
        self._ack(self.request(P.Msg.SAVE, P.encode_save(erase=True), timeout=max(5.0, self.timeout)),
                  P.Msg.SAVE, P.ACK_SAVE_LEN)

    @staticmethod
    def _ack(f: P.Frame, req: int, n: int) -> bytes:
        if f.type != P.Msg.ACK or len(f.payload) != n or f.payload[0] != req:
            raise BridgeError(f"{P.Msg(req).name} answered with message 0x{f.type:02x} {f.payload.hex()}")
        return f.payload

    def new_id(self) -> int:
        """A sequence id for the next upload: random in 1..65535, never the previous one of this bridge.
        Two uploads rarely share an id (1 in 65535), and when they do the firmware still commits only
        the upload it took whole (the whole-sequence CRC is compared, docs/protocol.md)."""
        while True:
            i = 1 + secrets.randbelow(0xFFFF)
            if i != self._last_id:
                self._last_id = i
                return i

    def upload(self, seq, seq_id: int | None = None) -> int:
        """Upload a KeyframeSequence (or WireSequence); returns its id once the firmware committed it.

        Chunks go out `window` at a time; each is ACKed with the count the firmware holds. A lost or
        corrupted chunk (NAK BAD_INDEX or silence) restarts from what the firmware has, up to
        `retries` times. Refusals of the content (limits, times, capacity) raise NakError at once.
        The upload succeeds only when every chunk was ACKed (for this id) and the last ACK commits:
        a commit while an earlier chunk went unanswered starts the upload again from keyframe 0.
        """
        if self.info is None:
            raise PortError("bridge is not open")
        wire = seq if isinstance(seq, WireSequence) else to_wire(seq, self._calibration(), self.info)
        n = len(wire.times_ms)
        if n > self.info.capacity:
            raise CapacityError(f"sequence has {n} keyframes; the firmware stores at most {self.info.capacity}")
        if seq_id is None:
            seq_id = self.new_id()
        chunk = min(P.MAX_CHUNK, self.info.max_chunk)
        payloads = P.upload_payloads(seq_id, wire.times_ms, wire.pulses, chunk)
        return _Upload(self, seq_id, n, payloads, chunk).run()


class _Upload:
    """One windowed upload: chunks in flight, the ACKs seen, restarts (Bridge.upload)."""

    def __init__(self, bridge: Bridge, seq_id: int, n: int, payloads: list, chunk: int):
        self.b, self.seq_id, self.n, self.payloads, self.chunk = bridge, seq_id, n, payloads, chunk
        self.confirmed = self.next = self.failures = 0
        self.inflight: deque = deque()
        self.acked: set = set()      # chunks whose own ACK came

    def restart(self, at_keyframe: int, why: str) -> None:
        b = self.b
        self.failures += 1
        self.confirmed = at_keyframe
        if self.failures > b.retries:
            raise NoAnswerError(f"upload of sequence {self.seq_id} to {b.port} failed {self.failures} times "
                                f"(last: {why}); the firmware holds {self.confirmed} of {self.n} keyframes")
        b.resends += 1
        self.inflight.clear()
        self.next = at_keyframe // self.chunk
        if at_keyframe == 0:
            self.acked.clear()

    def run(self) -> int:
        b = self.b
        b._pending = []
        while True:
            while len(self.inflight) < b.window and self.next < len(self.payloads):
                self.inflight.append((b._send(P.Msg.UPLOAD, self.payloads[self.next]), self.next))
                self.next += 1
            f = b._receive({t for t, _ in self.inflight}, time.monotonic() + b.timeout)
            if f is None:
                self.restart(self.confirmed, "timeout")
                continue
            while self.inflight and self.inflight[0][0] != f.tag:
                self.inflight.popleft()   # their replies were lost
            _, k = self.inflight.popleft()
            if f.type == P.Msg.NAK:
                nak = P.Nak.decode(f.payload)
                if nak.code == P.Err.BAD_INDEX:
                    self.restart(nak.detail, nak.reason)
                    continue
                raise NakError(nak)
            p = b._ack(f, P.Msg.UPLOAD, P.ACK_UPLOAD_LEN)
            sid, received, committed = int(p[1] | p[2] << 8), int(p[3] | p[4] << 8), p[5]
            if sid != self.seq_id:
                raise BridgeError(f"UPLOAD of sequence {self.seq_id} answered for sequence {sid}")
            self.acked.add(k)
            self.confirmed = max(self.confirmed, received)
            if committed:
                if received == self.n and len(self.acked) == len(self.payloads):
                    return self.seq_id
                self.restart(0, f"commit of sequence {self.seq_id} while chunks "
                                f"{sorted(set(range(len(self.payloads))) - self.acked)} went unanswered")
