"""Firmware build checks: host unit tests of the portable core, the generated config header, the AVR
build with its flash/RAM use, and a short libFuzzer run of the frame parser (ASan/UBSan)."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys

import pytest

from conftest_firmware import FIRMWARE, ROOT, build_firmware


def make(*args, timeout=300):
    return subprocess.run(["make", "-C", str(FIRMWARE), *args], capture_output=True, text=True, timeout=timeout)


def test_host_unit_tests():
    r = make("test")
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"(\d+) checks, 0 failures", r.stdout)
    assert m and int(m.group(1)) > 100, r.stdout


def test_generated_header_is_current(tmp_path):
    r = subprocess.run([sys.executable, str(FIRMWARE / "tools" / "gen_config.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # and the check does fail when the config changes
    cfg = tmp_path / "config"
    shutil.copytree(ROOT / "config", cfg)
    text = (cfg / "servos.yaml").read_text().replace("pulse_min: 1050", "pulse_min: 1060", 1)
    (cfg / "servos.yaml").write_text(text)
    r = subprocess.run([sys.executable, str(FIRMWARE / "tools" / "gen_config.py"), "--check"],
                       capture_output=True, text=True, env={**os.environ, "WATSCHEL_CONFIG_DIR": str(cfg)})
    assert r.returncode == 1 and "out of date" in r.stderr
    # a config the firmware cannot take is refused with its file and reason
    (cfg / "servos.yaml").write_text(text.replace("pulse_max: 2000", "pulse_max: 2600", 1))
    r = subprocess.run([sys.executable, str(FIRMWARE / "tools" / "gen_config.py"), "--check"],
                       capture_output=True, text=True, env={**os.environ, "WATSCHEL_CONFIG_DIR": str(cfg)})
    assert r.returncode != 0 and "servos.yaml" in r.stderr and "2600" in r.stderr
    # ... and a max_keyframes under the 100 the firmware must store, or over what the EEPROM holds
    (cfg / "servos.yaml").write_text(text)
    wtext = (ROOT / "config" / "watschel.yaml").read_text()
    assert re.search(r"max_keyframes: \d+", wtext)
    for bad in (99, 145):
        (cfg / "watschel.yaml").write_text(re.sub(r"max_keyframes: \d+", f"max_keyframes: {bad}", wtext, count=1))
        r = subprocess.run([sys.executable, str(FIRMWARE / "tools" / "gen_config.py"), "--check"],
                           capture_output=True, text=True, env={**os.environ, "WATSCHEL_CONFIG_DIR": str(cfg)})
        assert r.returncode != 0 and "watschel.yaml" in r.stderr and "sequence.max_keyframes" in r.stderr, r.stderr
        assert str(bad) in r.stderr


def test_avr_build_fits(geometry):
    out = build_firmware()
    flash = re.search(r"flash: (\d+) of 32768", out)
    ram = re.search(r"ram: (\d+) of 2048 bytes static .* (\d+) left for the stack", out)
    assert flash and ram, out
    assert int(flash.group(1)) < 32768 - 2048          # leaves room for a bootloader
    # stack headroom: the arena (2 x max_keyframes x 7 B) and the IMU leave 202 B; the deepest path uses ~112 B
    # and STATUS must show >= 100 B never used (tests/test_bridge_faults.py measures it on the chip)
    assert int(ram.group(2)) >= 200   # issue 14: at least 200 B stay with the IMU (firmware/Makefile STACK_MIN)
    hex_file = FIRMWARE / "build" / "watschel.hex"
    assert hex_file.is_file() and hex_file.read_text().startswith(":")
    # the firmware build itself refuses a capacity below sequence.max_keyframes
    hdr = (FIRMWARE / "gen" / "ws_config.h").read_text()
    assert f"#define WS_CONFIG_MAX_KEYFRAMES {geometry.max_keyframes}" in hdr


def test_fuzz_regression_corpus():
    """Every input of firmware/fuzz/corpus once under the fuzzer's oracles (the request sequences of
    issue 12 items 1-3: a STATUS flood, the last chunk of another sequence, truncated frames)."""
    if shutil.which("clang") is None:
        pytest.fail("clang is missing: apt-get install $(cat .ci/apt-packages.txt)")
    corpus = sorted((FIRMWARE / "fuzz" / "corpus").glob("*.bin"))
    assert {p.stem.split("-")[0] for p in corpus} >= {"item1", "item2", "item3"}
    r = make("fuzz-regress")
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert all(f"Executed fuzz/corpus/{p.name}" in out for p in corpus), out[-2000:]


def test_fuzz_short_run():
    """30 s of libFuzzer on the parser and request handling; longer: make -C firmware fuzz FUZZ_SECONDS=..."""
    if shutil.which("clang") is None:
        pytest.fail("clang is missing: apt-get install $(cat .ci/apt-packages.txt)")
    seconds = int(os.environ.get("WATSCHEL_FUZZ_SECONDS", "30"))
    r = make("fuzz", f"FUZZ_SECONDS={seconds}", timeout=seconds + 240)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    runs = re.search(r"stat::number_of_executed_units:\s*(\d+)", out)
    assert runs and int(runs.group(1)) > 10000, out[-2000:]
    print(f"fuzz: {runs.group(1)} executions in {seconds} s")
