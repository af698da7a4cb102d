// Deterministic frame script for the cross-language test (tests/firmware/firmware_crosslang.rs).
//
// Writes wire bytes made by the firmware's encoder to argv[1] and, one line per frame, the
// values it encoded to argv[2], so the Rust side can re-encode, decode and compare.
// Line formats (all integers decimal, floats as 8 hex digits of their IEEE bits):
//   S seq sensor fields flags sample_seq t_us q0 q1 q2 q3 a0 a1 a2 g0 g1 g2 m0 m1 m2
//   H seq fw n {id imu mag rate accel gyro mag lpf}*n
//   T seq uptime n {id state err fifo i2c}*n
//   L seq level text-to-end-of-line
//   P seq nonce t_us
//   G skipped   (link_seq intentionally advanced: the host must count this many lost frames)
#include <stdio.h>
#include <string.h>

#include "../common/frame_encoder.h"

using namespace armcap;

namespace {

FILE* wire_out = NULL;
FILE* expect_out = NULL;
FrameEncoder enc;
uint32_t rng_state = 12345;

/// Small LCG: the script must be the same on every machine.
uint32_t next_rand() {
  rng_state = rng_state * 1103515245u + 12345u;
  return rng_state >> 8;
}

int16_t rand_i16(uint32_t i) {
  static const int16_t extremes[] = {-32768, 32767, 0, -1, 1, -4096};
  if (i % 7 == 0) return extremes[(i / 7) % 6];
  return static_cast<int16_t>(next_rand() & 0xFFFF);
}

uint32_t float_bits(float f) {
  uint32_t b;
  memcpy(&b, &f, sizeof b);
  return b;
}

void send(uint8_t type, const Payload& p) {
  uint8_t w[MAX_WIRE];
  size_t n = enc.encode(type, p.data(), p.size(), w);
  fwrite(w, 1, n, wire_out);
}

void emit_sample(const SampleData& s) {
  fprintf(expect_out, "S %u %u %u %u %u %u", enc.next_seq(), s.sensor_id, s.fields, s.flags,
          s.sample_seq, s.t_us);
  for (int i = 0; i < 4; ++i) fprintf(expect_out, " %d", s.quat[i]);
  for (int i = 0; i < 3; ++i) fprintf(expect_out, " %d", s.accel[i]);
  for (int i = 0; i < 3; ++i) fprintf(expect_out, " %d", s.gyro[i]);
  for (int i = 0; i < 3; ++i) fprintf(expect_out, " %d", s.mag[i]);
  fprintf(expect_out, "\n");
  Payload p;
  build_sample(s, p);
  send(msg::SAMPLE, p);
}

const SensorInfo SENSORS[3] = {
    {0, 1, 1, 100, 16384.0f, 16.4f, 1090.0f, 0.0f, 0, 0},
    {1, 1, 0, 100, 8192.0f, 32.8f, 1090.0f, 0.0f, 1, NO_SLOT},
    {2, 1, 2, 50, 16384.0f, 16.4f, 3000.0f, 20.0f, 0, 1},
};

void emit_hello() {
  const char* fw = "armcap-due-0.1.0";
  fprintf(expect_out, "H %u %s 3", enc.next_seq(), fw);
  for (int i = 0; i < 3; ++i) {
    const SensorInfo& s = SENSORS[i];
    fprintf(expect_out, " %u %u %u %u %08x %08x %08x %08x %u %u", s.id, s.imu, s.mag, s.rate_hz,
            float_bits(s.accel_lsb_per_g), float_bits(s.gyro_lsb_per_dps),
            float_bits(s.mag_lsb_per_gauss), float_bits(s.lpf_cutoff_hz), s.bus, s.mux_channel);
  }
  fprintf(expect_out, "\n");
  Payload p;
  build_hello(fw, SENSORS, 3, p);
  send(msg::HELLO, p);
}

void emit_status(uint32_t uptime_ms) {
  SensorStatus st[3] = {{0, state::OK, err::NONE, 0, 0},
                        {1, state::ERROR, err::I2C_NACK, 65535, 513},
                        {2, state::SETTLING, err::MAG_MISSING, 7, 0}};
  fprintf(expect_out, "T %u %u 3", enc.next_seq(), uptime_ms);
  for (int i = 0; i < 3; ++i) {
    fprintf(expect_out, " %u %u %u %u %u", st[i].id, st[i].state, st[i].err,
            st[i].fifo_overflows, st[i].i2c_errors);
  }
  fprintf(expect_out, "\n");
  Payload p;
  build_status(st, 3, uptime_ms, p);
  send(msg::STATUS, p);
}

void emit_log(uint8_t lvl, const char* text) {
  size_t n = strlen(text);
  if (n > MAX_LOG_TEXT) n = MAX_LOG_TEXT;
  fprintf(expect_out, "L %u %u %.*s\n", enc.next_seq(), lvl, static_cast<int>(n), text);
  Payload p;
  build_log(lvl, text, p);
  send(msg::LOG, p);
}

void emit_pong(uint32_t nonce, uint32_t t_us) {
  fprintf(expect_out, "P %u %u %u\n", enc.next_seq(), nonce, t_us);
  Payload p;
  build_pong(nonce, t_us, p);
  send(msg::PONG, p);
}

void skip_link_seq(uint16_t n) {
  fprintf(expect_out, "G %u\n", n);
  enc.set_next_seq(static_cast<uint16_t>(enc.next_seq() + n));
}

/// Every field combination for every sensor, sample_seq and t_us crossing their wrap.
void emit_samples(uint32_t rounds) {
  uint16_t sample_seq[3] = {0, 65530, 65535};
  uint32_t t_us[3] = {1000, 4294960000u, 4294967000u};
  uint32_t k = 0;
  for (uint32_t r = 0; r < rounds; ++r) {
    for (uint8_t fields = 0; fields <= field::ALL; ++fields) {
      for (uint8_t id = 0; id < 3; ++id, ++k) {
        SampleData s;
        s.sensor_id = id;
        s.fields = fields;
        s.flags = static_cast<uint8_t>(k & 0x0F);
        s.sample_seq = sample_seq[id]++;
        s.t_us = t_us[id];
        t_us[id] += 10000;
        for (int i = 0; i < 4; ++i) s.quat[i] = rand_i16(k * 13 + i);
        for (int i = 0; i < 3; ++i) s.accel[i] = rand_i16(k * 13 + 4 + i);
        for (int i = 0; i < 3; ++i) s.gyro[i] = rand_i16(k * 13 + 7 + i);
        for (int i = 0; i < 3; ++i) s.mag[i] = rand_i16(k * 13 + 10 + i);
        emit_sample(s);
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s WIRE_OUT EXPECT_OUT\n", argv[0]);
    return 2;
  }
  wire_out = fopen(argv[1], "wb");
  expect_out = fopen(argv[2], "w");
  if (!wire_out || !expect_out) {
    perror("open");
    return 2;
  }
  fputc(0, wire_out);  // the firmware's lone delimiter before its first frame
  enc.set_next_seq(65500);
  emit_hello();
  emit_status(123456);
  emit_log(level::INFO, "DMP ready on sensor 0 (\xc2\xb5T scale from HELLO)");
  emit_samples(2);  // 96 samples: link_seq wraps past 65535 in here
  skip_link_seq(3);
  emit_pong(0xDEADBEEFu, 4000000000u);
  char long_text[300];
  memset(long_text, 'z', sizeof long_text - 1);
  long_text[sizeof long_text - 1] = 0;
  emit_log(level::TRACE, long_text);
  emit_samples(1);
  emit_hello();
  fclose(wire_out);
  fclose(expect_out);
  return 0;
}
