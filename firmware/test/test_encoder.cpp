// Host unit tests of the firmware's frame encoder, command parser and output queue, against
// the test vectors of shared/specs/wire-protocol.md. Build and run: `make -C firmware test`.
#include <stdio.h>
#include <string.h>

#include "../common/dmp_packet.h"
#include "../common/frame_encoder.h"
#include "../common/lpf.h"
#include "../common/out_queue.h"

using namespace armcap;

static int failures = 0;
static int checks = 0;

#define CHECK(cond)                                                \
  do {                                                             \
    ++checks;                                                      \
    if (!(cond)) {                                                 \
      ++failures;                                                  \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
    }                                                              \
  } while (0)

static bool same(const uint8_t* a, const uint8_t* b, size_t n) { return memcmp(a, b, n) == 0; }

static void test_crc_check_value() {
  const char* s = "123456789";
  CHECK(crc16_ccitt_false(reinterpret_cast<const uint8_t*>(s), 9) == 0x29B1);
  CHECK(crc16_ccitt_false(NULL, 0) == 0xFFFF);
}

static SampleData spec_sample() {
  SampleData s;
  memset(&s, 0, sizeof s);
  s.sensor_id = 1;
  s.fields = field::QUAT;
  s.sample_seq = 7;
  s.t_us = 1000000;
  s.quat[0] = 16384;
  return s;
}

static void test_spec_sample_vector() {
  const uint8_t decoded[] = {0x01, 0x10, 0x02, 0x01, 0x01, 0x01, 0x00, 0x00, 0x07, 0x00, 0x40, 0x42,
                             0x0f, 0x00, 0x00, 0x40, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x76, 0xeb};
  const uint8_t wire[] = {0x07, 0x01, 0x10, 0x02, 0x01, 0x01, 0x01, 0x01, 0x02,
                          0x07, 0x04, 0x40, 0x42, 0x0f, 0x01, 0x02, 0x40, 0x01,
                          0x01, 0x01, 0x01, 0x01, 0x03, 0x76, 0xeb, 0x00};
  Payload p;
  build_sample(spec_sample(), p);
  CHECK(p.size() == 18);
  CHECK(same(p.data(), decoded + 4, 18));
  FrameEncoder enc;
  enc.set_next_seq(0x0102);
  uint8_t out[MAX_WIRE];
  size_t n = enc.encode(msg::SAMPLE, p.data(), p.size(), out);
  CHECK(n == sizeof wire);
  CHECK(same(out, wire, sizeof wire));
  CHECK(enc.next_seq() == 0x0103);
  uint8_t back[MAX_FRAME];
  size_t blen = 0;
  CHECK(cobs_decode(wire, sizeof wire - 1, back, sizeof back, &blen));
  CHECK(blen == sizeof decoded && same(back, decoded, sizeof decoded));
}

static void test_sample_sizes_match_spec() {
  CHECK(sample_payload_len(field::QUAT) == 18);
  CHECK(sample_payload_len(field::ALL) == 36);
  SampleData s = spec_sample();
  s.fields = field::ALL;
  Payload p;
  build_sample(s, p);
  FrameEncoder enc;
  uint8_t out[MAX_WIRE];
  CHECK(enc.encode(msg::SAMPLE, p.data(), p.size(), out) == 44);  // "all four fields, 44 bytes"
  s.fields = 0xF1;  // reserved bits are never sent
  build_sample(s, p);
  CHECK(p.data()[1] == field::QUAT);
}

static void test_cobs_round_trip_all_lengths() {
  uint8_t data[MAX_FRAME];
  uint8_t enc[MAX_WIRE];
  uint8_t dec[MAX_FRAME];
  for (size_t len = 0; len <= MAX_FRAME; ++len) {
    for (int pattern = 0; pattern < 3; ++pattern) {
      for (size_t i = 0; i < len; ++i) {
        data[i] = pattern == 0 ? 0 : pattern == 1 ? static_cast<uint8_t>(i % 255 + 1)
                                                  : static_cast<uint8_t>(i * 7 % 5);
      }
      size_t n = cobs_encode(data, len, enc);
      bool no_zero = memchr(enc, 0, n) == NULL;
      size_t dlen = 0;
      bool ok = cobs_decode(enc, n, dec, sizeof dec, &dlen);
      CHECK(no_zero && n <= len + len / 254 + 1 && ok && dlen == len && same(dec, data, len));
    }
  }
}

