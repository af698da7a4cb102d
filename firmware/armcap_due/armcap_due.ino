// armcap firmware for the Arduino Due: three or five GY-87 boards (MPU6050 DMP +
// HMC5883L/QMC5883L), armcap frame protocol v1 on the native USB port (all fields) and the
// programming port (115200 baud, quaternions only). Wiring and the sensor table: config.h and
// README.md. The shared code is the armcap_common library in ../common (README: Build).
//
// This file owns only setup()/loop() and the three globals; the work is in firmware.cpp.
#include <Wire.h>
#include <armcap_common.h>

#include "config.h"
#include "firmware.h"
#include "ports.h"

armcap::UsbPort usb_port;
armcap::UartPort uart_port;
armcap::Firmware firmware;

void setup() {
  Serial.begin(armcap::PROGRAMMING_PORT_BAUD);
  SerialUSB.begin(0);  // baud ignored on the native port
  armcap::Port* const ports[] = {&usb_port, &uart_port};
  const bool raw_allowed[] = {true, false};
  TwoWire* const wires[armcap::BUS_COUNT] = {&Wire, &Wire1};
  firmware.begin(armcap::FIRMWARE_CONFIG, ports, raw_allowed, 2, wires);
}

void loop() { firmware.loop(); }
