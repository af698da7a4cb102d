// Minimal declaration of the i2cdevlib class imu.cpp uses (Electronic Cats "MPU6050" >= 1.0)
// for the cross-compile check (`make cross`). Same names and signatures as the library for
// that subset; nothing links. Must not grow beyond what the portable code uses.
#ifndef ARMCAP_CROSS_MPU6050_MOTIONAPPS20_H
#define ARMCAP_CROSS_MPU6050_MOTIONAPPS20_H

#include <stdint.h>

class MPU6050_6Axis_MotionApps20 {
 public:
  MPU6050_6Axis_MotionApps20(uint8_t address = 0x68, void* wireObj = 0);
  void initialize();
  uint8_t dmpInitialize();
  uint16_t dmpGetFIFOPacketSize();
  bool writeMemoryBlock(const uint8_t* data, uint16_t dataSize, uint8_t bank = 0,
                        uint8_t address = 0, bool verify = true, bool useProgMem = false);
  void setDMPEnabled(bool enabled);
  void setI2CMasterModeEnabled(bool enabled);
  void setI2CBypassEnabled(bool enabled);
  void resetFIFO();
  void setXGyroOffset(int16_t offset);
  void setYGyroOffset(int16_t offset);
  void setZGyroOffset(int16_t offset);
  void setXAccelOffset(int16_t offset);
  void setYAccelOffset(int16_t offset);
  void setZAccelOffset(int16_t offset);
};

#endif
