"""Fixtures for the firmware and bridge tests: build the firmware and harness, run the emulated chip.

Imported by tests/test_firmware*.py and tests/test_bridge*.py (tests/conftest.py is the lead's).
The emulated ATmega328P (firmware/sim/avr_sim, libsimavr) runs the real ELF; its UART is a
pty that pyserial opens, and every servo pin edge lands in a CSV file with its CPU cycle.
"""
from __future__ import annotations

import select
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from watschel_core.frames import FramePlayback

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "firmware"
ELF = FIRMWARE / "build" / "watschel.elf"
SIM = FIRMWARE / "build" / "avr_sim"
F_CPU = 16_000_000
SERVO_PINS = (8, 9, 10, 11)   # D8-D11, servo order = JOINT_NAMES

TOOLS = ("avr-gcc", "avr-objcopy", "avr-size", "pkg-config")


def toolchain_missing() -> list[str]:
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if not Path("/usr/include/simavr/sim_avr.h").is_file():
        missing.append("libsimavr-dev")
    return missing


_built: dict = {}


def build_firmware() -> str:
    """`make -C firmware` once per session; returns its output (flash/RAM use)."""
    if "out" not in _built:
        missing = toolchain_missing()
        if missing:
            pytest.fail(f"AVR toolchain incomplete, missing {missing}: apt-get install $(cat .ci/apt-packages.txt)")
        r = subprocess.run(["make", "-C", str(FIRMWARE)], capture_output=True, text=True)
        if r.returncode != 0:
            pytest.fail(f"make -C firmware failed:\n{r.stdout}\n{r.stderr}")
        _built["out"] = r.stdout
    return _built["out"]


@pytest.fixture(scope="session")
def fil_built():
    """`make -C firmware fil` once per session: the firmware-in-the-loop library (tests/test_fil.py, test_imu.py)."""
    missing = toolchain_missing()
    if missing:
        pytest.fail(f"AVR toolchain incomplete, missing {missing}: apt-get install $(cat .ci/apt-packages.txt)")
    r = subprocess.run(["make", "-C", str(FIRMWARE), "fil"], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"make -C firmware fil failed:\n{r.stdout}\n{r.stderr}")


class EmulatedChip:
    """The firmware on an emulated ATmega328P, UART on a pty, servo edges in a CSV file."""

    def __init__(self, workdir: Path, eeprom: Path | None = None, speed: float = 0.0, link: Path | None = None,
                 elf: Path | None = ELF, bootloader: Path | None = None, reset_on_open: bool = False):
        """elf: the application (None: blank flash, with a bootloader to program it); bootloader: an
        Intel HEX image the chip starts at every reset (BOOTRST); reset_on_open: reset (reset pin) each
        time a program opens the pty, as a Nano's DTR auto-reset does."""
        build_firmware()
        self.workdir = Path(workdir)
        self.csv = self.workdir / f"edges-{time.time_ns()}.csv"
        self.eeprom = eeprom
        self.stderr = open(self.workdir / f"sim-{time.time_ns()}.log", "w")
        cmd = [str(SIM), "--csv", str(self.csv), "--speed", str(speed)]
        if eeprom is not None:
            cmd += ["--eeprom", str(eeprom)]
        if link is not None:
            cmd += ["--pty-link", str(link)]
        if bootloader is not None:
            cmd += ["--bootloader", str(bootloader)]
        if reset_on_open:
            cmd += ["--reset-on-open"]
        self.log = Path(self.stderr.name)
        self.proc = subprocess.Popen(cmd + ([str(elf)] if elf is not None else []), stdout=subprocess.PIPE,
                                     stderr=self.stderr, text=True)
        line = ""
        if select.select([self.proc.stdout], [], [], 10.0)[0]:
            line = self.proc.stdout.readline()
        if not line.startswith("PTY "):
            self.stop()
            raise RuntimeError(f"avr_sim did not report its pty (got {line!r})")
        self.port = str(link) if link is not None else line.split()[1]
        time.sleep(0.05)   # the firmware enables its UART within microseconds of emulated time

    def resets(self) -> list[int]:
        """CPU cycles of the resets so far (from the harness's log lines)."""
        self.stderr.flush()
        return [int(ln.rsplit(" ", 1)[1]) for ln in self.log.read_text().splitlines()
                if ln.startswith("avr_sim: reset") and " at cycle " in ln]

    def reset(self) -> None:
        """Reset the chip (SIGUSR1): RAM is lost, EEPROM kept."""
        self.proc.send_signal(signal.SIGUSR1)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.stderr.close()
        return self.proc.returncode

    def edges(self) -> np.ndarray:
        """(M, 3) int64: cycle, pin, level; only complete lines of the CSV."""
        text = self.csv.read_text()
        lines = text.splitlines()
        if text and not text.endswith("\n"):
            lines = lines[:-1]
        rows = [tuple(map(int, ln.split(","))) for ln in lines[1:] if ln]
        return np.array(rows, dtype=np.int64).reshape(-1, 3)

    def frames(self):
        """Servo frames from the edge log: (start_cycle (F,), width_us (F, 4)); frame f = f-th pulse of D8."""
        e = self.edges()
        starts, widths = None, []
        for pin in SERVO_PINS:
            ep = e[e[:, 1] == pin]
            rise = ep[ep[:, 2] == 1, 0]
            fall = ep[ep[:, 2] == 0, 0]
            n = min(len(rise), len(fall))
            assert np.all(fall[:n] > rise[:n]), f"pin D{pin}: edges out of order"
            if starts is None:
                starts = rise
            widths.append((fall[:n] - rise[:n]) / (F_CPU / 1e6))
        n = min(len(w) for w in widths)
        return starts[:n], np.stack([w[:n] for w in widths], axis=1)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


@pytest.fixture
def chip(tmp_path):
    c = EmulatedChip(tmp_path)
    yield c
    c.stop()


@pytest.fixture
def bridge(chip, servos):
    from watschel_servo_bridge.bridge import Bridge
    b = Bridge(chip.port, timeout=0.5, retries=3, calibration=servos, reset_wait=0)
    b.open()
    yield b
    b.close()


def wait_until_holding(bridge, timeout: float = 30.0):
    """Poll STATUS until the player holds (sequence finished); returns that status."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        s = bridge.status()
        if not s.playing:
            return s
        time.sleep(0.1)
    raise AssertionError("the sequence did not finish playing")


def reference_pulses(seq, servos, start_frame: int, frames: np.ndarray, start_pulses, repeat: int = 1) -> np.ndarray:
    """What every frame must show: the firmware's frame arithmetic, watschel_core.frames (docs/frames.md).

    Frame f has t = (f - start_frame) * 20 ms; start_pulses is the pose held when PLAY came.
    """
    start = np.rint(np.asarray(start_pulses, dtype=float)).astype(np.int64)   # measured widths: whole µs
    play = FramePlayback.from_sequence(seq, servos, repeat=repeat, start=start)
    return play.pulses_at(np.asarray(frames) - start_frame)
