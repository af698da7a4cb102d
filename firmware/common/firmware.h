// The armcap sensor firmware shared by the Due and the ESP32 boards: sensors in, frames out,
// commands in, on one or two ports (serial ports, or a wireless board's packet link).
//
// Owns scheduling (HELLO every 5 s, STATUS at 1 Hz and on change), per-port streaming state
// and field selection, command handling, and LOG fan-out. Its configuration comes from the
// sketch (FirmwareConfig). Must not touch I2C registers (imu.*, mag.*) or frame bytes
// (frame_encoder.*); must never wait on a port.
#ifndef ARMCAP_FIRMWARE_H
#define ARMCAP_FIRMWARE_H

#include <stdint.h>

#include "firmware_config.h"
#include "frame_encoder.h"
#include "i2c_bus.h"
#include "imu.h"
#include "out_queue.h"

namespace armcap {

/// One port's encoder, queue, command parser and streaming choices.
struct Link {
  Port* port;
  bool raw_allowed;  ///< false on the 115200-baud programming port: quaternions only
  bool was_connected;
  bool streaming;
  uint8_t fields[MAX_SENSORS];
  uint32_t reported_drops;  ///< dropped frames already announced in a LOG
  FrameEncoder encoder;
  OutQueue queue;
  CommandParser parser;
};

/// Everything the sketch runs; one instance.
class Firmware : public LogSink {
 public:
  /// Most command bytes read per port per loop (keeps the loop short under a flood).
  static const int MAX_RX_PER_LOOP = 64;
  /// Up to two ports (native USB and programming port).
  static const int MAX_LINKS = 2;

  Firmware();
  /// Bind the configuration (kept by pointer: it must outlive the firmware), the ports
  /// (`raw_allowed` per port) and one TwoWire per bus; start buses and sensors. Call once.
  void begin(const FirmwareConfig& config, Port* const* ports, const bool* raw_allowed,
             int n_ports, TwoWire* const* wires);
  /// One pass of the main loop; never blocks on a port.
  void loop();
  /// Send a LOG line on every port.
  void log(uint8_t lvl, const char* text);
  /// Send one control frame (HELLO/STATUS class: uses the queue's reserve) on every port.
  void send_control(uint8_t type, const Payload& p);
  /// Send a HELLO on every port now (e.g. after a wireless link came back).
  void send_hello_now();
  /// Frames dropped because a port's queue was full, summed over ports.
  uint32_t dropped_frames() const;
  /// Sensors in use (the table's rows, at most MAX_SENSORS).
  uint8_t sensor_count() const { return n_sensors_; }

 private:
  void service_connection(Link& l, uint32_t now_ms);
  void report_drops(Link& l);
  void read_commands(Link& l);
  void handle(Link& l, const Command& c);
  void set_fields(Link& l, uint8_t id, uint8_t fields);
  void send(Link& l, uint8_t type, const Payload& p, bool control);
  void send_hello(Link& l);
  void send_status(Link& l, uint32_t now_ms);
  void send_sample(Link& l, const SampleData& s, int idx);
  void poll_sensors(uint32_t now_ms);
  void periodic(uint32_t now_ms);
  bool status_changed(uint32_t now_ms);
  bool info_changed();

  const FirmwareConfig* config_;
  I2cBus buses_[MAX_BUSES];
  ImuSensor sensors_[MAX_SENSORS];
  uint8_t n_sensors_;
  Link links_[MAX_LINKS];
  int n_links_;
  SensorStatus last_status_[MAX_SENSORS];
  SensorInfo last_info_[MAX_SENSORS];
  uint32_t last_hello_ms_;
  uint32_t last_status_ms_;
  Payload scratch_;
};

}  // namespace armcap

#endif
