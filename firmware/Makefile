# Watschel firmware (ATmega328P, 16 MHz), its host unit tests, fuzzer and simavr harness.
#   make            ELF + HEX (prints flash/RAM use) and the emulator harness build/avr_sim
#   make test       host unit tests of the portable core
#   make build/play_frames   the core's pulses per frame for sequences on stdin (tests/test_frames.py)
#   make fuzz       frame parser + command handling under libFuzzer, ASan/UBSan (FUZZ_SECONDS=600)
#   make fuzz-regress  every input of fuzz/corpus/ once (the request sequences of past bugs)
#   make gen        regenerate gen/ws_config.h from ../config (check-gen: fail if out of date)
#   make fil        build/libwatschel_fil.so: the chip in lockstep with the twin (watschel_sim.firmware)
MCU := atmega328p
F_CPU := 16000000UL
BUILD := build
PYTHON ?= $(if $(wildcard ../.venv/bin/python),../.venv/bin/python,python3)
FUZZ_SECONDS ?= 600
FUZZ_MAX_LEN ?= 512

CORE := core/ws_crc.c core/ws_parser.c core/ws_store.c core/ws_player.c core/ws_adapt.c core/ws_app.c
AVR_SRC := avr/main.c avr/uart.c avr/servo.c avr/twi.c
HDRS := $(wildcard core/*.h avr/*.h) gen/ws_config.h
INC := -Icore -Igen -Iavr

AVR_CC := avr-gcc
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu99 -Wall -Wextra -Werror -ffunction-sections \
	-fdata-sections -fshort-enums $(INC)
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections
HOST_CFLAGS := -std=c99 -O1 -g -Wall -Wextra -Werror -Icore -Igen
SIM_CFLAGS := -std=gnu99 -O2 -Wall -Wextra $(shell pkg-config --cflags simavr 2>/dev/null)
SIM_LIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf -lutil -lpthread

.PHONY: all fil size test fuzz fuzz-build fuzz-regress gen check-gen clean
all: $(BUILD)/watschel.hex $(BUILD)/avr_sim size

$(BUILD)/watschel.elf: $(CORE) $(AVR_SRC) $(HDRS) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(CORE) $(AVR_SRC)

$(BUILD)/watschel.hex: $(BUILD)/watschel.elf
	avr-objcopy -O ihex -R .eeprom $< $@

# Flash = .text + .data; static RAM = .data + .bss (the stack gets the rest of the 2048 bytes).
# The deepest call path uses about 112 bytes of stack (plus an interrupt's pushes) and STATUS shows how
# much was never used: the build fails below STACK_MIN left for the stack, 200 since the IMU (issue 14:
# at least 200 B stay; raise sequence.max_keyframes only while this passes).
STACK_MIN := 200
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

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
