"""The link to the firmware as a long-running client keeps it (servo_bridge_node wraps it; no ROS).

Opens the port with exponential backoff (reconnect_min doubling up to reconnect_max), waits
`reset_wait` s for the board's auto-reset without blocking (tick() returns meanwhile), handshakes
(a firmware of another protocol version is logged once, with both versions, and nothing moves), delivers
each sequence (upload, then PLAY with `autoplay`), polls STATUS, notices when the playback ended and
when the chip was reset (its frame counter, which counts from boot, went back, or the sequence it
held is gone), reports the reset with its cause, and then, per `on_reset`: only reports it
("report"), uploads the last sequence again ("upload"), or uploads it and plays it again from its
start if it was playing ("resume"). Time comes from an injected clock, so the backoff is tested
with a fake one; the Bridge is the real one.

    link = Link(settings(params), load_servos(), clock=time.monotonic, notify=publish)
    link.submit(seq); link.tick()    # every 50 ms: connect when due, deliver what is pending
    link.poll()                      # every diagnostics_period: STATUS
"""
from __future__ import annotations

import time
from dataclasses import dataclass, fields

from watschel_core import protocol as P
from watschel_core.numbers import flag, number, one_of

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
    NakError,
    NoAnswerError,
    PortError,
    to_wire,
)

ON_RESET = ("report", "upload", "resume")


class ParameterError(ValueError):
    """A setting out of its range; the message names it, its range and the value."""


@dataclass(frozen=True)
class Settings:
    port: str = "/dev/ttyUSB0"
    baud: int = P.BAUD
    timeout: float = DEFAULT_TIMEOUT
    retries: int = DEFAULT_RETRIES
    repeat: int = 1
    autoplay: bool = True
    diagnostics_period: float = 1.0
    reconnect_min: float = 0.2
    reconnect_max: float = 5.0
    on_reset: str = "report"
    reset_wait: float = DEFAULT_RESET_WAIT


DESCRIPTIONS = {
    "port": "serial port of the firmware",
    "baud": "baud rate",
    "timeout": "s per request",
    "retries": "resends per request",
    "repeat": "playbacks per sequence, 0 = forever",
    "autoplay": "play each sequence once uploaded",
    "diagnostics_period": "s between STATUS polls (and /diagnostics)",
    "reconnect_min": "s, first reconnect delay",
    "reconnect_max": "s, longest reconnect delay",
    "on_reset": "after a chip reset: report | upload (the last sequence again) | resume (and play it)",
    "reset_wait": "s of silence after opening the port: the Nano's auto-reset and bootloader (0..10)",
}
# The node's parameters, name: (default, description); watschel_bringup/config/servo_bridge.yaml sets them.
PARAMETERS = {f.name: (f.default, DESCRIPTIONS[f.name]) for f in fields(Settings)}


def settings(values: dict) -> Settings:
    """Settings from parameter values (ints where a float is meant are fine; NaN, inf, bools are not);
    ParameterError naming the parameter, its range and the value."""
    v = {f.name: values.get(f.name, f.default) for f in fields(Settings)}
    err = ParameterError

    def num(name, **kw):
        return number(v[name], f"parameter '{name}'", error=err, **kw)

    if not isinstance(v["port"], str) or not v["port"]:
        raise err(f"parameter 'port' must be a non-empty string, got {v['port']!r}")
    out = dict(port=v["port"], autoplay=flag(v["autoplay"], "parameter 'autoplay'", error=err),
               on_reset=one_of(v["on_reset"], "parameter 'on_reset'", ON_RESET, error=err),
               baud=num("baud", integer=True, **BAUD), timeout=num("timeout", **TIMEOUT),
               retries=num("retries", integer=True, **RETRIES),
               repeat=num("repeat", integer=True, low=0, high=0xFFFF),
               diagnostics_period=num("diagnostics_period", low=0, low_open=True, high=3600, unit="s"),
               reconnect_min=num("reconnect_min", low=0, low_open=True, high=60, unit="s"),
               reset_wait=num("reset_wait", **RESET_WAIT))
    out["reconnect_max"] = num("reconnect_max", low=out["reconnect_min"], high=3600, unit="s")
    return Settings(**out)


