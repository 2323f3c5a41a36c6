"""`make -C firmware flash` and `check` for real: avrdude 7.1 talks to the Nano's bootloaders (Optiboot,
the new one; ATmegaBOOT, the old one) running on the emulated ATmega328P (avr_sim --bootloader, the
UART on a pty, a reset each time a program opens the pty, as the Nano's DTR line does), flashes and
verifies the firmware; then the bridge waits out the reset that its own open causes and handshakes
with the firmware it flashed. Plus the targets' argument handling and the commands they run.

What the emulator cannot show: the baud rate (a pty has none, so BOOTLOADER=old with 115200 would
pass here too), a real CH340/FT232 and its DTR timing, and the chip's own signature bytes (both
bootloaders answer with the signature they were built for, as on the chip)."""
from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest

from conftest_firmware import F_CPU, FIRMWARE, EmulatedChip, build_firmware
from watschel_core import protocol as P
from watschel_servo_bridge.bridge import DEFAULT_RESET_WAIT, Bridge, NoAnswerError

ARDUINO_BOOT = Path("/usr/share/arduino/hardware/arduino/avr/bootloaders")
BUILD = FIRMWARE / "build"
BOOT = {"new": BUILD / "optiboot_atmega328.hex", "old": BUILD / "ATmegaBOOT_atmega328.hex"}
BAUDS = {"new": 115200, "old": 57600}
# What the firmware finds in MCUSR after each bootloader (STATUS reset_cause): Optiboot 4.4 reads and
# clears it and starts the firmware at once unless the reset pin was the cause; this ATmegaBOOT build
# (no WATCHDOG_MODS) leaves it and runs its own wait at every reset, a brown-out's too.
CAUSE_AFTER_OPEN = {"new": 0, "old": P.RESET_EXTERNAL}
CAUSE_AFTER_BROWN_OUT = {"new": 0, "old": P.RESET_BROWN_OUT}


def make(*args, timeout=180):
    return subprocess.run(["make", "-s", "--no-print-directory", "-C", str(FIRMWARE), *args], capture_output=True,
                          text=True, timeout=timeout)


def one_line(r) -> str:
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.fixture(scope="module")
def bootloaders():
    missing = [n for n, ok in (("avrdude", shutil.which("avrdude")), ("arduino-core-avr", ARDUINO_BOOT.is_dir()))
               if not ok]
    if missing:
        pytest.fail(f"missing Debian packages {missing}: apt-get install $(cat .ci/apt-packages.txt)")
    build_firmware()
    r = make("bootloaders")
    assert r.returncode == 0, r.stdout + r.stderr
    return BOOT


@pytest.mark.parametrize("target", ["flash", "check"])
def test_targets_name_a_missing_port_or_a_bad_bootloader(target):
    r = make(target, "PORT=")
    assert r.returncode == 2
    assert f"PORT is not set: make -C firmware {target} PORT=/dev/ttyUSB0" in one_line(r)
    r = make(target, "PORT=/dev/ttyUSB9", "BOOTLOADER=older")
    assert r.returncode == 2
    assert "BOOTLOADER=older is neither new (Optiboot, 115200 baud) nor old (ATmegaBOOT, 57600 baud)" in one_line(r)


def test_the_commands_they_run():
    """make -n: the avrdude lines, with each bootloader's baud rate; check never writes (-n, no -U)."""
    def dry(*args):
        r = make("-n", *args)
        assert r.returncode == 0, r.stderr
        return [ln for ln in r.stdout.splitlines() if "avrdude -c" in ln]
    (line,) = dry("flash", "PORT=/dev/ttyUSB9")
    assert line.endswith("avrdude -c arduino -p m328p -P /dev/ttyUSB9 -b 115200 -D -U flash:w:build/watschel.hex:i")
    (line,) = dry("flash", "PORT=/dev/ttyUSB9", "BOOTLOADER=old")
    assert "-P /dev/ttyUSB9 -b 57600 -D -U flash:w:build/watschel.hex:i" in line
    (line,) = dry("flash", "PORT=/dev/ttyUSB9", "BAUD=19200")
    assert "-b 19200 " in line
    (line,) = dry("check", "PORT=/dev/ttyUSB9", "BOOTLOADER=old")
    assert "avrdude -c arduino -p m328p -P /dev/ttyUSB9 -b 57600 -F -n" in line and "-U" not in line


