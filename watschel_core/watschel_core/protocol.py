"""The Watschel serial protocol (docs/protocol.md) in Python: frames, messages, CRC.

The same numbers as firmware/core/ws_protocol.h (tests/test_bridge_protocol.py checks that the two
agree). Pure Python, no serial port and no ROS: encoders return bytes, decoders take bytes.
"""
from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

SYNC0, SYNC1 = 0xA5, 0x5A
BAUD = 115200             # 8N1 (the 16 MHz chip: UBRR 16 with U2X, 117647 baud, +2.1 %)
PROTOCOL_VERSION = 3
HEADER_LEN = 6            # SYNC0 SYNC1 VER TYPE TAG LEN
CRC_LEN = 2
FRAME_OVERHEAD = HEADER_LEN + CRC_LEN
UPLOAD_HEADER_LEN = 9     # seq_id u16, total u16, first u16, count u8, seq_crc u16
KEYFRAME_WIRE_LEN = 12    # time_ms u32, 4 x pulse_us u16
MAX_CHUNK = 8
MAX_PAYLOAD = UPLOAD_HEADER_LEN + MAX_CHUNK * KEYFRAME_WIRE_LEN
RX_TIMEOUT_MS = 20
PLAY_LEN = 4              # seq_id u16, repeat u16
SAVE_LEN = 3              # flags u8, repeat u16
CAL_JOG_LEN = 3           # servo u8, pulse u16
CAL_STORE_LEN = 73        # flags u8, calibration record
CAL_READ_LEN = 1          # servo u8
INFO_LEN = 31
STATUS_LEN = 51
NAK_LEN = 5               # request u8, code u8, detail u16, extra u8
ACK_UPLOAD_LEN = 6        # request u8, seq_id u16, received u16, committed u8
ACK_PLAY_LEN = 9          # request u8, start_frame u32, duration_ms u32
ACK_STOP_LEN = 5          # request u8, frame u32
ACK_SAVE_LEN = 3          # request u8, bytes written u16
ACK_CAL_LEN = 6           # request u8 (CAL_ENTER/JOG/EXIT), calibrating u8, frame u32 (the first to show it)
ACK_CAL_STORE_LEN = 2     # request u8, calibration source u8
CAL_REPLY_LEN = 20        # servo u8, source u8, the servo's record
SERVO_COUNT = 4
MAX_DT_MS = 0xFFFF        # the firmware stores keyframe times as u16 ms steps

STATE_HOLDING = 0
STATE_PLAYING = 1
FLAG_SEQUENCE = 0x01
FLAG_STAGING = 0x02
FLAG_EEPROM = 0x04
FLAG_AUTOPLAY = 0x08
FLAG_BOOTED_EEPROM = 0x10
FLAG_CALIBRATING = 0x20   # calibration mode is active
FLAG_CAL_EEPROM = 0x40    # the calibration in force is the EEPROM's
FLAG_CAL_CORRUPT = 0x80   # the EEPROM's calibration is corrupt: the compiled default is in force
CAL_DEFAULT = 0           # INFO calibration source
CAL_EEPROM = 1
CAL_DEFAULT_CORRUPT = 2
CAL_SOURCE_NAMES = {CAL_DEFAULT: "default", CAL_EEPROM: "eeprom", CAL_DEFAULT_CORRUPT: "default (eeprom corrupt)"}
CAL_PULSE_LOW = 500       # µs: the widest hardware range (CAL_JOG, every pulse of a calibration)
CAL_PULSE_HIGH = 2500
CAL_RANGE_MAX = 1023      # µs: pulse_max - pulse_min (keyframes are stored as 10-bit offsets)
CAL_ANGLE_MAX = 3141593   # µrad: |angle_a|, |angle_b| <= pi
CAL_TIMEOUT_MS = 5000     # calibration mode ends this long after the last CAL_ENTER / CAL_JOG
CAL_SERVO_LEN = 18        # pulse_min, pulse_max, home, pulse_a, pulse_b u16; angle_a, angle_b i32 µrad
CAL_RECORD_LEN = 72       # 4 x CAL_SERVO_LEN
CAL_STORE_DEFAULT = 0x01  # CAL_STORE flag: erase the EEPROM's record (the compiled default again)
CALF_PULSE_MIN = 1        # NAK BAD_CALIBRATION detail: the field refused (extra: the servo)
CALF_PULSE_MAX = 2
CALF_RANGE = 3
CALF_HOME = 4
CALF_PULSE_A = 5
CALF_PULSE_B = 6
CALF_POINTS = 7
CALF_ANGLE = 8
CAL_FIELD_TEXT = {
    CALF_PULSE_MIN: f"pulse_min below {CAL_PULSE_LOW} us",
    CALF_PULSE_MAX: f"pulse_max above {CAL_PULSE_HIGH} us or not above pulse_min",
    CALF_RANGE: f"pulse_max - pulse_min over {CAL_RANGE_MAX} us",
    CALF_HOME: "the pulse at 0 rad outside [pulse_min, pulse_max]",
    CALF_PULSE_A: f"pulse_a outside [{CAL_PULSE_LOW}, {CAL_PULSE_HIGH}] us",
    CALF_PULSE_B: f"pulse_b outside [{CAL_PULSE_LOW}, {CAL_PULSE_HIGH}] us",
    CALF_POINTS: "pulse_a = pulse_b or angle_a = angle_b (no slope)",
    CALF_ANGLE: "an angle beyond +-pi",
}
SAVE_AUTOPLAY = 0x01
SAVE_ERASE = 0x02
RESET_POWER_ON = 0x01     # STATUS reset_cause: the chip's reset flags at boot
RESET_EXTERNAL = 0x02     # reset pin: opening the USB port (DTR), the button
RESET_BROWN_OUT = 0x04    # the supply dipped (four servos starting at once)
RESET_WATCHDOG = 0x08
RESET_NAMES = {RESET_POWER_ON: "power-on", RESET_EXTERNAL: "reset pin", RESET_BROWN_OUT: "brown-out",
               RESET_WATCHDOG: "watchdog"}


