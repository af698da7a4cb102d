// armcap frame protocol v1 encoder and command parser (see frame_encoder.h).
#include "frame_encoder.h"

#include <string.h>

namespace armcap {

namespace {
const uint16_t CRC_POLY = 0x1021;
const uint16_t CRC_INIT = 0xFFFF;
/// COBS block: a code byte of 0xFF means 254 data bytes and no zero.
const uint8_t COBS_FULL = 0xFF;
const size_t SAMPLE_HEADER_LEN = 10;
const size_t QUAT_LEN = 8;
const size_t VEC3_LEN = 6;
}  // namespace

uint16_t crc16_ccitt_false(const uint8_t* data, size_t len) {
  uint16_t crc = CRC_INIT;
  for (size_t i = 0; i < len; ++i) {
    crc ^= static_cast<uint16_t>(data[i] << 8);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ CRC_POLY)
                           : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

// Same block rule as the host encoder: a full block of 254 is closed at once, so data ending
// on a block boundary gets a final code byte 0x01 (decoders accept both forms).
size_t cobs_encode(const uint8_t* data, size_t len, uint8_t* out) {
  size_t code_idx = 0;
  size_t o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < len; ++i) {
    if (data[i] == 0) {
      out[code_idx] = code;
      code_idx = o++;
      code = 1;
      continue;
    }
    out[o++] = data[i];
    if (++code == COBS_FULL) {
      out[code_idx] = code;
      code_idx = o++;
      code = 1;
    }
  }
  out[code_idx] = code;
  return o;
}

bool cobs_decode(const uint8_t* data, size_t len, uint8_t* out, size_t cap, size_t* out_len) {
  size_t i = 0;
  size_t o = 0;
  while (i < len) {
    size_t code = data[i];
    if (code == 0 || i + code > len || o + code - 1 > cap) return false;
    memcpy(out + o, data + i + 1, code - 1);
    o += code - 1;
    i += code;
    if (code < COBS_FULL && i < len) {
      if (o >= cap) return false;
      out[o++] = 0;
    }
  }
  *out_len = o;
  return true;
}

void Payload::u8(uint8_t v) {
  if (len_ >= MAX_PAYLOAD) {
    overflow_ = true;
    return;
  }
  buf_[len_++] = v;
}

void Payload::u16(uint16_t v) {
  u8(static_cast<uint8_t>(v & 0xFF));
  u8(static_cast<uint8_t>(v >> 8));
}

void Payload::u32(uint32_t v) {
  u16(static_cast<uint16_t>(v & 0xFFFF));
  u16(static_cast<uint16_t>(v >> 16));
}

void Payload::f32(float v) {
  uint32_t bits;
  memcpy(&bits, &v, sizeof bits);
  u32(bits);
}

void Payload::bytes(const uint8_t* p, size_t n) {
  for (size_t i = 0; i < n; ++i) u8(p[i]);
}

size_t sample_payload_len(uint8_t fields) {
  size_t n = SAMPLE_HEADER_LEN;
  if (fields & field::QUAT) n += QUAT_LEN;
  if (fields & field::ACCEL) n += VEC3_LEN;
  if (fields & field::GYRO) n += VEC3_LEN;
  if (fields & field::MAG) n += VEC3_LEN;
  return n;
}

static void put_vec(Payload& p, const int16_t* v, size_t n) {
  for (size_t i = 0; i < n; ++i) p.i16(v[i]);
}

void build_sample(const SampleData& s, Payload& p) {
  p.clear();
  const uint8_t fields = s.fields & field::ALL;
  p.u8(s.sensor_id);
  p.u8(fields);
  p.u8(s.flags);
  p.u8(0);
  p.u16(s.sample_seq);
  p.u32(s.t_us);
  if (fields & field::QUAT) put_vec(p, s.quat, 4);
  if (fields & field::ACCEL) put_vec(p, s.accel, 3);
  if (fields & field::GYRO) put_vec(p, s.gyro, 3);
  if (fields & field::MAG) put_vec(p, s.mag, 3);
}

void build_hello(const char* firmware, const SensorInfo* sensors, uint8_t n, Payload& p) {
  p.clear();
  size_t fw_len = strlen(firmware);
  if (fw_len > MAX_FW_NAME) fw_len = MAX_FW_NAME;
  p.u8(static_cast<uint8_t>(fw_len));
  p.bytes(reinterpret_cast<const uint8_t*>(firmware), fw_len);
  p.u8(n);
  for (uint8_t i = 0; i < n; ++i) {
    const SensorInfo& s = sensors[i];
    p.u8(s.id);
    p.u8(s.imu);
    p.u8(s.mag);
    p.u16(s.rate_hz);
    p.f32(s.accel_lsb_per_g);
    p.f32(s.gyro_lsb_per_dps);
    p.f32(s.mag_lsb_per_gauss);
    p.f32(s.lpf_cutoff_hz);
  }
  // Slot block: where each board is wired, so the host can show it beside the sensor id.
  for (uint8_t i = 0; i < n; ++i) {
    p.u8(sensors[i].bus);
    p.u8(sensors[i].mux_channel);
  }
}

void build_status(const SensorStatus* sensors, uint8_t n, uint32_t uptime_ms, Payload& p) {
  p.clear();
  for (uint8_t i = 0; i < n; ++i) {
    p.u8(sensors[i].id);
    p.u8(sensors[i].state);
    p.u8(sensors[i].err);
    p.u16(sensors[i].fifo_overflows);
    p.u16(sensors[i].i2c_errors);
  }
  p.u32(uptime_ms);
}

void build_log(uint8_t lvl, const char* text, Payload& p) {
  p.clear();
  p.u8(lvl);
  size_t n = strlen(text);
  if (n > MAX_LOG_TEXT) n = MAX_LOG_TEXT;
  p.bytes(reinterpret_cast<const uint8_t*>(text), n);
}

void build_pong(uint32_t nonce, uint32_t t_us, Payload& p) {
  p.clear();
  p.u32(nonce);
  p.u32(t_us);
}

size_t build_frame(uint8_t type, uint16_t link_seq, const uint8_t* payload, size_t len,
                   uint8_t* raw) {
  if (len > MAX_PAYLOAD) return 0;
  raw[0] = PROTO_V1;
  raw[1] = type;
  raw[2] = static_cast<uint8_t>(link_seq & 0xFF);
  raw[3] = static_cast<uint8_t>(link_seq >> 8);
  if (len > 0) memcpy(raw + FRAME_HEADER, payload, len);
  const size_t body = FRAME_HEADER + len;
  const uint16_t crc = crc16_ccitt_false(raw, body);
  raw[body] = static_cast<uint8_t>(crc & 0xFF);
  raw[body + 1] = static_cast<uint8_t>(crc >> 8);
  return body + FRAME_CRC;
}

size_t frame_to_wire(const uint8_t* raw, size_t len, uint8_t* wire) {
  size_t n = cobs_encode(raw, len, wire);
  wire[n++] = 0;
  return n;
}

uint16_t get_u16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (p[1] << 8));
}

