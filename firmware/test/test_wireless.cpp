// Host unit tests of the wireless parts that need no clock or I2C: the BOARD_STATUS /
// FORWARD / SEND_TO layouts against the vectors of docs/PROTOCOLS.md, the frame reader, the
// packet port (complete frames only), the reconnect state machine and delivery watch (time
// injected), and the dongle core with small fakes. Build and run: `make -C firmware test`.
#include <deque>
#include <vector>

#include "check.h"
#include "dongle.h"
#include "frame_reader.h"
#include "link_supervisor.h"
#include "packet_port.h"
#include "wireless.h"

using namespace armcap;

int check::failures = 0;
int check::checks = 0;

namespace {

// Vectors of docs/PROTOCOLS.md ("Wireless boards"), decoded frames.
const char* BS_DECODED = "01 21 05 00 01 01 74 0e c6 06 02 00 40 e2 01 00 11 00 00 00 31 87";
const char* SPEC_SAMPLE =
    "01 10 02 01 01 01 00 00 07 00 40 42 0f 00 00 40 00 00 00 00 00 00 76 eb";
const char* FWD_DECODED =
    "01 40 07 00 01 0d 24 6f 28 aa bb cc c3 40 4b 4c 00 01 10 02 01 01 01 00 00 07 00 40 42 "
    "0f 00 00 40 00 00 00 00 00 00 76 eb d8 31";
const char* PING_INNER = "01 84 03 00 44 33 22 11 3e 88";
const char* SEND_TO_DECODED =
    "01 86 00 00 01 08 24 6f 28 aa bb cc 01 84 03 00 44 33 22 11 3e 88 71 6f";
const uint8_t MAC_A[MAC_LEN] = {0x24, 0x6f, 0x28, 0xaa, 0xbb, 0xcc};
const uint8_t MAC_B[MAC_LEN] = {0x24, 0x6f, 0x28, 0x00, 0x00, 0x02};

struct Bytes {
  uint8_t b[MAX_WIRE * 4];
  size_t n;
  explicit Bytes(const char* hex) { n = check_hex(hex, b, sizeof b); }
};

bool same(const uint8_t* a, const uint8_t* b, size_t n) { return memcmp(a, b, n) == 0; }

/// Decoded frame bytes of (type, seq, payload).
size_t raw_frame(uint8_t type, uint16_t seq, const Payload& p, uint8_t* raw) {
  return build_frame(type, seq, p.data(), p.size(), raw);
}

void test_board_status_vector() {
  BoardStatus s = {link_kind::WIFI_UDP, 3700, -58, 6, 2, 123456, 17};
  Payload p;
  build_board_status(s, p);
  CHECK(p.size() == BOARD_STATUS_LEN);
  uint8_t raw[MAX_FRAME];
  const size_t n = raw_frame(msg::BOARD_STATUS, 5, p, raw);
  Bytes want(BS_DECODED);
  CHECK(n == want.n && same(raw, want.b, n));
  BoardStatus back;
  CHECK(parse_board_status(p.data(), p.size(), back));
  CHECK(back.battery_mv == 3700 && back.rssi_dbm == -58 && back.channel == 6);
  CHECK(back.reconnects == 2 && back.uptime_ms == 123456 && back.dropped_frames == 17);
  CHECK(!parse_board_status(p.data(), p.size() - 1, back));  // layout 1 is exact
  uint8_t longer[BOARD_STATUS_LEN + 3];
  memcpy(longer, p.data(), p.size());
  longer[0] = 2;  // a later layout may append
  CHECK(parse_board_status(longer, sizeof longer, back) && back.uptime_ms == 123456);
  longer[0] = 0;
  CHECK(!parse_board_status(longer, BOARD_STATUS_LEN, back));
}

void test_forward_and_send_to_vectors() {
  Bytes inner(SPEC_SAMPLE);
  Payload p;
  CHECK(build_forward(MAC_A, -61, 5000000, inner.b, inner.n, p));
  uint8_t raw[MAX_FRAME];
  size_t n = raw_frame(msg::FORWARD, 7, p, raw);
  Bytes want(FWD_DECODED);
  CHECK(n == want.n && same(raw, want.b, n));
  Envelope e;
  CHECK(parse_forward(p.data(), p.size(), e));
  CHECK(same_mac(e.mac, MAC_A) && e.rssi_dbm == -61 && e.rx_us == 5000000);
  CHECK(e.frame_len == inner.n && same(e.frame, inner.b, inner.n));

  Bytes ping(PING_INNER);
  CHECK(build_send_to(MAC_A, ping.b, ping.n, p));
  n = raw_frame(msg::SEND_TO, 0, p, raw);
  Bytes want_st(SEND_TO_DECODED);
  CHECK(n == want_st.n && same(raw, want_st.b, n));
  CHECK(parse_send_to(p.data(), p.size(), e) && same_mac(e.mac, MAC_A));
  CHECK(e.frame_len == ping.n && frame_crc_ok(e.frame, e.frame_len));
  CHECK(!parse_send_to(p.data(), 7, e));  // header cut

  uint8_t big[MAX_FRAME] = {0};
  CHECK(build_forward(MAC_A, 0, 0, big, MAX_FORWARDED_FRAME, p) && p.size() == MAX_PAYLOAD);
  CHECK(!build_forward(MAC_A, 0, 0, big, MAX_FORWARDED_FRAME + 1, p) && p.size() == 0);
  CHECK(!build_forward(MAC_A, 0, 0, big, FRAME_OVERHEAD - 1, p));
}

void test_frame_reader() {
  FrameReader r;
  uint8_t wire[MAX_WIRE];
  Bytes sample(SPEC_SAMPLE);
  const size_t n = frame_to_wire(sample.b, sample.n, wire);
  std::vector<uint8_t> stream;
  const uint8_t garbage[] = {'x', 'y', 0};
  stream.insert(stream.end(), garbage, garbage + 3);  // COBS-invalid chunk: framing
  stream.insert(stream.end(), wire, wire + n);
  std::vector<uint8_t> bad(wire, wire + n);
  bad[5] ^= 0x40;  // CRC error
  stream.insert(stream.end(), bad.begin(), bad.end());
  stream.push_back(0);  // empty frame: ignored
  stream.insert(stream.end(), wire, wire + n);
  int frames = 0;
  for (size_t i = 0; i < stream.size(); ++i) {
    if (r.feed(stream[i])) {
      ++frames;
      CHECK(r.frame_len() == sample.n && same(r.frame(), sample.b, sample.n));
    }
  }
  CHECK(frames == 2 && r.stats().frames == 2);
  CHECK(r.stats().framing_errors == 1 && r.stats().crc_errors == 1);
  for (size_t i = 0; i + 1 < n; ++i) r.feed(wire[i]);  // a packet ends mid-frame
  r.reset();
  CHECK(r.stats().framing_errors == 2);
  for (int i = 0; i < 600; ++i) r.feed(0x41);  // overlong: one framing error at its end
  CHECK(!r.feed(0) && r.stats().framing_errors == 3);
  FrameView v;
  CHECK(view_frame(sample.b, sample.n, v) && v.type == msg::SAMPLE && v.link_seq == 0x0102);
  CHECK(v.payload_len == 18 && v.payload == sample.b + FRAME_HEADER);
}

/// A link that records packets and answers as told.
class RecordingLink : public PacketLink {
 public:
  RecordingLink() : answer(SENT) {}
  SendResult send_packet(const uint8_t* data, size_t len) {
    if (answer == SENT) packets.push_back(std::vector<uint8_t>(data, data + len));
    return answer;
  }
  size_t receive_packet(uint8_t* buf, size_t cap) {
    if (inbox.empty()) return 0;
    const size_t n = inbox.front().size() < cap ? inbox.front().size() : cap;
    memcpy(buf, inbox.front().data(), n);
    inbox.pop_front();
    return n;
  }
  SendResult answer;
  std::vector<std::vector<uint8_t> > packets;
  std::deque<std::vector<uint8_t> > inbox;
};

/// True if `p` is whole frames only: every 0x00-separated piece a CRC-valid frame, no empty one.
bool whole_frames(const std::vector<uint8_t>& p, int* frames) {
  FrameReader r;
  *frames = 0;
  if (p.empty() || p.back() != 0 || p.front() == 0) return false;
  for (size_t i = 0; i < p.size(); ++i) {
    if (p[i] == 0 && i > 0 && p[i - 1] == 0) return false;  // empty frame
    *frames += r.feed(p[i]) ? 1 : 0;
  }
  return r.stats().framing_errors == 0 && r.stats().crc_errors == 0;
}

/// A LOG frame of `text_len` bytes, wire form.
size_t log_wire(uint16_t seq, size_t text_len, uint8_t* wire) {
  char text[MAX_LOG_TEXT + 1];
  memset(text, 'a' + seq % 26, text_len);
  text[text_len] = 0;
  Payload p;
  build_log(level::INFO, text, p);
  FrameEncoder enc;
  enc.set_next_seq(seq);
  return enc.encode(msg::LOG, p.data(), p.size(), wire);
}

void test_packet_port_packs_whole_frames() {
  RecordingLink link;
  PacketPort port;
  port.begin(&link, ESPNOW_MAX_PAYLOAD);
  CHECK(port.writable() == 0);  // down: the firmware does not pump
  port.set_connected(true);
  const uint8_t lone = 0;
  CHECK(port.write(&lone, 1) == 1);  // the firmware's separator: never sent
  uint8_t w[MAX_WIRE];
  int written = 0;
  for (uint16_t i = 0; i < 20; ++i) {
    const size_t n = log_wire(i, 10 + 9 * i % 120, w);
    // Two pieces, as an OutQueue with a full sink would hand them over.
    CHECK(port.write(w, n / 2) == n / 2 && port.write(w + n / 2, n - n / 2) == n - n / 2);
    ++written;
  }
  port.flush();
  int frames = 0;
  for (size_t i = 0; i < link.packets.size(); ++i) {
    int f = 0;
    CHECK(whole_frames(link.packets[i], &f) && link.packets[i].size() <= ESPNOW_MAX_PAYLOAD);
    frames += f;
  }
  CHECK(frames == written && port.stats().frames_sent == static_cast<uint32_t>(written));
  CHECK(link.packets.size() < static_cast<size_t>(written));  // packed, not one per frame
  CHECK(port.stats().frames_dropped == 0);

  // BUSY keeps the bytes for the next flush; FAILED loses (and counts) them.
  link.packets.clear();
  const size_t n = log_wire(1, 30, w);
  port.write(w, n);
  link.answer = PacketLink::BUSY;
  port.flush();
  CHECK(link.packets.empty() && port.stats().busy == 1);
  link.answer = PacketLink::SENT;
  port.flush();
  CHECK(link.packets.size() == 1);
  port.write(w, n);
  link.answer = PacketLink::FAILED;
  port.flush();
  CHECK(port.stats().frames_dropped == 1);
  link.answer = PacketLink::SENT;

  // A frame larger than a packet can never go: dropped and counted, the next one goes.
  const size_t big = log_wire(2, ESPNOW_MAX_PAYLOAD, w);
  CHECK(big > ESPNOW_MAX_PAYLOAD);
  port.write(w, big);
  const size_t small = log_wire(3, 5, w);
  port.write(w, small);
  link.packets.clear();
  port.flush();
  CHECK(port.stats().frames_dropped == 2 && link.packets.size() == 1);
  // Link loss forgets a half-written frame; the next frame after it is whole.
  port.write(w, small / 2);
  port.set_connected(false);
  port.set_connected(true);
  port.write(w, small);
  link.packets.clear();
  port.flush();
  int f = 0;
  CHECK(link.packets.size() == 1 && whole_frames(link.packets[0], &f) && f == 1);
}

void test_packet_port_reads_commands_per_packet() {
  RecordingLink link;
  PacketPort port;
  port.begin(&link, UDP_MAX_DATAGRAM);
  port.set_connected(true);
  uint8_t w[MAX_WIRE];
  const size_t n = log_wire(4, 3, w);
  link.inbox.push_back(std::vector<uint8_t>(w, w + n - 2));  // cut: no delimiter
  link.inbox.push_back(std::vector<uint8_t>(w, w + n));
  FrameReader r;
  int frames = 0, b;
  while ((b = port.read_byte()) >= 0) frames += r.feed(static_cast<uint8_t>(b)) ? 1 : 0;
  // The cut packet ends in a delimiter handed out by the port: one framing error, then the
  // whole frame of the next packet.
  CHECK(frames == 1 && r.stats().framing_errors + r.stats().crc_errors == 1);
}

void test_wifi_supervisor_backs_off_and_counts_reconnects() {
  const ReconnectSettings s = {5000, 500, 4000};
  WifiSupervisor w;
  w.begin(s, 1000);
  CHECK(w.update(1000, false) == WifiSupervisor::START && w.attempts() == 1);
  CHECK(w.update(1800, false) == WifiSupervisor::NONE);
  CHECK(w.update(1900, true) == WifiSupervisor::CONNECTED && w.up() && w.reconnects() == 0);
  CHECK(w.update(5000, true) == WifiSupervisor::NONE);
  // AP lost at 6000: wait 500, try; every attempt that times out doubles the wait, to 4000.
  CHECK(w.update(6000, false) == WifiSupervisor::LOST);
  CHECK(w.update(6499, false) == WifiSupervisor::NONE);
  CHECK(w.update(6500, false) == WifiSupervisor::START && w.attempts() == 2);
  uint32_t t = 6500;
  const uint32_t waits[] = {1000, 2000, 4000, 4000};
  for (int i = 0; i < 4; ++i) {
    CHECK(w.update(t + s.connect_timeout_ms - 1, false) == WifiSupervisor::NONE);
    t += s.connect_timeout_ms;
    CHECK(w.update(t, false) == WifiSupervisor::GIVE_UP);
    CHECK(w.update(t + waits[i] - 1, false) == WifiSupervisor::NONE);
    t += waits[i];
    CHECK(w.update(t, false) == WifiSupervisor::START);
  }
  CHECK(w.attempts() == 6);
  CHECK(w.update(t + 700, true) == WifiSupervisor::CONNECTED && w.reconnects() == 1);
  // The next loss starts again at the shortest wait.
  CHECK(w.update(t + 800, false) == WifiSupervisor::LOST && w.backoff_ms() == 1000);
  // The driver re-associating during the wait is taken as it is.
  CHECK(w.update(t + 900, true) == WifiSupervisor::CONNECTED && w.reconnects() == 2);
  // Wrap of millis(): no early retry, no stuck wait.
  WifiSupervisor x;
  x.begin(s, 0xFFFFFF00u);
  x.update(0xFFFFFF00u, false);
  CHECK(x.update(0xFFFFFF00u + 100, true) == WifiSupervisor::CONNECTED);
  CHECK(x.update(0xFFFFFFF0u, false) == WifiSupervisor::LOST);
  CHECK(x.update(0x00000100u, false) == WifiSupervisor::NONE);
  CHECK(x.update(0xFFFFFFF0u + 500, false) == WifiSupervisor::START);
}

void test_delivery_watch() {
  DeliveryWatch d(5);
  CHECK(d.update(3, 0) == DeliveryWatch::NONE && !d.lost());
  CHECK(d.update(0, 4) == DeliveryWatch::NONE);
  CHECK(d.update(0, 1) == DeliveryWatch::LOST && d.lost());
  CHECK(d.update(0, 10) == DeliveryWatch::NONE);
  CHECK(d.update(1, 2) == DeliveryWatch::BACK && !d.lost() && d.reconnects() == 1);
  CHECK(d.update(0, 4) == DeliveryWatch::NONE && !d.lost());  // streak restarted at the ACK
}

// ---- Dongle core with small fakes ----

class StepClock : public Clock {
 public:
  StepClock() : us(1000000) {}
  uint32_t now_ms() { return us / 1000; }
  uint32_t now_us() { return us; }
  uint32_t us;
};

class QueueRadio : public DongleRadio {
 public:
  struct Sent {
    uint8_t mac[MAC_LEN];
    std::vector<uint8_t> bytes;
  };
  QueueRadio() : ps_none(false), refuse(false) {}
  bool begin(uint8_t) { return true; }
  bool receive(RadioPacket& out) {
    if (rx.empty()) return false;
    out = rx.front();
    rx.pop_front();
    return true;
  }
  bool send(const uint8_t* mac, const uint8_t* data, size_t len) {
    if (refuse) return false;
    Sent s;
    memcpy(s.mac, mac, MAC_LEN);
    s.bytes.assign(data, data + len);
    sent.push_back(s);
    return true;
  }
  void disable_power_save() { ps_none = true; }
  bool power_save_off() { return ps_none; }
  uint32_t rx_overflows() { return 0; }
  void own_mac(uint8_t* mac) { memset(mac, 0x42, MAC_LEN); }
  void inject(const uint8_t* mac, int8_t rssi, uint32_t rx_us, const std::vector<uint8_t>& b) {
    RadioPacket p;
    memcpy(p.mac, mac, MAC_LEN);
    p.rssi_dbm = rssi;
    p.rx_us = rx_us;
    p.len = static_cast<uint16_t>(b.size());
    memcpy(p.data, b.data(), b.size());
    rx.push_back(p);
  }
  bool ps_none;
  bool refuse;
  std::deque<RadioPacket> rx;
  std::vector<Sent> sent;
};

class CapturePort : public Port {
 public:
  bool connected() { return true; }
  size_t writable() { return 1 << 16; }
  size_t write(const uint8_t* d, size_t n) {
    out.insert(out.end(), d, d + n);
    return n;
  }
  int read_byte() {
    if (in.empty()) return -1;
    const int b = in.front();
    in.pop_front();
    return b;
  }
  std::vector<uint8_t> out;
  std::deque<uint8_t> in;
};

/// The frames of type `type` in `frames`.
std::vector<std::vector<uint8_t> > of_type(const std::vector<std::vector<uint8_t> >& frames,
                                           uint8_t type) {
  std::vector<std::vector<uint8_t> > out;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i][1] == type) out.push_back(frames[i]);
  }
  return out;
}

