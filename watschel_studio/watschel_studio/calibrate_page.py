"""The studio's Calibrate tab: `watschel-bridge calibrate` as a page (the same wizard, buttons for keys).

The steps, the chip's calibration mode, the pose check and the servos.yaml writer are those of
watschel_servo_bridge.calibration (Wizard, ChipDevice); this module only turns buttons into the
wizard's keys, shows its prompt, and keeps the chip in calibration mode while the page waits (the
wizard's keepalive every second; the chip leaves calibration mode 5 s after the last one).
"""
from __future__ import annotations

import threading
from pathlib import Path

from watschel_core.config import SERVOS_FILE, ConfigError, Geometry, config_dir, load_servos
from watschel_servo_bridge import calibration as C
from watschel_servo_bridge.bridge import Bridge, BridgeError

JOG_BUTTONS = ("-50", "-10", "-1", "+1", "+10", "+50")


class CalibrationPage:
    """The widgets of the tab (built into the current gui context) and their handlers."""

    def __init__(self, gui, geometry: Geometry, message, servos_path: str | Path | None = None):
        self.geometry = geometry
        self.message = message                        # (text, error=False) -> None: the studio's status line
        self.servos_path = Path(servos_path) if servos_path else config_dir() / SERVOS_FILE
        self.bridge: Bridge | None = None
        self.wizard: C.Wizard | None = None
        self._lock = threading.RLock()
        self._stop = threading.Event()
        gui.add_markdown(f"Records the pulse of each joint at its two reference angles (the printable angle "
                         f"template `{C.TEMPLATE}`), stores the calibration on the chip, moves the robot to the "
                         f"standing keyframe and, once confirmed, writes `servos.yaml` (comments kept).")
        self.port = gui.add_text("serial port", "/dev/ttyUSB0")
        self.path = gui.add_text("servos.yaml", str(self.servos_path))
        self.connect_button = gui.add_button("Start")
        self.connect_button.on_click(lambda _: self._guard(self.start))
        self.prompt = gui.add_markdown("")
        self.jog_buttons = gui.add_button_group("jog [µs]", JOG_BUTTONS)
        self.jog_buttons.on_click(lambda e: self._guard(self.press, e.target.value))
        self.step_buttons = gui.add_button_group("step", ("Record", "Stands: write", "Record again", "Quit"))
        self.step_buttons.on_click(lambda e: self._guard(self.press, e.target.value))
        self._show()

    # --- handlers
    def _guard(self, fn, *args) -> None:
        with self._lock:
            try:
                fn(*args)
            except (BridgeError, ConfigError, C.CalibrationError, ValueError) as e:
                self.message(f"calibration: {e}", error=True)
                self._close()
            self._show()

    def start(self, port: str | None = None, servos_path: str | Path | None = None) -> None:
        """Open the port (the limits are not compared with servos.yaml: that is being calibrated), start."""
        self._close()
        self.servos_path = Path(servos_path or self.path.value)
        start = load_servos(self.servos_path)
        self.bridge = Bridge(port or self.port.value, calibration=start, check_limits=False)
        self.bridge.open()
        self.wizard = C.Wizard(start, self.geometry, C.ChipDevice(self.bridge, self.geometry), self.servos_path)
        self.message(f"calibrating on {self.bridge.port}; the chip's calibration: {self.bridge.info.calibration_text}")
        self._stop = threading.Event()   # one per run: a finished run's thread ends on its own
        threading.Thread(target=self._keepalive, args=(self._stop,), daemon=True).start()

    def press(self, button: str) -> None:
        """A button: '+10', 'Record', 'Stands: write', 'Record again', 'Quit'."""
        w = self.wizard
        if w is None:
            raise ValueError("press Start first")
        if button in JOG_BUTTONS:
            w.step = C.STEPS.index(abs(int(button)))
            w.key("+" if button.startswith("+") else "-")
        else:
            w.key({"Record": "enter", "Stands: write": "y", "Record again": "n", "Quit": "q"}[button])
        if w.phase in ("done", "quit"):
            self.message(w.message, error=w.phase == "quit")
            self._close()
        elif w.message:
            self.message(w.message, error=w.message.startswith("not taken"))

    def _keepalive(self, stop: threading.Event) -> None:
        while not stop.wait(C.KEEPALIVE_S):
            with self._lock:
                if not stop.is_set() and self.wizard is not None:
                    try:
                        self.wizard.keepalive()
                    except BridgeError as e:
                        self.message(f"calibration: {e}", error=True)

    def _close(self) -> None:
        self._stop.set()
        if self.bridge is not None:
            self.bridge.close()
        self.bridge = None

    def _show(self) -> None:
        w = self.wizard
        self.prompt.content = w.prompt() if w is not None and w.phase in ("jog", "pose") else (
            (w.message if w is not None else "") or "Connect the robot and press **Start**.")

    def stop(self) -> None:
        with self._lock:
            if self.wizard is not None and self.wizard.phase not in ("done", "quit") and self.bridge is not None:
                try:
                    self.wizard.key("q")
                except BridgeError:
                    pass
            self._close()