def boot_seconds(chip) -> float:
    """From the last reset to the firmware's first servo pulse: the bootloader's time (emulated)."""
    last = chip.resets()[-1]
    rises = [c for c, _, level in chip.edges() if level == 1 and c > last]
    return (rises[0] - last) / F_CPU


@pytest.mark.parametrize("bootloader", ["new", "old"])
def test_check_flash_and_connect_through_the_bootloader(tmp_path, bootloaders, servos, bootloader):
    port = tmp_path / "ttyNANO"
    chip = EmulatedChip(tmp_path, speed=1, link=port, elf=None, bootloader=bootloaders[bootloader],
                        reset_on_open=True)
    try:
        args = (f"PORT={port}", f"BOOTLOADER={bootloader}")
        r = make("check", *args)
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"signature 1e950f on {port} at {BAUDS[bootloader]} baud: an ATmega328P; nothing was written" \
            in r.stdout
        with pytest.raises(NoAnswerError):   # check wrote nothing: the flash is still blank
            Bridge(str(port), calibration=servos, reset_wait=1.5, timeout=0.3, retries=0).open()

        r = make("flash", *args)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "10438 bytes of flash verified" in r.stderr or "bytes of flash verified" in r.stderr, r.stderr

        # Opening the port resets the chip again; the bootloader listens, then starts the firmware.
        with Bridge(str(port), calibration=servos, retries=0) as b:   # one HELLO, after the default wait
            assert b.info.protocol == P.PROTOCOL_VERSION
            s = b.status()
            assert s.frame > 0 and s.rx_frames == 2
            assert s.reset_cause == CAUSE_AFTER_OPEN[bootloader]
            boot = boot_seconds(chip)
            assert boot < DEFAULT_RESET_WAIT
            chip.reset()                      # a brown-out: through the bootloader again
            time.sleep(DEFAULT_RESET_WAIT)
            s2 = b.status()
            assert s2.reset_cause == CAUSE_AFTER_BROWN_OUT[bootloader]
            brown = boot_seconds(chip)        # the firmware's pulses began again after the reset
            assert brown < DEFAULT_RESET_WAIT
        print(f"\n{bootloader} bootloader: the firmware starts {boot:.3f} s after the port opens, {brown:.3f} s "
              f"after a brown-out (emulated time); reset cause seen: {s.reset_text} / {s2.reset_text}")

        # Without the wait the HELLO lands in the bootloader and is lost.
        with pytest.raises(NoAnswerError):
            Bridge(str(port), calibration=servos, reset_wait=0, timeout=0.3, retries=0).open()
    finally:
        chip.stop()


def test_another_chip_is_named_and_not_flashed(tmp_path, bootloaders):
    """The ATmega168's bootloader answers 1e9406: check says so, flash refuses (avrdude without -F)."""
    port = tmp_path / "ttyNANO"
    chip = EmulatedChip(tmp_path, speed=1, link=port, elf=None, bootloader=BUILD / "ATmegaBOOT_atmega168.hex",
                        reset_on_open=True)
    try:
        r = make("check", f"PORT={port}", "BAUD=19200")
        assert r.returncode == 2
        assert f"check: signature 1e9406 on {port} (probably m168) is not an ATmega328P (1e950f)" in r.stderr
        r = make("flash", f"PORT={port}", "BAUD=19200")
        assert r.returncode == 2 and "expected signature for ATmega328P is 1E 95 0F" in r.stderr, r.stderr
        assert "writing" not in r.stderr
    finally:
        chip.stop()
