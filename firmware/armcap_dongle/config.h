// Build-time configuration of the armcap ESP-NOW dongle: the channel it shares with the
// boards, its serial port and timings.
//
// Owns every value a user edits for the dongle. Plain C++11 (no Arduino headers). Must not
// hold logic.
#ifndef ARMCAP_DONGLE_CONFIG_H
#define ARMCAP_DONGLE_CONFIG_H

#include <stdint.h>

#include "dongle.h"

namespace armcap {
namespace dongle {

/// Firmware name and version sent in HELLO.
const char* const FIRMWARE_VERSION = "armcap-dongle-0.1.0";
/// Wi-Fi channel of the ESP-NOW boards (their ESPNOW_CHANNEL): 1, 6 or 11.
const uint8_t DONGLE_CHANNEL = 1;
/// Serial baud rate when the dongle's USB goes through a UART bridge (CP2102/CH340 boards);
/// ignored by native USB (ESP32-C3/S3 "USB CDC On Boot"). 5 boards x 100 Hz of full samples
/// are about 30 kB/s: 921600 baud carries 92 kB/s.
const uint32_t SERIAL_BAUD = 921600;
/// Serial transmit buffer, bytes (the loop writes only what fits, never waits).
const size_t SERIAL_TX_BUFFER = 4096;
/// HELLO period, ms (also when armcap opens the port).
const uint32_t HELLO_PERIOD_MS = 5000;
/// The dongle's own BOARD_STATUS period, ms.
const uint32_t STATUS_PERIOD_MS = 1000;

/// The values above, as the dongle core takes them.
const DongleConfig DONGLE_CONFIG = {FIRMWARE_VERSION, DONGLE_CHANNEL, HELLO_PERIOD_MS,
                                    STATUS_PERIOD_MS};

}  // namespace dongle
}  // namespace armcap

#endif
