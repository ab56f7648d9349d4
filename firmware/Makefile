# Builds the arm5 servo sketch for the Arduino Mega2560 with avr-gcc and Debian's Arduino
# core (arduino-core-avr), the emulated board (libsimavr) and the host-compiled unit tests.
#
#   make            build/arm5_servo.elf and build/arm5_servo.hex, and the emulator harness
#   make test       host unit tests of the parser and state machine (g++)
#   make upload PORT=/dev/ttyACM0   flash a real board with avrdude
#   make firmware CONFIG=path/arm5_config.h BUILD=build/variants/NAME
#                   the same firmware for another generated configuration header

ARDUINO_DIR ?= /usr/share/arduino/hardware/arduino/avr
CORE    := $(ARDUINO_DIR)/cores/arduino
VARIANT := $(ARDUINO_DIR)/variants/mega
MCU     := atmega2560
F_CPU   := 16000000L
BUILD   ?= build
CONFIG  ?=
CORE_BUILD ?= build/core
SKETCH  := arm5_servo
PORT    ?= /dev/ttyACM0

CC      := avr-gcc
CXX     := avr-g++
OBJCOPY := avr-objcopy
SIZE    := avr-size

DEFS    := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10819 -DARDUINO_AVR_MEGA2560 -DARDUINO_ARCH_AVR \
           -DDECIMAL_DIG=__DECIMAL_DIG__
INC     := -I$(CORE) -I$(VARIANT) -I$(SKETCH)
OPT     := -Os -g -ffunction-sections -fdata-sections -flto
CFLAGS  := $(DEFS) $(INC) $(OPT) -std=gnu11 -w
CXXFLAGS:= $(DEFS) $(INC) $(OPT) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -fpermissive -w
SKFLAGS := $(DEFS) $(INC) $(OPT) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -Wall -Wextra
LDFLAGS := -mmcu=$(MCU) -Os -flto -fuse-linker-plugin -Wl,--gc-sections

CORE_C   := $(wildcard $(CORE)/*.c)
CORE_CPP := $(wildcard $(CORE)/*.cpp)
CORE_S   := $(wildcard $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(CORE_BUILD)/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S))
SK_SRC   := $(wildcard $(SKETCH)/*.cpp)
SK_HDR   := $(wildcard $(SKETCH)/*.h) $(CONFIG)
ifneq ($(CONFIG),)
SKFLAGS_CFG := -DARM5_CONFIG_FILE='"$(abspath $(CONFIG))"'
endif
SK_OBJ   := $(patsubst $(SKETCH)/%.cpp,$(BUILD)/sketch/%.o,$(SK_SRC)) $(BUILD)/sketch/$(SKETCH).ino.o

SIM_BIN  := sim/build/arm5_sim
TEST_BIN := test/build/test_controller

.PHONY: all firmware sim test upload clean size

all: firmware sim

firmware: $(BUILD)/$(SKETCH).hex

sim: $(SIM_BIN)

$(CORE_BUILD)/%.c.o: $(CORE)/%.c
	@mkdir -p $(@D)
	$(CC) -c $(CFLAGS) $< -o $@
$(CORE_BUILD)/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(@D)
	$(CXX) -c $(CXXFLAGS) $< -o $@
$(CORE_BUILD)/%.S.o: $(CORE)/%.S
	@mkdir -p $(@D)
	$(CC) -c $(DEFS) $(INC) -x assembler-with-cpp $< -o $@
$(CORE_BUILD)/core.a: $(CORE_OBJ)
	avr-gcc-ar rcs $@ $^

# the sketch: the .ino is C++ with Arduino.h (included explicitly, so no preprocessing)
$(BUILD)/sketch/$(SKETCH).ino.o: $(SKETCH)/$(SKETCH).ino $(SK_HDR)
	@mkdir -p $(@D)
	$(CXX) -c $(SKFLAGS) $(SKFLAGS_CFG) -x c++ $< -o $@
$(BUILD)/sketch/%.o: $(SKETCH)/%.cpp $(SK_HDR)
	@mkdir -p $(@D)
	$(CXX) -c $(SKFLAGS) $(SKFLAGS_CFG) $< -o $@

$(BUILD)/$(SKETCH).elf: $(SK_OBJ) $(CORE_BUILD)/core.a
	$(CC) $(LDFLAGS) $(SK_OBJ) $(CORE_BUILD)/core.a -lm -o $@
$(BUILD)/$(SKETCH).hex: $(BUILD)/$(SKETCH).elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

size: $(BUILD)/$(SKETCH).elf
	$(SIZE) -C --mcu=$(MCU) $<

$(SIM_BIN): sim/arm5_sim.c
	@mkdir -p $(@D)
	gcc -O2 -Wall -Wextra -I/usr/include/simavr $< -o $@ -lsimavr -lutil -lm

$(TEST_BIN): test/test_controller.cpp $(SK_SRC) $(SK_HDR)
	@mkdir -p $(@D)
	g++ -O1 -g -Wall -Wextra -Werror -std=c++17 -fsanitize=address,undefined -I$(SKETCH) \
	    test/test_controller.cpp $(SK_SRC) -o $@

test: $(TEST_BIN)
	$(TEST_BIN) protocol/vectors.txt

upload: $(BUILD)/$(SKETCH).hex
	avrdude -p m2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD) sim/build test/build