static void test_cobs_rejects_bad_input() {
  const uint8_t zero_code[] = {0x00, 0x01};
  const uint8_t past_end[] = {0x05, 0x01, 0x02};
  uint8_t dec[8];
  size_t n = 0;
  CHECK(!cobs_decode(zero_code, sizeof zero_code, dec, sizeof dec, &n));
  CHECK(!cobs_decode(past_end, sizeof past_end, dec, sizeof dec, &n));
  const uint8_t big[] = {0x0A, 1, 2, 3, 4, 5, 6, 7, 8, 9};
  CHECK(!cobs_decode(big, sizeof big, dec, 4, &n));
}

static void test_hello_status_log_pong_layout() {
  SensorInfo si = {2, 1, 2, 100, 16384.0f, 16.4f, 3000.0f, 0.0f, 0, 1};
  Payload p;
  build_hello("armcap-due 0.1.0", &si, 1, p);
  CHECK(p.size() == 1 + 16 + 1 + 21 + 2);
  CHECK(p.data()[39] == 0 && p.data()[40] == 1);  // slot block: bus Wire, mux channel 1
  CHECK(p.data()[0] == 16 && p.data()[17] == 1 && p.data()[18] == 2 && p.data()[20] == 2);
  CHECK(p.data()[21] == 100 && p.data()[22] == 0);
  const uint8_t one_g[] = {0x00, 0x00, 0x80, 0x46};  // 16384.0f little-endian
  CHECK(same(p.data() + 23, one_g, 4));
  SensorStatus st = {0, state::ERROR, err::I2C_NACK, 0x0102, 0x0304};
  build_status(&st, 1, 0xA0B0C0D0u, p);
  const uint8_t status[] = {0, 4, 0x10, 0x02, 0x01, 0x04, 0x03, 0xD0, 0xC0, 0xB0, 0xA0};
  CHECK(p.size() == sizeof status && same(p.data(), status, sizeof status));
  char long_text[400];
  memset(long_text, 'x', sizeof long_text - 1);
  long_text[sizeof long_text - 1] = 0;
  build_log(level::WARN, long_text, p);
  CHECK(p.size() == MAX_PAYLOAD && p.data()[0] == level::WARN && !p.overflow());
  build_pong(0x01020304u, 5, p);
  const uint8_t pong[] = {4, 3, 2, 1, 5, 0, 0, 0};
  CHECK(p.size() == 8 && same(p.data(), pong, 8));
}

static size_t make_cmd(uint8_t type, const uint8_t* payload, size_t n, uint8_t* wire) {
  FrameEncoder enc;
  return enc.encode(type, payload, n, wire);
}

static int feed_all(CommandParser& cp, const uint8_t* w, size_t n, Command& last) {
  int got = 0;
  for (size_t i = 0; i < n; ++i) got += cp.feed(w[i], last) ? 1 : 0;
  return got;
}

static void test_command_parser() {
  CommandParser cp;
  Command c;
  uint8_t w[MAX_WIRE];
  const uint8_t ping[] = {0x78, 0x56, 0x34, 0x12};
  size_t n = make_cmd(msg::PING, ping, 4, w);
  CHECK(feed_all(cp, w, n, c) == 1 && c.type == msg::PING && c.nonce == 0x12345678u);
  const uint8_t sf[] = {0xFF, field::QUAT | field::MAG};
  n = make_cmd(msg::SET_FIELDS, sf, 2, w);
  CHECK(feed_all(cp, w, n, c) == 1 && c.sensor_id == 0xFF && c.fields == 0x09);
  const uint8_t bad_sf[] = {0, 0x10};
  n = make_cmd(msg::SET_FIELDS, bad_sf, 2, w);
  CHECK(feed_all(cp, w, n, c) == 0 && cp.stats().parse_errors == 1);
  n = make_cmd(msg::STREAM, ping, 1, w);
  w[2] ^= 0x01;  // corrupt: CRC must catch it
  CHECK(feed_all(cp, w, n, c) == 0 && cp.stats().crc_errors == 1);
  n = make_cmd(msg::HELLO_REQ, NULL, 0, w);
  uint8_t noisy[64];
  memset(noisy, 'A', 40);  // text glued before a frame: overlong, then the frame still parses
  memcpy(noisy + 40, w, n);
  CHECK(feed_all(cp, noisy, 40 + n, c) == 0 && cp.stats().framing_errors == 1);
  CHECK(feed_all(cp, w, n, c) == 1 && c.type == msg::HELLO_REQ);
  CHECK(cp.feed(0, c) == false && cp.stats().frames == 3);
}

