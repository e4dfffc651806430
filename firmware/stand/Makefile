# The stand's firmware (ATmega2560, avr-gcc) and its emulator harness (simavr), into build/.
#   make            both;   make flash PORT=/dev/ttyACM0   program a Mega 2560 with avrdude
MCU := atmega2560
F_CPU := 16000000UL
BUILD := build
AVR_CC := avr-gcc
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu11 -Wall -Wextra -Werror -ffunction-sections -fdata-sections
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections -lm
SRC := $(wildcard src/*.c)
HDR := $(wildcard src/*.h)
HARNESS_CFLAGS := -O2 -Wall -Wextra $(shell pkg-config --cflags simavr simavrparts 2>/dev/null) -I/usr/include/simavr
HARNESS_LIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf -lpthread -lutil -lm

.PHONY: all size flash clean
all: $(BUILD)/stand.hex $(BUILD)/stand_harness size

$(BUILD)/stand.elf: $(SRC) $(HDR) Makefile
	@mkdir -p $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) -o $@ $(SRC) $(AVR_LDFLAGS)

$(BUILD)/stand.hex: $(BUILD)/stand.elf
	avr-objcopy -O ihex -R .eeprom $< $@

$(BUILD)/stand_harness: harness/stand_harness.c Makefile
	@mkdir -p $(BUILD)
	cc $(HARNESS_CFLAGS) -o $@ $< $(HARNESS_LIBS)

# flash and RAM use against the ATmega2560's 256 KB flash and 8 KB SRAM (tests/firmware checks it)
size: $(BUILD)/stand.elf
	@avr-size --format=avr --mcu=$(MCU) $< | grep -E 'Program|Data'

flash: $(BUILD)/stand.hex
	avrdude -p m2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
