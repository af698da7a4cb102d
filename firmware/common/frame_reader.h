// Incremental reader of armcap frames from a byte stream or a packet: COBS between 0x00
// delimiters, length and CRC checked, any direction (host commands, board frames).
//
// Owns only framing: what a frame means is the caller's. Fixed buffers, no allocation, never
// blocks. Must not touch hardware. (The Due's CommandParser is the small-command special case.)
#ifndef ARMCAP_FRAME_READER_H
#define ARMCAP_FRAME_READER_H

#include <stddef.h>
#include <stdint.h>

#include "frame_encoder.h"

namespace armcap {

/// Counters of a FrameReader, cumulative.
struct ReaderStats {
  uint32_t frames;          ///< CRC-valid frames delivered
  uint32_t framing_errors;  ///< bad COBS, too short/long, or cut off by reset()
  uint32_t crc_errors;      ///< well-framed but CRC mismatch
};

/// Splits bytes into CRC-checked decoded frames.
class FrameReader {
 public:
  /// Largest encoded frame without its delimiter.
  static const size_t MAX_ENCODED = MAX_WIRE - 1;

  FrameReader();
  /// Feed one byte; true when it completed a CRC-valid frame (see frame()/frame_len()).
  bool feed(uint8_t b);
  /// Forget a partial frame (a packet ended without its delimiter); counted as framing.
  void reset();
  /// The last frame completed by feed(): proto, type, link_seq, payload, CRC.
  const uint8_t* frame() const { return dec_; }
  size_t frame_len() const { return dec_len_; }
  const ReaderStats& stats() const { return stats_; }

 private:
  bool finish();
  uint8_t buf_[MAX_ENCODED];
  size_t len_;
  bool overlong_;
  uint8_t dec_[MAX_FRAME];
  size_t dec_len_;
  ReaderStats stats_;
};

/// The parts of a decoded frame (no copy: pointers into it).
struct FrameView {
  uint8_t proto;
  uint8_t type;
  uint16_t link_seq;
  const uint8_t* payload;
  size_t payload_len;
};

/// Split a CRC-checked decoded frame into its parts; false if shorter than FRAME_OVERHEAD.
bool view_frame(const uint8_t* frame, size_t len, FrameView& out);

/// True if `frame` (decoded, with CRC) is FRAME_OVERHEAD..MAX_FRAME bytes and its CRC holds.
bool frame_crc_ok(const uint8_t* frame, size_t len);

}  // namespace armcap

#endif