uint32_t get_u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}

size_t FrameEncoder::encode(uint8_t type, const uint8_t* payload, size_t len, uint8_t* wire) {
  uint8_t raw[MAX_FRAME];
  const size_t n = build_frame(type, link_seq_, payload, len, raw);
  if (n == 0) return 0;
  ++link_seq_;
  return frame_to_wire(raw, n, wire);
}

CommandParser::CommandParser() : len_(0), overlong_(false) {
  memset(&stats_, 0, sizeof stats_);
}

bool CommandParser::feed(uint8_t b, Command& cmd) {
  if (b != 0) {
    if (len_ < MAX_CMD_WIRE) {
      buf_[len_++] = b;
    } else {
      overlong_ = true;
    }
    return false;
  }
  return finish(cmd);
}

bool CommandParser::finish(Command& cmd) {
  const bool overlong = overlong_;
  const size_t n = len_;
  len_ = 0;
  overlong_ = false;
  if (n == 0 && !overlong) return false;  // empty frame: a separator
  uint8_t dec[MAX_CMD_WIRE];
  size_t dlen = 0;
  if (overlong || !cobs_decode(buf_, n, dec, sizeof dec, &dlen) || dlen < FRAME_OVERHEAD) {
    ++stats_.framing_errors;
    return false;
  }
  const uint16_t crc = static_cast<uint16_t>(dec[dlen - 2] | (dec[dlen - 1] << 8));
  if (crc16_ccitt_false(dec, dlen - 2) != crc) {
    ++stats_.crc_errors;
    return false;
  }
  if (!parse(dec, dlen, cmd)) {
    ++stats_.parse_errors;
    return false;
  }
  ++stats_.frames;
  return true;
}

bool CommandParser::parse(const uint8_t* f, size_t len, Command& cmd) {
  if (f[0] != PROTO_V1) return false;
  const uint8_t* p = f + 4;
  const size_t plen = len - FRAME_OVERHEAD;
  memset(&cmd, 0, sizeof cmd);
  cmd.type = f[1];
  switch (cmd.type) {
    case msg::HELLO_REQ:
      return plen == 0;
    case msg::STREAM:
      cmd.stream_on = plen == 1 ? p[0] : 0;
      return plen == 1;
    case msg::SET_FIELDS:
      if (plen != 2 || (p[1] & ~field::ALL) != 0) return false;
      cmd.sensor_id = p[0];
      cmd.fields = p[1];
      return true;
    case msg::PING:
      if (plen != 4) return false;
      cmd.nonce = static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
                  (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
      return true;
    default:
      return false;
  }
}

}  // namespace armcap
