// armcap frame protocol v1: CRC-16/CCITT-FALSE, COBS, frame and payload layout.
//
// Owns the byte layout of every message the firmware sends and the parsing of host commands.
// Plain C++11 without Arduino headers, so the host compiles and tests it with g++.
// Must not touch hardware, clocks or serial ports. Spec: shared/specs/wire-protocol.md section 1.
#ifndef ARMCAP_FRAME_ENCODER_H
#define ARMCAP_FRAME_ENCODER_H

#include <stddef.h>
#include <stdint.h>

namespace armcap {

/// Protocol version byte (offset 0 of every frame).
const uint8_t PROTO_V1 = 0x01;
/// Largest decoded frame, bytes (header + payload + CRC).
const size_t MAX_FRAME = 255;
/// Header bytes: proto, type, link_seq.
const size_t FRAME_HEADER = 4;
/// CRC bytes at the end of a frame.
const size_t FRAME_CRC = 2;
/// Header (proto, type, link_seq) plus CRC.
const size_t FRAME_OVERHEAD = FRAME_HEADER + FRAME_CRC;
/// Largest payload that fits a frame.
const size_t MAX_PAYLOAD = MAX_FRAME - FRAME_OVERHEAD;
/// Largest encoded frame on the wire: COBS adds one code byte per 254 data bytes (+1), then 0x00.
const size_t MAX_WIRE = MAX_FRAME + MAX_FRAME / 254 + 2;
/// Longest LOG text (level byte takes one payload byte).
const size_t MAX_LOG_TEXT = MAX_PAYLOAD - 1;
/// Longest firmware version string in HELLO (same cap as the host encoder).
const size_t MAX_FW_NAME = 64;

/// Message type codes.
namespace msg {
const uint8_t HELLO = 0x01;
const uint8_t PONG = 0x04;
const uint8_t SAMPLE = 0x10;
const uint8_t STATUS = 0x20;
const uint8_t LOG = 0x30;
const uint8_t HELLO_REQ = 0x80;
const uint8_t STREAM = 0x81;
const uint8_t SET_FIELDS = 0x82;
const uint8_t PING = 0x84;
// Wireless boards (docs/PROTOCOLS.md, "Wireless"): layouts in wireless.h.
/// Device -> host: battery, radio signal, reconnects, uptime, frames the device dropped.
const uint8_t BOARD_STATUS = 0x21;
/// Dongle -> host: one board's complete frame, tagged with its MAC, RSSI and receive time.
const uint8_t FORWARD = 0x40;
/// Host -> dongle: one complete host command frame for one board (or all).
const uint8_t SEND_TO = 0x86;
}  // namespace msg

/// SAMPLE `fields` bits.
namespace field {
const uint8_t QUAT = 0x01;
const uint8_t ACCEL = 0x02;
const uint8_t GYRO = 0x04;
const uint8_t MAG = 0x08;
/// Every defined field bit.
const uint8_t ALL = QUAT | ACCEL | GYRO | MAG;
}  // namespace field

/// SAMPLE `flags` bits.
namespace flag {
const uint8_t MAG_STALE = 0x01;
const uint8_t FIFO_OVERFLOW = 0x02;
const uint8_t SETTLING = 0x04;
const uint8_t SATURATED = 0x08;
}  // namespace flag

/// STATUS `state` values.
namespace state {
const uint8_t ABSENT = 0;
const uint8_t INIT = 1;
const uint8_t SETTLING = 2;
const uint8_t OK = 3;
const uint8_t ERROR = 4;
}  // namespace state

/// STATUS `err` values (1 and 2 are the DMP init codes themselves).
namespace err {
const uint8_t NONE = 0x00;
const uint8_t I2C_NACK = 0x10;
const uint8_t WHO_AM_I = 0x11;
const uint8_t MAG_MISSING = 0x12;
const uint8_t FIFO_OVERFLOW = 0x13;
}  // namespace err

/// LOG levels.
namespace level {
const uint8_t ERROR = 0;
const uint8_t WARN = 1;
const uint8_t INFO = 2;
const uint8_t DEBUG = 3;
const uint8_t TRACE = 4;
}  // namespace level

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0).
uint16_t crc16_ccitt_false(const uint8_t* data, size_t len);

/// COBS-encode `len` bytes into `out` (no delimiter); returns the bytes written.
/// `out` must hold `len + len / 254 + 1` bytes.
size_t cobs_encode(const uint8_t* data, size_t len, uint8_t* out);

/// COBS-decode one frame (without delimiter) into `out` (capacity `cap`).
/// Returns false if the encoding is invalid or does not fit; `*out_len` gets the length.
bool cobs_decode(const uint8_t* data, size_t len, uint8_t* out, size_t cap, size_t* out_len);

/// Little-endian payload builder with a fixed buffer; writes past the end set `overflow`.
class Payload {
 public:
  Payload() : len_(0), overflow_(false) {}
  void u8(uint8_t v);
  void u16(uint16_t v);
  void i16(int16_t v) { u16(static_cast<uint16_t>(v)); }
  void u32(uint32_t v);
  void f32(float v);
  void bytes(const uint8_t* p, size_t n);
  void clear() { len_ = 0; overflow_ = false; }
  const uint8_t* data() const { return buf_; }
  size_t size() const { return len_; }
  bool overflow() const { return overflow_; }