class Msg(IntEnum):
    HELLO = 0x01
    UPLOAD = 0x02
    PLAY = 0x03
    STOP = 0x04
    STATUS = 0x05
    SAVE = 0x06
    CAL_ENTER = 0x07
    CAL_JOG = 0x08
    CAL_EXIT = 0x09
    CAL_STORE = 0x0A
    CAL_READ = 0x0B
    ACK = 0x80
    INFO = 0x81
    NAK = 0x82
    STATUS_REPLY = 0x85
    CAL_REPLY = 0x8B


class Err(IntEnum):
    NONE = 0
    BAD_VERSION = 1
    UNKNOWN_TYPE = 2
    BAD_LENGTH = 3
    TOO_MANY = 4
    BAD_INDEX = 5
    BAD_TIME = 6
    PULSE_LIMIT = 7
    BUSY = 8
    UNKNOWN_SEQUENCE = 9
    NO_SEQUENCE = 10
    SEQ_CRC = 11
    EEPROM = 12
    BAD_ARGUMENT = 13
    CALIBRATING = 14
    NOT_CALIBRATING = 15
    BAD_CALIBRATION = 16


ERROR_TEXT = {
    Err.NONE: "no error",
    Err.BAD_VERSION: "protocol version not supported (detail: version sent, extra: version spoken)",
    Err.UNKNOWN_TYPE: "unknown message type",
    Err.BAD_LENGTH: "payload length wrong for this message",
    Err.TOO_MANY: "sequence has no keyframes or more than the firmware's capacity",
    Err.BAD_INDEX: "upload chunk out of order (detail: the keyframe index expected next)",
    Err.BAD_TIME: "keyframe times not strictly increasing or a step over 65.535 s (detail: keyframe)",
    Err.PULSE_LIMIT: "pulse outside the servo's hard limits (detail: keyframe, extra: servo)",
    Err.BUSY: ("not now: an older sequence still plays beside the stored one and the upload may overwrite "
               "neither (STOP, or PLAY the stored one, first), or SAVE while playing"),
    Err.UNKNOWN_SEQUENCE: "PLAY names a sequence id that is not stored (detail: the stored id)",
    Err.NO_SEQUENCE: "no sequence stored",
    Err.SEQ_CRC: "whole-sequence CRC mismatch: the upload was discarded",
    Err.EEPROM: "EEPROM write did not read back",
    Err.BAD_ARGUMENT: "invalid argument",
    Err.CALIBRATING: "refused while calibration mode is active (CAL_EXIT first)",
    Err.NOT_CALIBRATING: "not in calibration mode (CAL_ENTER first; it ends 5 s after the last jog)",
    Err.BAD_CALIBRATION: "calibration record refused (detail: the field, extra: the servo)",
}


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, MSB first, no final xor): b'123456789' -> 0x29B1."""
    return binascii.crc_hqx(data, crc)


def encode_frame(msg_type: int, tag: int, payload: bytes = b"", version: int = PROTOCOL_VERSION) -> bytes:
    if not 0 <= tag <= 255:
        raise ValueError(f"tag must be 0..255, got {tag}")
    if len(payload) > 255:
        raise ValueError(f"payload of {len(payload)} bytes does not fit a frame (max 255)")
    body = bytes([version, int(msg_type), tag, len(payload)]) + bytes(payload)
    return bytes([SYNC0, SYNC1]) + body + struct.pack("<H", crc16(body))


@dataclass(frozen=True)
class Frame:
    version: int
    type: int
    tag: int
    payload: bytes


class FrameDecoder:
    """Byte stream -> frames. Corrupted frames are dropped and counted; resyncs on the sync bytes."""

    def __init__(self, max_payload: int = 255):
        self.max_payload = max_payload
        self.buf = bytearray()
        self.crc_errors = 0
        self.garbage = 0

    def feed(self, data: bytes) -> list[Frame]:
        self.buf += data
        out = []
        while True:
            i = self.buf.find(bytes([SYNC0, SYNC1]))
            if i < 0:
                keep = 1 if self.buf[-1:] == bytes([SYNC0]) else 0
                self.garbage += len(self.buf) - keep
                del self.buf[:len(self.buf) - keep]
                return out
            self.garbage += i
            del self.buf[:i]
            if len(self.buf) < HEADER_LEN:
                return out
            n = self.buf[5]
            if n > self.max_payload:
                self.crc_errors += 1
                del self.buf[:2]
                continue
            if len(self.buf) < FRAME_OVERHEAD + n:
                return out
            body = bytes(self.buf[2:HEADER_LEN + n])
            (crc,) = struct.unpack_from("<H", self.buf, HEADER_LEN + n)
            if crc != crc16(body):
                self.crc_errors += 1
                del self.buf[:2]    # look for the next sync inside this one
                continue
            out.append(Frame(body[0], body[1], body[2], body[4:]))
            del self.buf[:FRAME_OVERHEAD + n]


@dataclass(frozen=True)
class Info:
    fw_version: tuple
    protocol: int
    servo_count: int
    capacity: int            # keyframes one sequence may hold
    arena: int               # keyframes stored in all (stored + staged upload)
    eeprom_capacity: int
    max_chunk: int
    rx_timeout_ms: int
    frame_period_us: int
    pulse_min: tuple
    pulse_max: tuple
    calibration: int = CAL_DEFAULT   # CAL_* source of the limits in force

    @classmethod
    def decode(cls, p: bytes) -> "Info":
        if len(p) != INFO_LEN:
            raise ValueError(f"INFO payload must be {INFO_LEN} bytes, got {len(p)}")
        v = struct.unpack("<4B3H2BH4H4HB", p)
        return cls((v[0], v[1]), v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], tuple(v[10:14]), tuple(v[14:18]),
                   v[18])

    def encode(self) -> bytes:
        return struct.pack("<4B3H2BH4H4HB", *self.fw_version, self.protocol, self.servo_count, self.capacity,
                           self.arena, self.eeprom_capacity, self.max_chunk, self.rx_timeout_ms,
                           self.frame_period_us, *self.pulse_min, *self.pulse_max, self.calibration)

    @property
    def calibration_text(self) -> str:
        """'default', 'eeprom' or 'default (eeprom corrupt)'."""
        return CAL_SOURCE_NAMES.get(self.calibration, f"unknown ({self.calibration})")


@dataclass(frozen=True)
class Status:
    state: int
    flags: int
    last_error: int
    late_edges: int          # servo edges written late by the timer driver (saturates at 255)
    stored_id: int
    stored_keyframes: int
    playing_id: int
    keyframe: int            # the keyframe being approached
    cycle: int
    playback_ms: int         # playback time of the last computed frame
    frame: int               # last servo frame computed (frames since boot)
    pulses: tuple            # µs of that frame
    rx_frames: int
    crc_errors: int
    dropped: int             # frames dropped: length over the buffer, or truncated (timeout)
    garbage: int             # bytes skipped while looking for a frame
    naks: int
    late_frames: int
    staged: int              # keyframes of an upload in progress
    stack_free: int          # bytes of stack never used since boot
    rx_overruns: int         # bytes lost to a full receive buffer
    tx_dropped: int          # replies dropped: the transmit buffer was full (requests sent without waiting)
    reset_cause: int         # RESET_* flags: why the chip last started

    @classmethod
    def decode(cls, p: bytes) -> "Status":
        if len(p) != STATUS_LEN:
            raise ValueError(f"STATUS payload must be {STATUS_LEN} bytes, got {len(p)}")
        v = struct.unpack("<4B5H2I4H10HB", p)
        return cls(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], tuple(v[11:15]), *v[15:26])

    @property
    def reset_text(self) -> str:
        """Why the chip last started, in words ('brown-out', 'power-on, reset pin', 'unknown')."""
        return ", ".join(t for bit, t in RESET_NAMES.items() if self.reset_cause & bit) or "unknown"

    @property
    def playing(self) -> bool:
        return self.state == STATE_PLAYING

    @property
    def has_sequence(self) -> bool:
        return bool(self.flags & FLAG_SEQUENCE)

    @property
    def calibrating(self) -> bool:
        return bool(self.flags & FLAG_CALIBRATING)


@dataclass(frozen=True)
class Nak:
    request: int
    code: int
    detail: int
    extra: int

    @classmethod
    def decode(cls, p: bytes) -> "Nak":
        if len(p) != NAK_LEN:
            raise ValueError(f"NAK payload must be {NAK_LEN} bytes, got {len(p)}")
        r, c, d, e = struct.unpack("<BBHB", p)
        return cls(r, c, d, e)

    @property
    def reason(self) -> str:
        try:
            name, text = Err(self.code).name, ERROR_TEXT[Err(self.code)]
        except ValueError:
            name, text = f"ERROR_{self.code}", "unknown error code"
        try:
            req = Msg(self.request).name
        except ValueError:
            req = f"0x{self.request:02x}"
        if self.code == Err.BAD_CALIBRATION:
            return (f"{req} refused: {name}: servo {self.extra}: "
                    f"{CAL_FIELD_TEXT.get(self.detail, f'field {self.detail}')}")
        return f"{req} refused: {name} ({text}); detail={self.detail}, extra={self.extra}"


def encode_keyframes(times_ms, pulses) -> bytes:
    """Wire keyframes: time_ms u32 and 4 pulses u16 each, little-endian."""
    t = np.asarray(times_ms, dtype=np.int64).reshape(-1)
    p = np.asarray(pulses, dtype=np.int64).reshape(len(t), SERVO_COUNT)
    if np.any(t < 0) or np.any(t > 0xFFFFFFFF) or np.any(p < 0) or np.any(p > 0xFFFF):
        raise ValueError("keyframe time or pulse out of the wire format's range")
    rec = np.zeros(len(t), dtype=[("t", "<u4"), ("p", "<u2", (SERVO_COUNT,))])
    rec["t"], rec["p"] = t, p
    return rec.tobytes()


def upload_payloads(seq_id: int, times_ms, pulses, chunk: int = MAX_CHUNK) -> list[bytes]:
    """UPLOAD payloads of one sequence, `chunk` keyframes each; every one carries the whole CRC."""
    wire = encode_keyframes(times_ms, pulses)
    n = len(wire) // KEYFRAME_WIRE_LEN
    if not 0 < chunk <= MAX_CHUNK:
        raise ValueError(f"chunk must be 1..{MAX_CHUNK}, got {chunk}")
    if not 0 <= seq_id <= 0xFFFF or not 0 < n <= 0xFFFF:
        raise ValueError("sequence id or keyframe count out of range")
    crc = crc16(wire)
    out = []
    for first in range(0, n, chunk):
        c = min(chunk, n - first)
        out.append(struct.pack("<HHHBH", seq_id, n, first, c, crc)
                   + wire[first * KEYFRAME_WIRE_LEN:(first + c) * KEYFRAME_WIRE_LEN])
    return out


def encode_play(seq_id: int, repeat: int = 1) -> bytes:
    if not 0 <= repeat <= 0xFFFF:
        raise ValueError(f"repeat must be 0 (forever) .. 65535, got {repeat}")
    return struct.pack("<HH", seq_id, repeat)


def encode_save(autoplay: bool = False, repeat: int = 0, erase: bool = False) -> bytes:
    if not 0 <= repeat <= 0xFFFF:
        raise ValueError(f"repeat must be 0 (forever) .. 65535, got {repeat}")
    return struct.pack("<BH", (SAVE_AUTOPLAY if autoplay else 0) | (SAVE_ERASE if erase else 0), repeat)


def wire_seconds(nbytes: int, baud: int = 115200) -> float:
    """Time on the wire of nbytes at 8N1 (10 bits per byte)."""
    return nbytes * 10 / baud
