// Host unit tests of the firmware running against the fakes (fake I2C, fake radio, fake
// clock of host/Arduino.h): five GY-87s behind a TCA9548A with one missing and one channel
// cut for a while; the ESP32 board core losing its access point. Frames are checked with the
// firmware's own FrameReader. Build and run: `make -C firmware test`.
#include <vector>

#include "Arduino.h"
#include "board_rig.h"
#include "check.h"
#include "fake_i2c.h"
#include "fake_radio.h"
#include "firmware.h"
#include "frame_reader.h"
#include "sender.h"

using namespace armcap;

int check::failures = 0;
int check::checks = 0;

namespace {

const uint64_t US_PER_MS = 1000;
const uint64_t LOOP_CPU_US = 150;
const uint8_t N_FIVE = 5;
const uint8_t MISSING = 3;
const int CUT = 4;
const uint32_t CUT_FROM_MS = 2000;
const uint32_t CUT_TO_MS = 5000;
const uint32_t FIVE_RUN_MS = 12000;
const bool ONE_BUS_WITH_MUX[1] = {true};
/// STATUS per sensor: id, state, err, fifo_overflows u16, i2c_errors u16.
const size_t STATUS_ENTRY = 7;

/// A port that takes everything and keeps it.
class SinkPort : public Port {
 public:
  bool connected() { return true; }
  size_t writable() { return 1 << 16; }
  size_t write(const uint8_t* d, size_t n) {
    bytes.insert(bytes.end(), d, d + n);
    return n;
  }
  int read_byte() { return -1; }
  std::vector<uint8_t> bytes;
};

/// What the five-sensor run said, per sensor id.
struct FiveSeen {
  uint32_t samples[N_FIVE];
  uint32_t samples_in_cut[N_FIVE];
  uint32_t seq_gaps[N_FIVE];
  bool absent_always;
  bool cut_errored;
  uint8_t cut_state_at_end;
  uint16_t last_seq[N_FIVE];
  bool seen[N_FIVE];
};

void read_sample(const FrameView& v, FiveSeen& s) {
  const uint8_t id = v.payload[0];
  if (id >= N_FIVE) return;
  const uint16_t seq = get_u16(v.payload + 4);
  const uint32_t t_ms = get_u32(v.payload + 6) / US_PER_MS;
  if (s.seen[id] && seq != static_cast<uint16_t>(s.last_seq[id] + 1)) ++s.seq_gaps[id];
  s.seen[id] = true;
  s.last_seq[id] = seq;
  ++s.samples[id];
  if (t_ms >= CUT_FROM_MS && t_ms < CUT_TO_MS) ++s.samples_in_cut[id];
}

void read_status(const FrameView& v, FiveSeen& s) {
  const uint32_t uptime = get_u32(v.payload + v.payload_len - 4);
  for (size_t off = 0; off + STATUS_ENTRY <= v.payload_len - 4; off += STATUS_ENTRY) {
    const uint8_t id = v.payload[off], st = v.payload[off + 1], err = v.payload[off + 2];
    // Absent throughout; err is NONE only in the boot STATUS, before the first attempt.
    if (id == MISSING && (st != state::ABSENT || (err != err::I2C_NACK && err != err::NONE))) {
      s.absent_always = false;
    }
    if (id == CUT) {
      if (uptime > CUT_FROM_MS && uptime < CUT_TO_MS && st == state::ERROR) s.cut_errored = true;
      s.cut_state_at_end = st;
    }
  }
}

void test_five_sensors_one_missing_one_channel_cut() {
  FakeBus bus;
  FakeMux mux;
  bus.attach(&mux);
  std::vector<FakeMpu6050*> mpus;
  SensorSlot table[N_FIVE];
  for (uint8_t id = 0; id < N_FIVE; ++id) {
    SensorSlot s = {id, 0, static_cast<int8_t>(id), 0x68, {0, 0, 0}, {0, 0, 0}};
    table[id] = s;
    mpus.push_back(new FakeMpu6050(10.0 * (id + 1)));
    if (id != MISSING) bus.attach(mpus.back(), id);
  }
  mux.cut(CUT, CUT_FROM_MS * US_PER_MS, CUT_TO_MS * US_PER_MS);
  TwoWire wire;
  wire.bus = &bus;
  TwoWire* const wires[1] = {&wire};
  const FirmwareConfig cfg = {"five-test", table, N_FIVE, ONE_BUS_WITH_MUX, 1, 0x70, 400000,
                              {100, 0.0f, 15000, 500, 8000}, 5000, 1000};
  SinkPort port;
  Port* const ports[1] = {&port};
  const bool raw[1] = {true};
  Firmware fw;
  const uint64_t t0 = host::now_us();
  fw.begin(cfg, ports, raw, 1, wires);
  while (host::now_us() - t0 < FIVE_RUN_MS * US_PER_MS) {
    fw.loop();
    host::advance_us(LOOP_CPU_US);
  }
  FiveSeen s;
  memset(&s, 0, sizeof s);
  s.absent_always = true;
  FrameReader r;
  FrameView v;
  for (size_t i = 0; i < port.bytes.size(); ++i) {
    if (!r.feed(port.bytes[i]) || !view_frame(r.frame(), r.frame_len(), v)) continue;
    if (v.type == msg::SAMPLE) read_sample(v, s);
    if (v.type == msg::STATUS) read_status(v, s);
  }
  CHECK(r.stats().framing_errors == 0 && r.stats().crc_errors == 0);
  CHECK(s.samples[MISSING] == 0 && s.absent_always);
  CHECK(s.cut_errored && (s.cut_state_at_end == state::SETTLING || s.cut_state_at_end == state::OK));
  CHECK(s.samples_in_cut[CUT] == 0 && s.samples[CUT] > 0);
  const uint32_t cut_ms = CUT_TO_MS - CUT_FROM_MS;
  for (uint8_t id = 0; id < N_FIVE; ++id) {
    if (id == MISSING || id == CUT) continue;
    CHECK(s.seq_gaps[id] == 0);
    // 100 Hz during the cut too: within 2 % (the run starts at t0 > 0, so windows are exact).
    CHECK(s.samples_in_cut[id] * 100 >= cut_ms / 10 * 98 && s.samples_in_cut[id] <= cut_ms / 10 + 2);
  }
  // Attempts on the cut channel double: 500, 1000, 2000 ms apart.
  const std::vector<uint32_t>& a = bus.cut_attempts_ms;
  CHECK(a.size() >= 3);
  for (size_t i = 1; i < a.size() && i < 4; ++i) {
    const uint32_t want = 500u << (i - 1);
    CHECK(a[i] - a[i - 1] + 20 >= want && a[i] - a[i - 1] <= want + 20);
  }
  for (size_t i = 0; i < mpus.size(); ++i) delete mpus[i];
}

// The first frame of every connection is HELLO; power save is off in every datagram.
void test_board_reconnects_with_power_save_off_and_hello_first() {
  const SensorSlot one[1] = {{7, 0, DIRECT, 0x68, {0, 0, 0}, {0, 0, 0}}};
  const bool no_mux[1] = {false};
  const FirmwareConfig fw_cfg = {"board-test", one, 1, no_mux, 1, 0x70, 400000,
                               {100, 0.0f, 15000, 500, 8000}, 5000, 1000};
  BoardRig rig(7, 15.0, fw_cfg);
  FakeAccessPoint ap;
  const uint64_t base = host::now_us();
  ap.outage(base + 2000 * US_PER_MS, base + 3000 * US_PER_MS);
  FakeStationRadio radio(&ap);
  FakeUdpSocket udp(&radio);
  HostClock clock;
  const BoardConfig bc = {link_kind::WIFI_UDP, "ssid", "pw", 47800, 1, BROADCAST_MAC,
                          {4000, 500, 8000}, 20, 1000};
  SensorBoard board;
  board.begin(rig.fw, bc, &clock, &radio, &udp, 0, 0, rig.wires);
  while (host::now_us() - base < 6000 * US_PER_MS) {
    board.loop();
    host::advance_us(LOOP_CPU_US);
  }
  CHECK(!udp.sent.empty() && board.reconnects() == 1 && radio.station_starts == 2);
  CHECK(radio.disable_calls >= 2 && udp.opens == 2);
  size_t connections = 0;
  for (size_t i = 0; i < udp.sent.size(); ++i) {
    const FakeUdpSocket::Datagram& d = udp.sent[i];
    CHECK(d.ps_off);
    const bool first = i == 0 || d.t_us - udp.sent[i - 1].t_us > 500 * US_PER_MS;
    if (!first) continue;
    ++connections;
    FrameReader r;
    size_t k = 0;
    while (k < d.bytes.size() && !r.feed(d.bytes[k])) ++k;
    CHECK(r.stats().frames == 1 && r.frame()[1] == msg::HELLO);
  }
  CHECK(connections == 2);
  const BoardStatus s = board.board_status();
  CHECK(s.link == link_kind::WIFI_UDP && s.reconnects == 1 && s.battery_mv == BATTERY_UNKNOWN);
}

}  // namespace

int main() {
  test_five_sensors_one_missing_one_channel_cut();
  test_board_reconnects_with_power_save_off_and_hello_first();
  return check_summary("firmware board tests");
}