class Link:
    """One firmware, reconnected when lost. state: disconnected | connected | playing; message: the
    latest event in words; level: "ok" | "warn" | "error" (what /diagnostics shows)."""

    def __init__(self, s: Settings, calibration, clock=time.monotonic, notify=None, log=None):
        """notify(): called after each change worth publishing; log(level, text): each event."""
        self.s, self.calibration, self.clock = s, calibration, clock
        self.notify = notify or (lambda: None)
        self.log = log or (lambda level, text: None)
        self.bridge: Bridge | None = None
        self.opening: Bridge | None = None   # port open, waiting out the board's reset until ready_at
        self.ready_at = 0.0
        self.refused = ""                    # the last refusal logged (a wrong firmware: logged once)
        self.backoff, self.next_try, self.attempts = s.reconnect_min, clock(), 0
        self.state, self.message, self.level = "disconnected", "not connected yet", "warn"
        self.pending = None            # (sequence, play) waiting to be delivered
        self.last = None               # the last sequence delivered, for on_reset
        self.seq_id = None
        self.status: P.Status | None = None
        self.uploaded = self.rejected = self.resets = 0

    # --- events ---
    def _event(self, level: str, message: str, state: str | None = None) -> None:
        self.state, self.message, self.level = state or self.state, message, level
        self.log(level, message)
        self.notify()

    def reject(self, reason: str) -> None:
        """A sequence that will not be sent (invalid, or refused by the firmware): the robot keeps its pose."""
        self.rejected += 1
        self._event("error", f"rejected sequence, robot keeps its pose: {reason}")

    # --- connection ---
    def connect(self) -> bool:
        """Open the port when due, then (reset_wait s later, without blocking) drain and handshake."""
        if self.bridge is not None:
            return True
        now = self.clock()
        s = self.s
        if self.opening is None:
            if now < self.next_try:
                return False
            self.attempts += 1
            b = Bridge(s.port, s.baud, s.timeout, s.retries, calibration=self.calibration, reset_wait=s.reset_wait)
            try:
                b.open_port()
            except BridgeError as e:
                self._failed(e, now)
                return False
            self.opening, self.ready_at = b, now + s.reset_wait
            if s.reset_wait > 0:
                self.state, self.message, self.level = ("disconnected", f"port {s.port} open, waiting "
                                                        f"{s.reset_wait:g} s for the board's reset", "warn")
                self.notify()
                return False
        if now < self.ready_at:
            return False
        b, self.opening = self.opening, None
        try:
            info = b.handshake()
        except BridgeError as e:
            b.close()
            self._failed(e, now)
            return False
        self.bridge, self.backoff, self.refused = b, s.reconnect_min, ""
        self._event("ok", f"firmware {info.fw_version[0]}.{info.fw_version[1]} on {s.port}, capacity "
                          f"{info.capacity} keyframes", "connected")
        self.poll()   # a chip that restarted while the port was away is noticed at once
        return self.bridge is not None

    def _failed(self, e: BridgeError, now: float) -> None:
        """No connection this time: retry after the backoff. A port that is missing or silent is a
        warning; a firmware that answers but does not fit (another protocol version, other pulse
        limits) is an error, logged once: nothing is sent to it, the robot does not move."""
        self.next_try = now + self.backoff
        wrong_firmware = not isinstance(e, (PortError, NoAnswerError))
        if wrong_firmware and str(e) != self.refused:
            self.refused = str(e)
            self.log("error", f"{e}; nothing is sent to it")
        self.state, self.message = "disconnected", f"{e}; retrying in {self.backoff:.1f} s"
        self.level = "error" if wrong_firmware else "warn"
        self.backoff = min(2 * self.backoff, self.s.reconnect_max)
        self.notify()

    def lost(self, e: Exception) -> None:
        if self.bridge is not None:
            self.bridge.close()
        self.bridge = None
        self.next_try = self.clock() + self.backoff
        self._event("warn", f"port lost: {e}", "disconnected")

    def close(self) -> None:
        for b in (self.bridge, self.opening):
            if b is not None:
                b.close()
        self.bridge = self.opening = None

    def reconfigure(self, s: Settings) -> None:
        """New settings; a new port or baud rate reconnects at once (so does a new reset_wait while a
        connection is under way), timeout and retries apply now."""
        old, self.s = self.s, s
        if (s.port, s.baud) != (old.port, old.baud) or (s.reset_wait != old.reset_wait
                                                  and self.opening is not None):
            self.close()
            self.state, self.next_try, self.backoff = "disconnected", self.clock(), s.reconnect_min
        elif self.bridge is not None:
            self.bridge.timeout, self.bridge.retries = s.timeout, s.retries
        self.backoff = min(max(self.backoff, s.reconnect_min), s.reconnect_max)

    # --- sequences ---
    def submit(self, seq) -> bool:
        """Check a validated KeyframeSequence against the calibration and the firmware, and queue it."""
        try:
            to_wire(seq, self.calibration, self.bridge.info if self.bridge else None)
        except BridgeError as e:
            self.reject(str(e))
            return False
        self.pending = (seq, self.s.autoplay)
        return True

    def tick(self) -> None:
        if not self.connect() or self.pending is None:
            return
        (seq, play), self.pending = self.pending, None
        try:
            self._deliver(seq, play)
        except BridgeError as e:   # port gone, or no answer: reopen (the sequence is kept for then)
            self.pending = self.pending or (seq, play)
            self.lost(e)

    def _deliver(self, seq, play: bool) -> None:
        try:
            self.seq_id = self.bridge.upload(seq)
            self.last = seq
            self.uploaded += 1
            if play:
                ack = self.bridge.play(self.seq_id, self.s.repeat)
        except NakError as e:
            self.rejected += 1
            self._event("error", f"firmware refused the sequence, robot keeps its pose: {e}")
            return
        if play:
            self._event("ok", f"playing sequence {self.seq_id} ({len(seq)} keyframes) from frame "
                              f"{ack.start_frame}, {ack.duration_ms} ms", "playing")
        else:
            self._event("ok", f"stored sequence {self.seq_id} ({len(seq)} keyframes)", "connected")

    # --- status ---
    def poll(self) -> None:
        """STATUS (which also notices a vanished port): the end of a playback, or a chip reset."""
        if self.bridge is None:
            return
        try:
            st = self.bridge.status()
        except BridgeError as e:
            self.lost(e)
            return
        prev, self.status = self.status, st
        went_back = prev is not None and st.frame < prev.frame
        gone = self.seq_id is not None and (not st.has_sequence or st.stored_id != self.seq_id)
        if went_back or gone:
            self._reset(st, prev)
        elif self.state == "playing" and not st.playing:
            self.state, self.message, self.level = "connected", f"sequence {self.seq_id} played, holding its last pose", "ok"
        self.notify()

    def _reset(self, st: P.Status, prev: P.Status | None) -> None:
        self.resets += 1
        was_playing = self.state == "playing" and prev is not None and prev.playing
        held = f"sequence {self.seq_id}" if self.seq_id is not None else "no sequence"
        text = (f"chip reset ({st.reset_text}) {'while playing' if was_playing else 'holding'} {held}: it "
                f"restarted {st.frame * 0.020:.1f} s ago and holds "
                f"{f'sequence {st.stored_id}' if st.has_sequence else 'no sequence'}")
        self.seq_id = st.stored_id if st.has_sequence else None
        if self.s.on_reset != "report" and self.last is not None:
            play = self.s.on_reset == "resume" and was_playing
            self.pending = self.pending or (self.last, play)
            text += f"; {'uploading and playing' if play else 'uploading'} the last sequence again (on_reset)"
        else:
            text += "; the robot holds that pose (on_reset: report)"
        self._event("error", text, "connected")

    def values(self) -> dict:
        """What /diagnostics shows (strings and numbers)."""
        out = {"state": self.state, "port": self.s.port, "uploaded": self.uploaded, "rejected": self.rejected,
               "resets": self.resets, "sequence_id": self.seq_id if self.seq_id is not None else ""}
        s = self.status
        if s is not None and self.bridge is not None:
            out.update(player="playing" if s.playing else "holding", stored_id=s.stored_id, keyframe=s.keyframe,
                       cycle=s.cycle, playback_ms=s.playback_ms, frame=s.frame,
                       pulses_us=" ".join(map(str, s.pulses)), crc_errors=s.crc_errors, dropped=s.dropped,
                       naks=s.naks, late_frames=s.late_frames, replies_dropped=s.tx_dropped,
                       last_reset=s.reset_text, stack_free=s.stack_free,
                       last_error=P.Err(s.last_error).name if s.last_error in set(P.Err) else s.last_error)
        return out

