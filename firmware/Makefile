# Host builds of the firmware (no board needed). `make test` runs the C++ unit tests;
# `cargo test --test firmware` runs them too (firmware_crosslang, firmware_sim, firmware_wireless),
# plus the Rust cross-checks.
CXX ?= g++
CXXFLAGS ?= -std=c++11 -Wall -Wextra -Werror -O1
BUILD ?= build
COMMON = common
SKETCH = armcap_due
CORE = $(COMMON)/frame_encoder.cpp $(COMMON)/out_queue.cpp
SENSORS = $(COMMON)/i2c_bus.cpp $(COMMON)/mag.cpp $(COMMON)/imu.cpp $(COMMON)/firmware.cpp
FIRMWARE = $(CORE) $(SENSORS)
WIRELESS = $(COMMON)/wireless.cpp $(COMMON)/frame_reader.cpp $(COMMON)/packet_port.cpp
BOARD = armcap_esp32/sender.cpp armcap_esp32/link_supervisor.cpp
DONGLE = armcap_dongle/dongle.cpp
STANDINS = host/host_core.cpp host/fake_i2c.cpp host/MPU6050_6Axis_MotionApps20.cpp
RADIO_FAKES = host/fake_radio.cpp
HEADERS = $(COMMON)/*.h host/*.h $(SKETCH)/*.h armcap_esp32/*.h armcap_dongle/*.h test/*.h
# The sketch sees the shared library and the host stand-ins, as the Arduino builder would.
HOST_INCLUDES = -Ihost -I$(COMMON) -I$(SKETCH)
# The ESP32 cores and their host runs: shared library, board and dongle cores, fakes.
WIRELESS_INCLUDES = -Ihost -I$(COMMON) -Iarmcap_esp32 -Iarmcap_dongle

# Cross-compile check of every board-independent source (`make cross`, or ./cross.sh):
# the Due side (shared library + the sketch, three- and five-sensor tables) for the SAM3X8E
# against the host stand-in headers, the ESP32 side (shared library + board and dongle cores)
# for an ESP32-C3 against the minimal stubs in cross/esp32. Compile only, no link: the
# Arduino glue (.ino of the ESP32 sketches) needs the real ESP32 core.
ARM_CXX ?= arm-none-eabi-g++
RV_CXX ?= riscv64-unknown-elf-g++
CROSS_COMMON = -std=gnu++11 -Wall -Wextra -Werror -Os -fno-exceptions -fno-rtti
ARM_FLAGS = -mcpu=cortex-m3 -mthumb $(CROSS_COMMON)
RV_FLAGS = -march=rv32imc -mabi=ilp32 --specs=picolibc.specs $(CROSS_COMMON)
PORTABLE = $(sort $(wildcard $(COMMON)/*.cpp))
ESP32_BOARD = $(sort $(wildcard armcap_esp32/*.cpp))
ESP32_DONGLE = $(sort $(wildcard armcap_dongle/*.cpp))
CROSS_DUE = $(BUILD)/cross/due
CROSS_ESP = $(BUILD)/cross/esp32c3
DUE_OBJS = $(patsubst $(COMMON)/%.cpp,$(CROSS_DUE)/%.o,$(PORTABLE)) \
	$(CROSS_DUE)/armcap_due_3.o $(CROSS_DUE)/armcap_due_5.o
ESP_OBJS = $(patsubst $(COMMON)/%.cpp,$(CROSS_ESP)/%.o,$(PORTABLE)) \
	$(patsubst armcap_esp32/%.cpp,$(CROSS_ESP)/%.o,$(ESP32_BOARD)) \
	$(patsubst armcap_dongle/%.cpp,$(CROSS_ESP)/%.o,$(ESP32_DONGLE))
ESP_INCLUDES = -Icross/esp32 -I$(COMMON) -Iarmcap_esp32 -Iarmcap_dongle
ALL_HEADERS = $(HEADERS) armcap_esp32/*.h armcap_dongle/*.h cross/esp32/*.h

.PHONY: all test sim sim5 board-sim espnow-sim cross cross-due cross-esp32 clean
all: test $(BUILD)/emit_frames $(BUILD)/parse_commands $(BUILD)/sim $(BUILD)/sim5 \
	$(BUILD)/board_sim $(BUILD)/espnow_sim

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/test_encoder: test/test_encoder.cpp $(CORE) $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ test/test_encoder.cpp $(CORE)

$(BUILD)/test_wireless: test/test_wireless.cpp $(CORE) $(WIRELESS) $(BOARD) $(DONGLE) $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) $(WIRELESS_INCLUDES) -o $@ test/test_wireless.cpp $(CORE) $(WIRELESS) \
		armcap_esp32/link_supervisor.cpp $(DONGLE)

$(BUILD)/test_boards: test/test_boards.cpp $(FIRMWARE) $(WIRELESS) $(BOARD) $(STANDINS) $(RADIO_FAKES) $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) $(WIRELESS_INCLUDES) -o $@ test/test_boards.cpp $(FIRMWARE) $(WIRELESS) \
		$(BOARD) $(STANDINS) $(RADIO_FAKES)

# The ESP32 board core in Wi-Fi UDP mode, and three ESP-NOW boards with the dongle, against
# the fakes (tests/firmware_wireless.rs runs and decodes them).
$(BUILD)/board_sim: host/board_sim.cpp $(FIRMWARE) $(WIRELESS) $(BOARD) $(STANDINS) $(RADIO_FAKES) $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) $(WIRELESS_INCLUDES) -o $@ host/board_sim.cpp $(FIRMWARE) $(WIRELESS) \
		$(BOARD) $(STANDINS) $(RADIO_FAKES)

$(BUILD)/espnow_sim: host/espnow_sim.cpp $(FIRMWARE) $(WIRELESS) $(BOARD) $(DONGLE) $(STANDINS) $(RADIO_FAKES) $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) $(WIRELESS_INCLUDES) -o $@ host/espnow_sim.cpp $(FIRMWARE) $(WIRELESS) \
		$(BOARD) $(DONGLE) $(STANDINS) $(RADIO_FAKES)

$(BUILD)/emit_frames: host/emit_frames.cpp $(CORE) $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ host/emit_frames.cpp $(CORE)

$(BUILD)/parse_commands: host/parse_commands.cpp $(CORE) $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ host/parse_commands.cpp $(CORE)

# The whole sketch (the .ino as C++, as the Arduino builder does) against the host stand-ins.
$(BUILD)/sim: $(SKETCH)/armcap_due.ino $(FIRMWARE) $(STANDINS) host/sim_main.cpp $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) $(HOST_INCLUDES) -include Arduino.h -x c++ $(SKETCH)/armcap_due.ino -x none \
		$(FIRMWARE) $(STANDINS) host/sim_main.cpp -o $@

# The same sketch built with the five-sensor table (both arms).
$(BUILD)/sim5: $(SKETCH)/armcap_due.ino $(FIRMWARE) $(STANDINS) host/sim_main.cpp $(HEADERS) | $(BUILD)
	$(CXX) $(CXXFLAGS) -DARMCAP_SENSORS=5 $(HOST_INCLUDES) -include Arduino.h -x c++ \
		$(SKETCH)/armcap_due.ino -x none $(FIRMWARE) $(STANDINS) host/sim_main.cpp -o $@

# Simulated 17 s runs; write usb.bin, uart.bin, truth.txt into $(BUILD)/sim-out (sim5-out).
sim: $(BUILD)/sim
	mkdir -p $(BUILD)/sim-out
	: > $(BUILD)/sim-out/commands.txt
	$(BUILD)/sim $(BUILD)/sim-out $(BUILD)/sim-out/commands.txt
	cat $(BUILD)/sim-out/truth.txt

board-sim: $(BUILD)/board_sim
	mkdir -p $(BUILD)/board-sim-out
	: > $(BUILD)/board-sim-out/commands.txt
	$(BUILD)/board_sim $(BUILD)/board-sim-out $(BUILD)/board-sim-out/commands.txt
	cat $(BUILD)/board-sim-out/truth.txt

espnow-sim: $(BUILD)/espnow_sim
	mkdir -p $(BUILD)/espnow-sim-out
	: > $(BUILD)/espnow-sim-out/commands.txt
	$(BUILD)/espnow_sim $(BUILD)/espnow-sim-out $(BUILD)/espnow-sim-out/commands.txt
	cat $(BUILD)/espnow-sim-out/truth.txt

sim5: $(BUILD)/sim5
	mkdir -p $(BUILD)/sim5-out
	: > $(BUILD)/sim5-out/commands.txt
	$(BUILD)/sim5 $(BUILD)/sim5-out $(BUILD)/sim5-out/commands.txt
	cat $(BUILD)/sim5-out/truth.txt

test: $(BUILD)/test_encoder $(BUILD)/test_wireless $(BUILD)/test_boards
	$(BUILD)/test_encoder
	$(BUILD)/test_wireless
	$(BUILD)/test_boards

cross: cross-due cross-esp32
cross-due: $(DUE_OBJS)
	@echo "cross-due: $(words $(DUE_OBJS)) objects, $(ARM_CXX) $(ARM_FLAGS): no warning"
cross-esp32: $(ESP_OBJS)
	@echo "cross-esp32: $(words $(ESP_OBJS)) objects, $(RV_CXX) $(RV_FLAGS): no warning"

$(CROSS_DUE) $(CROSS_ESP):
	mkdir -p $@

$(patsubst $(COMMON)/%.cpp,$(CROSS_DUE)/%.o,$(PORTABLE)): $(CROSS_DUE)/%.o: $(COMMON)/%.cpp $(ALL_HEADERS) | $(CROSS_DUE)
	$(ARM_CXX) $(ARM_FLAGS) -Ihost -I$(COMMON) -c $< -o $@

$(CROSS_DUE)/armcap_due_%.o: $(SKETCH)/armcap_due.ino $(ALL_HEADERS) | $(CROSS_DUE)
	$(ARM_CXX) $(ARM_FLAGS) -DARMCAP_SENSORS=$* $(HOST_INCLUDES) -include Arduino.h -x c++ -c $< -o $@

$(patsubst $(COMMON)/%.cpp,$(CROSS_ESP)/%.o,$(PORTABLE)): $(CROSS_ESP)/%.o: $(COMMON)/%.cpp $(ALL_HEADERS) | $(CROSS_ESP)
	$(RV_CXX) $(RV_FLAGS) $(ESP_INCLUDES) -c $< -o $@

$(patsubst armcap_esp32/%.cpp,$(CROSS_ESP)/%.o,$(ESP32_BOARD)): $(CROSS_ESP)/%.o: armcap_esp32/%.cpp $(ALL_HEADERS) | $(CROSS_ESP)
	$(RV_CXX) $(RV_FLAGS) $(ESP_INCLUDES) -c $< -o $@

$(patsubst armcap_dongle/%.cpp,$(CROSS_ESP)/%.o,$(ESP32_DONGLE)): $(CROSS_ESP)/%.o: armcap_dongle/%.cpp $(ALL_HEADERS) | $(CROSS_ESP)
	$(RV_CXX) $(RV_FLAGS) $(ESP_INCLUDES) -c $< -o $@

clean:
	rm -rf $(BUILD)
