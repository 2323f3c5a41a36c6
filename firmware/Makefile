# Watschel firmware (ATmega328P, 16 MHz), its host unit tests, fuzzer and simavr harness.
#   make            ELF + HEX (prints flash/RAM use) and the emulator harness build/avr_sim
#   make test       host unit tests of the portable core
#   make build/play_frames   the core's pulses per frame for sequences on stdin (tests/test_frames.py)
#   make fuzz       frame parser + command handling under libFuzzer, ASan/UBSan (FUZZ_SECONDS=600)
#   make fuzz-regress  every input of fuzz/corpus/ once (the request sequences of past bugs)
#   make gen        regenerate gen/ws_config.h from ../config (check-gen: fail if out of date)
#   make fil        build/libwatschel_fil.so: the chip in lockstep with the twin (watschel_sim.firmware)
#   make flash PORT=/dev/ttyUSB0 [BOOTLOADER=new|old]   the HEX onto a Nano/Uno through its bootloader (avrdude)
#   make check PORT=/dev/ttyUSB0 [BOOTLOADER=new|old]   read the chip's signature only: writes nothing
#   make bootloaders  the emulator's Optiboot and ATmegaBOOT images (tests/test_flash.py)
MCU := atmega328p
F_CPU := 16000000UL
BUILD := build
PYTHON ?= $(if $(wildcard ../.venv/bin/python),../.venv/bin/python,python3)
FUZZ_SECONDS ?= 600
FUZZ_MAX_LEN ?= 512

