// A Port that carries frames in packets (UDP datagrams, ESP-NOW payloads) instead of a byte
// stream: every packet holds one or more complete frames, each with its 0x00 delimiter, and
// nothing else.
//
// Owns packing (as many whole frames as fit a packet), the drop-and-count when the radio
// refuses a packet, and unpacking received packets into command bytes. Must not block, touch
// a radio itself (PacketLink does) or change a frame.
#ifndef ARMCAP_PACKET_PORT_H
#define ARMCAP_PACKET_PORT_H

#include <stddef.h>
#include <stdint.h>

#include "frame_encoder.h"
#include "out_queue.h"
#include "wireless.h"

namespace armcap {

/// A packet transport as a PacketPort uses it (UDP socket to the host, ESP-NOW to a dongle).
class PacketLink {
 public:
  /// Outcome of one send.
  enum SendResult {
    SENT = 0,    ///< handed to the radio
    BUSY = 1,    ///< radio queue full: try the same bytes again later, nothing lost
    FAILED = 2,  ///< refused (no route, not connected): the packet is lost
  };
  virtual ~PacketLink() {}
  /// Hand one packet to the radio; never waits.
  virtual SendResult send_packet(const uint8_t* data, size_t len) = 0;
  /// Copy the next received packet into `buf` (`cap` bytes); its length, or 0 if none.
  virtual size_t receive_packet(uint8_t* buf, size_t cap) = 0;
};

/// Counters of a PacketPort, cumulative.
struct PacketStats {
  uint32_t packets_sent;
  uint32_t frames_sent;
  uint32_t frames_dropped;   ///< in refused packets, too big for a packet, or cut by a link loss
  uint32_t busy;             ///< sends the radio deferred
};

/// Frames in, packets out (and packets in, command bytes out).
class PacketPort : public Port {
 public:
  /// Largest packet any link takes (a UDP datagram that needs no IP fragmentation).
  static const size_t MAX_PACKET = UDP_MAX_DATAGRAM;
  /// Outgoing buffer: one full packet plus one frame that did not fit it.
  static const size_t BUFFER = MAX_PACKET + MAX_WIRE;

  PacketPort();
  /// Use `link`, packing at most `max_packet` (<= MAX_PACKET) bytes per packet.
  void begin(PacketLink* link, size_t max_packet);
  /// Link state as the firmware sees it; going down forgets what is buffered (counted).
  void set_connected(bool up);
  bool connected() { return up_; }
  size_t writable();
  size_t write(const uint8_t* data, size_t len);
  int read_byte();
  /// Send every complete frame buffered, in as few packets as possible. Call once per loop.
  void flush();
  const PacketStats& stats() const { return stats_; }

 private:
  void send_ready(bool all);
  size_t take_len() const;
  static size_t count_frames(const uint8_t* p, size_t n);
  void drop_front(size_t n);
  PacketLink* link_;
  size_t max_packet_;
  bool up_;
  uint8_t out_[BUFFER];
  size_t used_;      // bytes buffered
  size_t complete_;  // of which whole frames (up to the last delimiter)
  uint8_t in_[MAX_PACKET];
  size_t in_len_;
  size_t in_pos_;
  bool in_ended_;  // the last byte handed out was a delimiter (or nothing yet)
  PacketStats stats_;
};

}  // namespace armcap

#endif