 private:
  uint8_t buf_[MAX_PAYLOAD];
  size_t len_;
  bool overflow_;
};

/// One SAMPLE, raw wire integers; only the parts whose bit is in `fields` are sent.
struct SampleData {
  uint8_t sensor_id;
  uint8_t fields;
  uint8_t flags;
  uint16_t sample_seq;
  uint32_t t_us;
  int16_t quat[4];
  int16_t accel[3];
  int16_t gyro[3];
  int16_t mag[3];
};

/// HELLO slot-block byte for "none": no TCA9548A channel (the board is directly on its bus).
const uint8_t NO_SLOT = 0xFF;

/// Per-sensor description carried by HELLO. `bus` and `mux_channel` go into the slot block
/// that follows the sensor list (one pair per sensor, in list order).
struct SensorInfo {
  uint8_t id;
  uint8_t imu;
  uint8_t mag;
  uint16_t rate_hz;
  float accel_lsb_per_g;
  float gyro_lsb_per_dps;
  float mag_lsb_per_gauss;
  float lpf_cutoff_hz;
  uint8_t bus;          ///< BusId of the I2C controller
  uint8_t mux_channel;  ///< TCA9548A channel 0..7, or NO_SLOT
};

/// Per-sensor state carried by STATUS.
struct SensorStatus {
  uint8_t id;
  uint8_t state;
  uint8_t err;
  uint16_t fifo_overflows;
  uint16_t i2c_errors;
};

/// SAMPLE payload length implied by a `fields` byte (10 + the sizes of the set parts).
size_t sample_payload_len(uint8_t fields);

void build_sample(const SampleData& s, Payload& p);
void build_hello(const char* firmware, const SensorInfo* sensors, uint8_t n, Payload& p);
void build_status(const SensorStatus* sensors, uint8_t n, uint32_t uptime_ms, Payload& p);
/// LOG payload; text longer than MAX_LOG_TEXT is cut.
void build_log(uint8_t lvl, const char* text, Payload& p);
void build_pong(uint32_t nonce, uint32_t t_us, Payload& p);

/// Lay out one decoded frame (proto, type, link_seq, payload, CRC) in `raw` (MAX_FRAME
/// bytes); returns its length, or 0 if the payload is longer than MAX_PAYLOAD.
size_t build_frame(uint8_t type, uint16_t link_seq, const uint8_t* payload, size_t len,
                   uint8_t* raw);

/// COBS-encode a decoded frame and append the 0x00 delimiter (`wire`: MAX_WIRE bytes);
/// returns the wire length.
size_t frame_to_wire(const uint8_t* raw, size_t len, uint8_t* wire);

/// Little-endian u16 / u32 at `p`.
uint16_t get_u16(const uint8_t* p);
uint32_t get_u32(const uint8_t* p);

/// Wraps payloads into wire frames and numbers them with the link sequence.
class FrameEncoder {
 public:
  FrameEncoder() : link_seq_(0) {}
  /// Encode one frame into `wire` (MAX_WIRE bytes), delimiter included; returns its length,
  /// or 0 if the payload is too long. Every encoded frame takes the next link_seq, so a frame
  /// the device later drops shows up on the host as a link gap.
  size_t encode(uint8_t type, const uint8_t* payload, size_t len, uint8_t* wire);
  uint16_t next_seq() const { return link_seq_; }
  void set_next_seq(uint16_t s) { link_seq_ = s; }

 private:
  uint16_t link_seq_;
};

/// A host command, already validated.
struct Command {
  uint8_t type;       ///< msg::HELLO_REQ, STREAM, SET_FIELDS or PING
  uint8_t stream_on;  ///< STREAM: 0 off, else on
  uint8_t sensor_id;  ///< SET_FIELDS: sensor, 0xFF = all
  uint8_t fields;     ///< SET_FIELDS: field bits
  uint32_t nonce;     ///< PING
};

/// Counters of the command parser.
struct CommandStats {
  uint32_t frames;
  uint32_t framing_errors;
  uint32_t crc_errors;
  uint32_t parse_errors;
};

/// Incremental parser of host to device frames; never blocks, never allocates.
class CommandParser {
 public:
  CommandParser();
  /// Feed one received byte; true when it completed a valid command (written to `cmd`).
  bool feed(uint8_t b, Command& cmd);
  const CommandStats& stats() const { return stats_; }

 private:
  bool finish(Command& cmd);
  bool parse(const uint8_t* frame, size_t len, Command& cmd);
  /// Commands are short: anything longer than this is noise.
  static const size_t MAX_CMD_WIRE = 32;
  uint8_t buf_[MAX_CMD_WIRE];
  size_t len_;
  bool overlong_;
  CommandStats stats_;
};

}  // namespace armcap

#endif