CORE := core/ws_crc.c core/ws_parser.c core/ws_store.c core/ws_player.c core/ws_app.c
AVR_SRC := avr/main.c avr/uart.c avr/servo.c
HDRS := $(wildcard core/*.h avr/*.h) gen/ws_config.h
INC := -Icore -Igen -Iavr

AVR_CC := avr-gcc
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu99 -Wall -Wextra -Werror -ffunction-sections \
	-fdata-sections -fshort-enums $(INC)
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections
HOST_CFLAGS := -std=c99 -O1 -g -Wall -Wextra -Werror -Icore -Igen
SIM_CFLAGS := -std=gnu99 -O2 -Wall -Wextra $(shell pkg-config --cflags simavr 2>/dev/null)
SIM_LIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf -lutil -lpthread

.PHONY: all fil size test fuzz fuzz-build fuzz-regress gen check-gen clean flash check bootloaders
all: $(BUILD)/watschel.hex $(BUILD)/avr_sim size

$(BUILD)/watschel.elf: $(CORE) $(AVR_SRC) $(HDRS) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(CORE) $(AVR_SRC)

$(BUILD)/watschel.hex: $(BUILD)/watschel.elf
	avr-objcopy -O ihex -R .eeprom $< $@

# Flash = .text + .data; static RAM = .data + .bss (the stack gets the rest of the 2048 bytes).
# The deepest call path uses about 112 bytes of stack and STATUS must show >= 100 never used: the
# build fails below STACK_MIN (raise sequence.max_keyframes only while this passes).
STACK_MIN := 230
size: $(BUILD)/watschel.elf
	@avr-size -A $< | awk -v min=$(STACK_MIN) '/^\.text/{t=$$2} /^\.data/{d=$$2} /^\.bss/{b=$$2} \
	END{printf "flash: %d of 32768 bytes (%.1f%%)\nram: %d of 2048 bytes static (%.1f%%), %d left for the stack\n", \
	t+d, 100*(t+d)/32768, d+b, 100*(d+b)/2048, 2048-d-b; \
	if (2048-d-b < min) {printf "error: under %d bytes left for the stack (sequence.max_keyframes too high?)\n", min; exit 1}}'

$(BUILD)/avr_sim: sim/avr_sim.c | $(BUILD)
	$(CC) $(SIM_CFLAGS) -o $@ $< $(SIM_LIBS)

# Firmware in the loop: the ELF on libsimavr, stepped from Python (ctypes), docs/sim.md.
fil: $(BUILD)/libwatschel_fil.so $(BUILD)/watschel.elf
$(BUILD)/libwatschel_fil.so: sim/fil.c | $(BUILD)
	$(CC) $(SIM_CFLAGS) -fPIC -shared -o $@ $< $(SIM_LIBS)

$(BUILD)/test_core: test/test_core.c $(CORE) $(HDRS) | $(BUILD)
	$(CC) $(HOST_CFLAGS) -fsanitize=address,undefined -o $@ test/test_core.c $(CORE)

$(BUILD)/play_frames: test/play_frames.c test/host_hal.h $(CORE) $(HDRS) | $(BUILD)
	$(CC) $(HOST_CFLAGS) -fsanitize=address,undefined -o $@ test/play_frames.c $(CORE)

test: $(BUILD)/test_core
	$(BUILD)/test_core

# The core is instrumented for coverage; the harness (its oracles, the reference parser) is not.
FUZZ_CFLAGS := -g -O1 -Icore -Igen -fsanitize=address,undefined -fno-sanitize-recover=all
FUZZ_OBJ := $(patsubst core/%.c,$(BUILD)/fuzz-%.o,$(CORE))
$(BUILD)/fuzz-%.o: core/%.c $(HDRS) | $(BUILD)
	clang $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -c -o $@ $<
$(BUILD)/fuzz_harness.o: fuzz/fuzz_parser.c $(HDRS) test/host_hal.h | $(BUILD)
	clang $(FUZZ_CFLAGS) -c -o $@ $<
$(BUILD)/fuzz_parser: $(BUILD)/fuzz_harness.o $(FUZZ_OBJ)
	clang $(FUZZ_CFLAGS) -fsanitize=fuzzer -o $@ $^

fuzz-build: $(BUILD)/fuzz_parser

# New inputs go to build/corpus; fuzz/corpus (committed) and the generated seeds are read only.
fuzz: $(BUILD)/fuzz_parser
	mkdir -p $(BUILD)/corpus
	$(PYTHON) fuzz/make_seeds.py $(BUILD)/seeds
	$(BUILD)/fuzz_parser -max_total_time=$(FUZZ_SECONDS) -max_len=$(FUZZ_MAX_LEN) -print_final_stats=1 \
		-artifact_prefix=$(BUILD)/ $(BUILD)/corpus fuzz/corpus $(BUILD)/seeds

fuzz-regress: $(BUILD)/fuzz_parser
	$(BUILD)/fuzz_parser $(sort $(wildcard fuzz/corpus/*.bin))

gen:
	$(PYTHON) tools/gen_config.py

check-gen:
	$(PYTHON) tools/gen_config.py --check

# --- flash and check: avrdude -c arduino (STK500v1) through the bootloader over the USB serial port.
# BOOTLOADER=new: Optiboot, 115200 baud (Nanos sold since 2018, the Uno; the Arduino IDE's "ATmega328P").
# BOOTLOADER=old: ATmegaBOOT, 57600 baud (older Nanos and most clones; the IDE's "ATmega328P (Old
# Bootloader)"). If `make check` gets no answer at one, try the other. BAUD=... overrides both.
PORT ?=
BOOTLOADER ?= new
BAUD_new := 115200
BAUD_old := 57600
BAUD ?= $(BAUD_$(BOOTLOADER))
AVRDUDE ?= avrdude
AVRDUDE_ARGS = -c arduino -p m328p -P $(PORT) -b $(BAUD)
SIGNATURE_M328P := 1e950f
define need_port
$(if $(PORT),,$(error PORT is not set: make -C firmware $@ PORT=/dev/ttyUSB0 (the Nano's serial port: ls /dev/ttyUSB* /dev/ttyACM*)))
$(if $(BAUD_$(BOOTLOADER)),,$(error BOOTLOADER=$(BOOTLOADER) is neither new (Optiboot, 115200 baud) nor old (ATmegaBOOT, 57600 baud)))
@command -v $(AVRDUDE) >/dev/null || { echo "$@: $(AVRDUDE) not found: apt-get install avrdude" >&2; exit 1; }
endef

# -D: no chip erase (the bootloader erases each page as it writes it); avrdude verifies what it wrote.
flash: $(BUILD)/watschel.hex
	$(need_port)
	$(AVRDUDE) $(AVRDUDE_ARGS) -D -U flash:w:$<:i

# -n: nothing is written; -F: go on past a wrong signature, so that it is printed and named here.
check:
	$(need_port)
	@out=$$($(AVRDUDE) $(AVRDUDE_ARGS) -F -n 2>&1); \
	sig=$$(printf '%s\n' "$$out" | sed -n 's/.*ignature = 0x\([0-9a-fA-F]*\).*/\1/p' | head -n 1); \
	if [ -z "$$sig" ]; then \
	  printf '%s\n' "$$out" | grep -i 'error' | head -n 3 >&2; \
	  echo "check: no bootloader answered on $(PORT) at $(BAUD) baud: is it the Nano's port, is nothing else" \
	    "using it? try BOOTLOADER=$(if $(filter old,$(BOOTLOADER)),new,old)" >&2; exit 1; fi; \
	guess=$$(printf '%s\n' "$$out" | sed -n 's/.*ignature = 0x[0-9a-fA-F]* *(\(.*\)).*/\1/p' | head -n 1); \
	if [ "$$sig" = "$(SIGNATURE_M328P)" ]; then \
	  echo "check: signature $$sig on $(PORT) at $(BAUD) baud: an ATmega328P; nothing was written"; \
	else \
	  echo "check: signature $$sig on $(PORT) ($${guess:-unknown part}) is not an ATmega328P ($(SIGNATURE_M328P)): this firmware is built for the ATmega328P" >&2; exit 1; fi

# --- the emulator's bootloaders (firmware/sim/avr_sim --bootloader), from Debian's arduino-core-avr.
# Optiboot 4.4 (the Nano's "new" bootloader, LED_START_FLASHES=3, 115200 baud) built from the
# package's source with flags that fit its 512-byte boot section under gcc-avr 5.4: the package's
# own optiboot_atmega328.hex is 532 bytes, 20 of them past the end of the flash. ATmegaBOOT (the old
# one, 57600 baud) and the ATmega168's (a chip of another signature) are used as shipped.
ARDUINO_BOOT ?= /usr/share/arduino/hardware/arduino/avr/bootloaders
OPTIBOOT_CFLAGS := -Os -fno-inline-small-functions -fno-split-wide-types -mrelax -fno-jump-tables \
	-fno-tree-scev-cprop -ffunction-sections -fdata-sections -fno-move-loop-invariants -mmcu=$(MCU) \
	-DF_CPU=16000000L -DLED_START_FLASHES=3 -DBAUD_RATE=115200 -Wl,--section-start=.text=0x7e00 \
	-Wl,--section-start=.version=0x7ffe -Wl,--relax -Wl,--gc-sections -nostartfiles -nostdlib
$(BUILD)/optiboot_atmega328.hex: $(ARDUINO_BOOT)/optiboot/optiboot.c | $(BUILD)
	avr-gcc $(OPTIBOOT_CFLAGS) -o $(BUILD)/optiboot_atmega328.elf $<
	@avr-size -A $(BUILD)/optiboot_atmega328.elf | awk '/^\.text/{ if ($$2 > 510) {printf "error: Optiboot is %d bytes, over the 510 before its version word\n", $$2; exit 1} }'
	avr-objcopy -O ihex -R .eeprom $(BUILD)/optiboot_atmega328.elf $@.tmp
	grep -v '^:04000003' $@.tmp > $@ && rm $@.tmp
# (record type 03, the start address, is dropped: simavr's HEX reader does not know it)
$(BUILD)/ATmegaBOOT_atmega328.hex: $(ARDUINO_BOOT)/atmega/ATmegaBOOT_168_atmega328.hex | $(BUILD)
	grep -v '^:04000003' $< > $@
$(BUILD)/ATmegaBOOT_atmega168.hex: $(ARDUINO_BOOT)/atmega/ATmegaBOOT_168_diecimila.hex | $(BUILD)
	grep -v '^:04000003' $< > $@
bootloaders: $(BUILD)/optiboot_atmega328.hex $(BUILD)/ATmegaBOOT_atmega328.hex $(BUILD)/ATmegaBOOT_atmega168.hex

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
