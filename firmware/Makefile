# Host builds of the firmware (no board needed). `make test` runs the C++ unit tests;
# `cargo test --test firmware firmware_crosslang` runs them too, plus the Rust cross-checks.
CXX ?= g++
CXXFLAGS ?= -std=c++11 -Wall -Wextra -Werror -O1
BUILD ?= build
SKETCH = armcap_due
CORE = $(SKETCH)/frame_encoder.cpp $(SKETCH)/out_queue.cpp
FIRMWARE = $(CORE) $(SKETCH)/i2c_bus.cpp $(SKETCH)/mag.cpp $(SKETCH)/imu.cpp $(SKETCH)/firmware.cpp
STANDINS = host/host_core.cpp host/fake_i2c.cpp host/MPU6050_6Axis_MotionApps20.cpp

.PHONY: all test sim clean
all: test $(BUILD)/emit_frames $(BUILD)/parse_commands $(BUILD)/sim

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/test_encoder: test/test_encoder.cpp $(CORE) $(SKETCH)/*.h | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ test/test_encoder.cpp $(CORE)

$(BUILD)/emit_frames: host/emit_frames.cpp $(CORE) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ host/emit_frames.cpp $(CORE)

$(BUILD)/parse_commands: host/parse_commands.cpp $(CORE) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ host/parse_commands.cpp $(CORE)

# The whole sketch (the .ino as C++, as the Arduino builder does) against the host stand-ins.
$(BUILD)/sim: $(SKETCH)/armcap_due.ino $(FIRMWARE) $(STANDINS) host/sim_main.cpp host/*.h $(SKETCH)/*.h | $(BUILD)
	$(CXX) $(CXXFLAGS) -Ihost -include Arduino.h -x c++ $(SKETCH)/armcap_due.ino -x none \
		$(FIRMWARE) $(STANDINS) host/sim_main.cpp -o $@

# Simulated 17 s run; writes usb.bin, uart.bin, truth.txt into $(BUILD)/sim-out.
sim: $(BUILD)/sim
	mkdir -p $(BUILD)/sim-out
	: > $(BUILD)/sim-out/commands.txt
	$(BUILD)/sim $(BUILD)/sim-out $(BUILD)/sim-out/commands.txt
	cat $(BUILD)/sim-out/truth.txt

test: $(BUILD)/test_encoder
	$(BUILD)/test_encoder

clean:
	rm -rf $(BUILD)
