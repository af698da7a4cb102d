// One GY-87 board: MPU6050 with its DMP (quaternions), raw accel/gyro, and its magnetometer.
//
// Owns the sensor's state machine (absent, init, settling, ok, error), FIFO servicing,
// overflow and I2C-error recovery with retry back-off, and its health counters. Must not
// send anything: it hands samples and log lines to the caller. Other sensors are never reset.
#ifndef ARMCAP_IMU_H
#define ARMCAP_IMU_H

#include <stdint.h>

#include "dmp_packet.h"
#include "firmware_config.h"
#include "frame_encoder.h"
#include "i2c_bus.h"
#include "lpf.h"
#include "mag.h"

class MPU6050_6Axis_MotionApps20;  // i2cdevlib

namespace armcap {

/// Receives log lines (level, text); the firmware turns them into LOG frames.
class LogSink {
 public:
  virtual ~LogSink() {}
  /// One line at `level` (level::ERROR ... level::TRACE).
  virtual void log(uint8_t level, const char* text) = 0;
};

/// One MPU6050 + magnetometer on one bus / mux channel.
class ImuSensor {
 public:
  ImuSensor();
  /// Bind to a table row, its settings and its bus; allocates the i2cdevlib object once.
  void attach(const SensorSlot& slot, const SensorSettings& settings, I2cBus* bus, LogSink* log);
  /// Most samples one poll returns (a backlog is drained over several loops).
  static const uint8_t MAX_BATCH = 8;
  /// Initialise or retry when due, else drain the FIFO into `out` (MAX_BATCH entries).
  /// Returns the number of samples; only the newest carries ACCEL/GYRO/MAG.
  uint8_t poll(uint32_t now_ms, SampleData* out);
  SensorStatus status(uint32_t now_ms) const;
  SensorInfo info() const;
  uint8_t id() const { return slot_.id; }

 private:
  bool start(uint32_t now_ms);
  bool configure_dmp();
  uint8_t service(uint32_t now_ms, SampleData* out);
  uint8_t drain(uint32_t now_ms, uint8_t n, SampleData* out);
  bool read_raw(SampleData& out);
  void add_mag(uint32_t now_ms, SampleData& out);
  void overflow(uint32_t now_ms, const char* why);
  bool fail(uint8_t code, uint32_t now_ms, const char* what);
  void logf(uint8_t level, const char* fmt, ...);

  SensorSlot slot_;
  SensorSettings settings_;
  I2cBus* bus_;
  MPU6050_6Axis_MotionApps20* mpu_;
  LogSink* log_;
  Magnetometer mag_;
  LowPass3 lpf_accel_;
  LowPass3 lpf_gyro_;
  uint8_t state_;
  uint8_t err_;
  bool ever_seen_;
  uint16_t packet_size_;
  uint16_t rate_hz_;
  uint32_t period_us_;
  uint16_t sample_seq_;
  uint16_t fifo_overflows_;
  uint16_t i2c_errors_;
  uint8_t pending_flags_;
  uint8_t mag_failures_;
  uint32_t retry_at_ms_;
  uint32_t retry_delay_ms_;
  uint32_t settle_until_ms_;
  uint32_t last_overflow_ms_;
  bool overflow_seen_;
};

}  // namespace armcap

#endif