class FakeSink : public ByteSink {
 public:
  FakeSink() : room(0), taken(0) {}
  size_t writable() { return room; }
  size_t write(const uint8_t*, size_t len) {
    size_t n = len < room ? len : room;
    room -= n;
    taken += n;
    return n;
  }
  size_t room;
  size_t taken;
};

static void test_out_queue_drops_instead_of_blocking() {
  OutQueue q;
  FakeSink sink;
  uint8_t frame[44];
  memset(frame, 0xAB, sizeof frame);
  size_t accepted = 0;
  for (int i = 0; i < 1000; ++i) accepted += q.push(frame, sizeof frame, false) ? 1 : 0;
  CHECK(accepted == (OutQueue::CAPACITY - OutQueue::CONTROL_RESERVE) / sizeof frame);
  CHECK(q.dropped_samples() == 1000 - accepted);
  CHECK(q.push(frame, sizeof frame, true));  // control frames use the reserve
  CHECK(q.pump(sink) == 0);                  // host not reading: returns at once
  sink.room = 100;
  CHECK(q.pump(sink) == 100 && q.used() == (accepted + 1) * sizeof frame - 100);
  sink.room = 1u << 20;
  q.pump(sink);
  CHECK(q.used() == 0 && sink.taken == (accepted + 1) * sizeof frame);
}

static void test_dmp_rate_and_packet() {
  CHECK(dmp_rate_divisor(100) == 1 && dmp_rate_hz(1) == 100);
  CHECK(dmp_rate_divisor(200) == 0 && dmp_rate_divisor(1000) == 0 && dmp_rate_divisor(0) == 0);
  CHECK(dmp_rate_divisor(50) == 3 && dmp_rate_hz(3) == 50);
  CHECK(dmp_rate_hz(dmp_rate_divisor(60)) == 66);  // nearest achievable
  CHECK(dmp_rate_hz(dmp_rate_divisor(1)) == 1);
  // Identity at Q30 (0x40000000) and a 90 degree turn about z, as the DMP writes them.
  const uint8_t ident[16] = {0x40, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  const uint8_t yaw90[16] = {0x2D, 0x41, 0x3C, 0xCD, 0, 0, 0, 0, 0, 0, 0, 0, 0x2D, 0x41, 0x3C, 0xCD};
  int16_t q[4];
  dmp_quat_q14(ident, q);
  CHECK(q[0] == 16384 && q[1] == 0 && q[2] == 0 && q[3] == 0 && plausible_quat(q));
  dmp_quat_q14(yaw90, q);
  CHECK(q[0] == 11585 && q[3] == 11585 && plausible_quat(q));
  const int16_t garbage[4] = {0x0D0A, 0x2402, 0, 0};
  const int16_t zero[4] = {0, 0, 0, 0};
  CHECK(!plausible_quat(garbage) && !plausible_quat(zero));
}

static void test_low_pass() {
  LowPass3 off;
  off.configure(0.0f, 100.0f);
  int16_t v[3] = {1000, -1000, 5};
  off.apply(v);
  v[0] = 0;
  off.apply(v);
  CHECK(v[0] == 0);  // disabled: output = input
  LowPass3 lp;
  lp.configure(5.0f, 100.0f);  // a = 0.01 / (1 / (2 pi 5) + 0.01) = 0.239
  int16_t s[3] = {0, 0, 0};
  lp.apply(s);
  int16_t step[3] = {1000, -1000, 32767};
  lp.apply(step);
  CHECK(step[0] == 239 && step[1] == -239);
  for (int i = 0; i < 200; ++i) {
    int16_t x[3] = {1000, -1000, 32767};
    lp.apply(x);
    step[0] = x[0];
    step[2] = x[2];
  }
  CHECK(step[0] == 1000 && step[2] == 32767);  // settles, never overflows
}

int main() {
  test_crc_check_value();
  test_spec_sample_vector();
  test_sample_sizes_match_spec();
  test_cobs_round_trip_all_lengths();
  test_cobs_rejects_bad_input();
  test_hello_status_log_pong_layout();
  test_command_parser();
  test_out_queue_drops_instead_of_blocking();
  test_dmp_rate_and_packet();
  test_low_pass();
  printf("firmware encoder tests: %d checks, %d failures\n", checks, failures);
  return failures == 0 ? 0 : 1;
}
