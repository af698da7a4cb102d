// The armcap_common library: sensor firmware and frame protocol shared by every armcap board.
//
// Owns nothing itself: sketches include it first so the Arduino builder finds this library
// (the headers below have generic names). Must not include board-specific headers.
#ifndef ARMCAP_COMMON_H
#define ARMCAP_COMMON_H

#include "firmware.h"
#include "firmware_config.h"
#include "frame_encoder.h"
#include "out_queue.h"

#endif
