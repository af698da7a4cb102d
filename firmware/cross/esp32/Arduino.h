// Minimal Arduino declarations for the cross-compile check of the portable ESP32 sources
// (`make cross`): exactly what they call, with the Arduino-ESP32 signatures. Not a core:
// nothing is defined, nothing links. Must not grow beyond what the portable code uses.
#ifndef ARMCAP_CROSS_ARDUINO_H
#define ARMCAP_CROSS_ARDUINO_H

#include <stddef.h>
#include <stdint.h>

unsigned long millis();
unsigned long micros();
void delay(uint32_t ms);

#endif
