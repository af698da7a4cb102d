// Scheduling, commands and fan-out of the shared armcap sensor firmware (see firmware.h).
#include "firmware.h"

#include <Arduino.h>
#include <stdio.h>
#include <string.h>

namespace armcap {

namespace {
const uint8_t ALL_SENSORS = 0xFF;
const uint8_t DELIMITER = 0x00;

bool same_status(const SensorStatus& a, const SensorStatus& b) {
  return a.state == b.state && a.err == b.err;
}
bool same_info(const SensorInfo& a, const SensorInfo& b) {
  return a.mag == b.mag && a.rate_hz == b.rate_hz;
}
}  // namespace

Firmware::Firmware()
    : config_(0), n_sensors_(0), n_links_(0), last_hello_ms_(0), last_status_ms_(0) {
  memset(last_status_, 0, sizeof last_status_);
  memset(last_info_, 0, sizeof last_info_);
}

void Firmware::begin(const FirmwareConfig& config, Port* const* ports, const bool* raw_allowed,
                     int n_ports, TwoWire* const* wires) {
  config_ = &config;
  const uint8_t n_buses = config.bus_count < MAX_BUSES ? config.bus_count : MAX_BUSES;
  for (uint8_t b = 0; b < n_buses; ++b) {
    buses_[b].begin(wires[b], config.bus_has_mux[b], config.mux_address, config.i2c_clock_hz);
  }
  n_sensors_ = config.sensor_count < MAX_SENSORS ? config.sensor_count : MAX_SENSORS;
  for (uint8_t s = 0; s < n_sensors_; ++s) {
    const SensorSlot& slot = config.sensors[s];
    I2cBus* bus = &buses_[slot.bus < n_buses ? slot.bus : 0];
    sensors_[s].attach(slot, config.sensor, bus, this);
  }
  n_links_ = MAX_LINKS;
  if (n_ports < n_links_) n_links_ = n_ports;
  for (int i = 0; i < n_links_; ++i) {
    Link& l = links_[i];
    l.port = ports[i];
    l.raw_allowed = raw_allowed[i];
    l.was_connected = false;
    l.streaming = true;
    l.reported_drops = 0;
    for (uint8_t s = 0; s < MAX_SENSORS; ++s) l.fields[s] = l.raw_allowed ? field::ALL : field::QUAT;
    service_connection(l, millis());  // boot HELLO (sensors still absent)
  }
  // First init attempt of every sensor; its LOG lines follow the boot HELLO, and loop()
  // sends a fresh HELLO as soon as rates and magnetometers are known.
  poll_sensors(millis());
  last_hello_ms_ = millis();
}

void Firmware::service_connection(Link& l, uint32_t now_ms) {
  const bool up = l.port->connected();
  if (up && !l.was_connected) {
    l.queue.clear();
    l.queue.push(&DELIMITER, 1, true);  // a lone 0x00 so earlier bytes never glue onto a frame
    l.was_connected = true;
    send_hello(l);
    send_status(l, now_ms);
  } else if (!up && l.was_connected) {
    l.queue.clear();
  }
  l.was_connected = up;
}

void Firmware::loop() {
  const uint32_t now_ms = millis();
  for (int i = 0; i < n_links_; ++i) {
    service_connection(links_[i], now_ms);
    read_commands(links_[i]);
  }
  poll_sensors(now_ms);
  periodic(now_ms);
  for (int i = 0; i < n_links_; ++i) {
    if (!links_[i].was_connected) continue;
    links_[i].queue.pump(*links_[i].port);
    report_drops(links_[i]);
  }
}

// Once the queue has drained again, say how many frames the host missed (the link sequence
// gap tells the host too; this names the cause).
void Firmware::report_drops(Link& l) {
  const uint32_t drops = l.queue.dropped_samples() + l.queue.dropped_control();
  if (drops == l.reported_drops || l.queue.used() > OutQueue::CAPACITY / 4) return;
  char text[80];
  snprintf(text, sizeof text, "dropped %lu frames: the host was not reading",
           static_cast<unsigned long>(drops - l.reported_drops));
  l.reported_drops = drops;
  build_log(level::WARN, text, scratch_);
  send(l, msg::LOG, scratch_, true);
}

void Firmware::read_commands(Link& l) {
  Command c;
  for (int i = 0; i < MAX_RX_PER_LOOP; ++i) {
    const int b = l.port->read_byte();
    if (b < 0) break;
    if (l.parser.feed(static_cast<uint8_t>(b), c)) handle(l, c);
  }
}

void Firmware::handle(Link& l, const Command& c) {
  switch (c.type) {
    case msg::HELLO_REQ:
      send_hello(l);
      break;
    case msg::STREAM:
      l.streaming = c.stream_on != 0;
      break;
    case msg::SET_FIELDS:
      set_fields(l, c.sensor_id, c.fields);
      break;
    case msg::PING:
      build_pong(c.nonce, micros(), scratch_);
      send(l, msg::PONG, scratch_, true);
      break;
    default:
      break;
  }
}

void Firmware::set_fields(Link& l, uint8_t id, uint8_t fields) {
  if (!l.raw_allowed && (fields & ~field::QUAT)) {
    log(level::WARN, "programming port carries quaternions only: use the native USB port");
    fields &= field::QUAT;
  }
  bool found = false;
  for (uint8_t s = 0; s < n_sensors_; ++s) {
    if (id == ALL_SENSORS || sensors_[s].id() == id) {
      l.fields[s] = fields;
      found = true;
    }
  }
  if (!found) log(level::WARN, "SET_FIELDS for an unknown sensor id");
}

void Firmware::send(Link& l, uint8_t type, const Payload& p, bool control) {
  if (!l.was_connected) return;
  uint8_t wire[MAX_WIRE];
  const size_t n = l.encoder.encode(type, p.data(), p.size(), wire);
  if (n > 0) l.queue.push(wire, n, control);
}

void Firmware::send_hello(Link& l) {
  SensorInfo info[MAX_SENSORS];
  for (uint8_t s = 0; s < n_sensors_; ++s) info[s] = sensors_[s].info();
  build_hello(config_->version, info, n_sensors_, scratch_);
  send(l, msg::HELLO, scratch_, true);
}

void Firmware::send_status(Link& l, uint32_t now_ms) {
  SensorStatus st[MAX_SENSORS];
  for (uint8_t s = 0; s < n_sensors_; ++s) st[s] = sensors_[s].status(now_ms);
  build_status(st, n_sensors_, now_ms, scratch_);
  send(l, msg::STATUS, scratch_, true);
}

void Firmware::send_sample(Link& l, const SampleData& s, int idx) {
  if (!l.streaming) return;
  SampleData out = s;
  out.fields = s.fields & l.fields[idx];
  if (!l.raw_allowed) out.fields &= field::QUAT;
  if (!(out.fields & field::MAG)) out.flags &= static_cast<uint8_t>(~flag::MAG_STALE);
  build_sample(out, scratch_);
  send(l, msg::SAMPLE, scratch_, false);
}

void Firmware::poll_sensors(uint32_t now_ms) {
  SampleData batch[ImuSensor::MAX_BATCH];
  for (uint8_t i = 0; i < n_sensors_; ++i) {
    memset(batch, 0, sizeof batch);
    const uint8_t n = sensors_[i].poll(now_ms, batch);
    for (uint8_t j = 0; j < n; ++j) {
      for (int k = 0; k < n_links_; ++k) send_sample(links_[k], batch[j], i);
    }
  }
}

void Firmware::periodic(uint32_t now_ms) {
  const bool hello_due = now_ms - last_hello_ms_ >= config_->hello_period_ms;
  if (info_changed() || hello_due) {
    for (int i = 0; i < n_links_; ++i) send_hello(links_[i]);
    last_hello_ms_ = now_ms;
  }
  if (status_changed(now_ms) || now_ms - last_status_ms_ >= config_->status_period_ms) {
    for (int i = 0; i < n_links_; ++i) send_status(links_[i], now_ms);
    last_status_ms_ = now_ms;
  }
}

bool Firmware::status_changed(uint32_t now_ms) {
  bool changed = false;
  for (uint8_t s = 0; s < n_sensors_; ++s) {
    const SensorStatus st = sensors_[s].status(now_ms);
    if (!same_status(st, last_status_[s])) changed = true;
    last_status_[s] = st;
  }
  return changed;
}

bool Firmware::info_changed() {
  bool changed = false;
  for (uint8_t s = 0; s < n_sensors_; ++s) {
    const SensorInfo in = sensors_[s].info();
    if (!same_info(in, last_info_[s])) changed = true;
    last_info_[s] = in;
  }
  return changed;
}

void Firmware::send_control(uint8_t type, const Payload& p) {
  for (int i = 0; i < n_links_; ++i) send(links_[i], type, p, true);
}

void Firmware::send_hello_now() {
  for (int i = 0; i < n_links_; ++i) send_hello(links_[i]);
  last_hello_ms_ = millis();
}

void Firmware::log(uint8_t lvl, const char* text) {
  Payload p;
  build_log(lvl, text, p);
  for (int i = 0; i < n_links_; ++i) send(links_[i], msg::LOG, p, true);
}

uint32_t Firmware::dropped_frames() const {
  uint32_t n = 0;
  for (int i = 0; i < n_links_; ++i) {
    n += links_[i].queue.dropped_samples() + links_[i].queue.dropped_control();
  }
  return n;
}

}  // namespace armcap
