// Non-blocking output queue between frame encoder and port, and the port interfaces.
//
// Owns the decision to keep or drop a frame when the host does not read: frames are queued
// whole or not at all, and samples may not use the reserve kept for HELLO/STATUS/LOG/PONG.
// Plain C++11; the port itself is behind the ByteSink/Port interfaces. Must not block, ever.
#ifndef ARMCAP_OUT_QUEUE_H
#define ARMCAP_OUT_QUEUE_H

#include <stddef.h>
#include <stdint.h>

namespace armcap {

/// Where queued bytes go; implementations must never block.
class ByteSink {
 public:
  virtual ~ByteSink() {}
  /// Bytes `write` accepts right now without blocking (0 = port busy or closed).
  virtual size_t writable() = 0;
  /// Write up to `writable()` bytes; returns the number taken.
  virtual size_t write(const uint8_t* data, size_t len) = 0;
};

/// A port as the firmware sees it (serial port, or a wireless board's packet link):
/// non-blocking both ways.
class Port : public ByteSink {
 public:
  /// True while a host holds the port open (always true for a UART: it cannot tell).
  virtual bool connected() = 0;
  /// Next received byte, or -1.
  virtual int read_byte() = 0;
};

/// Ring buffer of encoded frames with drop-and-count on overflow.
class OutQueue {
 public:
  /// Total ring size, bytes (about 0.4 s of 9-axis frames for three sensors at 100 Hz).
  static const size_t CAPACITY = 6144;
  /// Bytes samples may not use, so control frames still fit when samples pile up.
  static const size_t CONTROL_RESERVE = 1024;

  OutQueue() : head_(0), tail_(0), used_(0), dropped_samples_(0), dropped_control_(0) {}
  /// Queue one whole frame; false (and counted) if it does not fit.
  bool push(const uint8_t* frame, size_t len, bool control);
  /// Move as many bytes as the sink takes now; returns bytes moved.
  size_t pump(ByteSink& sink);
  size_t used() const { return used_; }
  uint32_t dropped_samples() const { return dropped_samples_; }
  uint32_t dropped_control() const { return dropped_control_; }
  /// Forget everything queued (e.g. the host closed the port).
  void clear() { head_ = tail_ = used_ = 0; }

 private:
  uint8_t buf_[CAPACITY];
  size_t head_;  // next write
  size_t tail_;  // next read
  size_t used_;
  uint32_t dropped_samples_;
  uint32_t dropped_control_;
};

}  // namespace armcap

#endif