/// Every frame the dongle sent, decoded.
std::vector<std::vector<uint8_t> > frames_of(const std::vector<uint8_t>& bytes) {
  std::vector<std::vector<uint8_t> > out;
  FrameReader r;
  for (size_t i = 0; i < bytes.size(); ++i) {
    if (r.feed(bytes[i])) out.push_back(std::vector<uint8_t>(r.frame(), r.frame() + r.frame_len()));
  }
  return out;
}

std::vector<uint8_t> wire_of(const uint8_t* raw, size_t n) {
  uint8_t w[MAX_WIRE];
  const size_t k = frame_to_wire(raw, n, w);
  return std::vector<uint8_t>(w, w + k);
}

void host_sends(CapturePort& port, uint8_t type, uint16_t seq, const Payload& p) {
  uint8_t raw[MAX_FRAME];
  const size_t n = raw_frame(type, seq, p, raw);
  const std::vector<uint8_t> w = wire_of(raw, n);
  port.in.insert(port.in.end(), w.begin(), w.end());
}

void test_dongle_forwards_tags_and_routes() {
  const DongleConfig cfg = {"armcap-dongle-test", 1, 5000, 1000};
  StepClock clock;
  QueueRadio radio;
  CapturePort port;
  Dongle d;
  d.begin(cfg, &radio, &clock, &port);
  CHECK(radio.ps_none);
  // One packet, two board frames (a sample and a LOG), then a damaged one.
  Bytes sample(SPEC_SAMPLE);
  std::vector<uint8_t> pkt = wire_of(sample.b, sample.n);
  uint8_t w[MAX_WIRE];
  const size_t n = log_wire(9, 12, w);
  pkt.insert(pkt.end(), w, w + n);
  radio.inject(MAC_A, -61, 5000000, pkt);
  std::vector<uint8_t> damaged = wire_of(sample.b, sample.n);
  damaged[3] ^= 0x08;
  radio.inject(MAC_B, -70, 5000100, damaged);
  d.loop();
  std::vector<std::vector<uint8_t> > fr = frames_of(port.out);
  // HELLO, BOARD_STATUS, LOG (own MAC) at connect; LOGs for new boards and the damage.
  CHECK(fr.size() > 3);
  CHECK(fr[0][1] == msg::HELLO && fr[1][1] == msg::BOARD_STATUS && fr[2][1] == msg::LOG);
  CHECK(of_type(fr, msg::LOG).size() == 4);  // own MAC, board A, board B, damaged frame
  const std::vector<std::vector<uint8_t> > fwd = of_type(fr, msg::FORWARD);
  CHECK(fwd.size() == 2);
  FrameView v;
  Envelope e;
  CHECK(view_frame(fwd[0].data(), fwd[0].size(), v));
  CHECK(parse_forward(v.payload, v.payload_len, e) && same_mac(e.mac, MAC_A));
  CHECK(e.rssi_dbm == -61 && e.rx_us == 5000000);
  CHECK(e.frame_len == sample.n && same(e.frame, sample.b, sample.n));  // byte for byte
  CHECK(view_frame(fwd[1].data(), fwd[1].size(), v));
  CHECK(parse_forward(v.payload, v.payload_len, e));
  CHECK(e.frame[1] == msg::LOG && get_u16(e.frame + 2) == 9);
  CHECK(d.counters().bad_frames == 1 && d.board_count() == 2 && d.board(1).bad_frames == 1);
  // Link sequence: one per frame sent.
  for (size_t i = 0; i < fr.size(); ++i) CHECK(get_u16(&fr[i][2]) == i);

  // PING for the dongle: PONG with its own clock. SEND_TO: the inner frame to that board.
  Payload p;
  p.u32(0xCAFEu);
  host_sends(port, msg::PING, 0, p);
  Bytes ping(PING_INNER);
  build_send_to(MAC_B, ping.b, ping.n, p);
  host_sends(port, msg::SEND_TO, 1, p);
  build_send_to(BROADCAST_MAC, ping.b, ping.n, p);
  host_sends(port, msg::SEND_TO, 2, p);
  uint8_t broken[16];
  memcpy(broken, ping.b, ping.n);
  broken[ping.n - 1] ^= 1;
  build_send_to(MAC_A, broken, ping.n, p);
  host_sends(port, msg::SEND_TO, 3, p);
  port.out.clear();
  clock.us += 500;
  d.loop();
  fr = frames_of(port.out);
  CHECK(!fr.empty() && fr[0][1] == msg::PONG);
  CHECK(get_u32(&fr[0][FRAME_HEADER]) == 0xCAFEu && get_u32(&fr[0][FRAME_HEADER + 4]) == clock.us);
  const std::vector<uint8_t> ping_wire = wire_of(ping.b, ping.n);
  CHECK(radio.sent.size() == 3);  // MAC_B, then broadcast to both known boards
  CHECK(same_mac(radio.sent[0].mac, MAC_B) && radio.sent[0].bytes == ping_wire);
  CHECK(same_mac(radio.sent[1].mac, MAC_A) && same_mac(radio.sent[2].mac, MAC_B));
  CHECK(d.counters().commands_routed == 3 && d.counters().commands_refused == 1);

  // STREAM off: samples are no longer forwarded, everything else still is.
  p.clear();
  p.u8(0);
  host_sends(port, msg::STREAM, 4, p);
  d.loop();
  radio.inject(MAC_A, -60, 6000000, pkt);
  port.out.clear();
  d.loop();
  fr = of_type(frames_of(port.out), msg::FORWARD);
  CHECK(fr.size() == 1 && view_frame(fr[0].data(), fr[0].size(), v));
  CHECK(parse_forward(v.payload, v.payload_len, e) && e.frame[1] == msg::LOG);
}

}  // namespace

int main() {
  test_board_status_vector();
  test_forward_and_send_to_vectors();
  test_frame_reader();
  test_packet_port_packs_whole_frames();
  test_packet_port_reads_commands_per_packet();
  test_wifi_supervisor_backs_off_and_counts_reconnects();
  test_delivery_watch();
  test_dongle_forwards_tags_and_routes();
  return check_summary("firmware wireless tests");
}
