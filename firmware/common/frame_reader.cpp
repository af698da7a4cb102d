// Incremental frame reader (see frame_reader.h).
#include "frame_reader.h"

#include <string.h>

namespace armcap {

FrameReader::FrameReader() : len_(0), overlong_(false), dec_len_(0) {
  memset(&stats_, 0, sizeof stats_);
}

bool FrameReader::feed(uint8_t b) {
  if (b != 0) {
    if (len_ < MAX_ENCODED) {
      buf_[len_++] = b;
    } else {
      overlong_ = true;
    }
    return false;
  }
  return finish();
}

void FrameReader::reset() {
  if (len_ > 0 || overlong_) ++stats_.framing_errors;
  len_ = 0;
  overlong_ = false;
}

bool FrameReader::finish() {
  const bool overlong = overlong_;
  const size_t n = len_;
  len_ = 0;
  overlong_ = false;
  if (n == 0 && !overlong) return false;  // empty frame: a separator
  size_t dlen = 0;
  if (overlong || !cobs_decode(buf_, n, dec_, sizeof dec_, &dlen) || dlen < FRAME_OVERHEAD) {
    ++stats_.framing_errors;
    return false;
  }
  if (!frame_crc_ok(dec_, dlen)) {
    ++stats_.crc_errors;
    return false;
  }
  dec_len_ = dlen;
  ++stats_.frames;
  return true;
}

bool frame_crc_ok(const uint8_t* frame, size_t len) {
  if (len < FRAME_OVERHEAD || len > MAX_FRAME) return false;
  return crc16_ccitt_false(frame, len - FRAME_CRC) == get_u16(frame + len - FRAME_CRC);
}

bool view_frame(const uint8_t* frame, size_t len, FrameView& out) {
  if (len < FRAME_OVERHEAD) return false;
  out.proto = frame[0];
  out.type = frame[1];
  out.link_seq = get_u16(frame + 2);
  out.payload = frame + FRAME_HEADER;
  out.payload_len = len - FRAME_OVERHEAD;
  return true;
}

}  // namespace armcap
