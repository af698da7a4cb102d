// Simulated radios for host runs of the ESP32 board and dongle cores: an access point that
// can vanish, a Wi-Fi station with the ESP32's power-save default, a UDP socket that records
// datagrams, and an ESP-NOW "air" between boards and a dongle with range gaps, RSSI and
// delivery reports.
//
// Owns the behaviour the cores rely on, as far as it is modelled (see each class), plus
// recording what went over the air. Uses the fake clock of Arduino.h. Must not know the
// cores' internals: it only sees calls on the board_io.h / dongle_io.h interfaces.
#ifndef ARMCAP_FAKE_RADIO_H
#define ARMCAP_FAKE_RADIO_H

#include <stddef.h>
#include <stdint.h>

#include <deque>
#include <vector>

#include "board_io.h"
#include "clock.h"
#include "dongle_io.h"

/// The fake clock of Arduino.h as a Clock.
class HostClock : public armcap::Clock {
 public:
  uint32_t now_ms();
  uint32_t now_us();
};

/// An access point: up except in outage windows.
class FakeAccessPoint {
 public:
  FakeAccessPoint() : rssi_dbm(-58), channel(6) {}
  /// The AP is gone in [from, to) µs.
  void outage(uint64_t from_us, uint64_t to_us);
  bool up() const;
  int8_t rssi_dbm;
  uint8_t channel;

 private:
  std::vector<uint64_t> from_, to_;
};

/// One ESP-NOW packet in flight or delivered.
struct AirPacket {
  uint64_t sent_us;
  uint64_t arrives_us;
  bool to_dongle;                    ///< board -> dongle (else dongle -> board)
  uint8_t mac[armcap::MAC_LEN];      ///< the board's address
  int8_t rssi_dbm;
  bool delivered;
  std::vector<uint8_t> bytes;
};

class FakeEspNowLink;

/// The ESP-NOW medium: each board has an address, an RSSI and out-of-range windows; one
/// packet is on the channel at a time (a packet waits for the one before it, then takes its
/// air time); a packet to or from a board out of range is lost and a sending board gets a
/// failed delivery. Every packet is recorded.
class FakeAir {
 public:
  FakeAir() : channel_free_us_(0) {}
  /// Air time of an ESP-NOW packet at 1 Mbit/s plus a fixed MAC overhead, µs.
  static uint64_t air_time_us(size_t len);
  void add_board(FakeEspNowLink* link) { boards_.push_back(link); }
  FakeEspNowLink* board(const uint8_t* mac);
  /// Board -> dongle; returns false if more packets are in flight than the radio queues.
  bool send_to_dongle(FakeEspNowLink* from, const uint8_t* data, size_t len);
  /// Dongle -> board; false if the board is unknown (never heard).
  bool send_to_board(const uint8_t* mac, const uint8_t* data, size_t len);
  /// Deliver everything whose time has come.
  void deliver_due();
  /// Next packet that reached the dongle, if any.
  bool take_for_dongle(armcap::RadioPacket& out);
  std::vector<AirPacket> log;  ///< every packet sent, in send order

 private:
  void put_on_air(AirPacket& p, size_t len);
  std::vector<FakeEspNowLink*> boards_;
  uint64_t channel_free_us_;
  std::deque<size_t> in_flight_;  // indexes into log
  std::deque<armcap::RadioPacket> dongle_rx_;
};

/// A board's ESP-NOW side: its PacketLink to the dongle, plus what the air tells its radio.
class FakeEspNowLink : public armcap::PacketLink {
 public:
  /// Packets the radio queues before esp_now_send reports it busy.
  static const size_t MAX_IN_FLIGHT = 4;
  FakeEspNowLink(FakeAir* air, const uint8_t* mac, int8_t rssi_dbm);
  SendResult send_packet(const uint8_t* data, size_t len);
  size_t receive_packet(uint8_t* buf, size_t cap);
  /// The board is out of the dongle's range in [from, to) µs.
  void out_of_range(uint64_t from_us, uint64_t to_us);
  bool in_range() const;
  uint8_t mac[armcap::MAC_LEN];
  int8_t rssi_dbm;
  uint32_t ok, failed;        ///< deliveries not yet taken by the radio
  size_t in_flight;
  std::deque<std::vector<uint8_t> > inbox;  ///< commands from the dongle
  int8_t last_rx_rssi;

 private:
  FakeAir* air_;
  uint64_t gone_from_, gone_to_;
};

/// Wi-Fi station of an ESP32 board. Models: association takes ASSOCIATE_US once the AP is
/// up; the AP vanishing drops the association at once; every start (station or ESP-NOW)
/// puts the driver back in modem sleep (WIFI_PS_MIN_MODEM, the ESP32 default) until power
/// save is turned off again. Records every call the tests assert on.
class FakeStationRadio : public armcap::Radio {
 public:
  /// Association and DHCP after WiFi.begin(), µs.
  static const uint64_t ASSOCIATE_US = 800000;
  explicit FakeStationRadio(FakeAccessPoint* ap) : ap(ap), espnow(0), started_(false),
      started_us_(0), ps_none_(false), disable_calls(0), station_starts(0) {}
  void start_station(const char* ssid, const char* password);
  void stop_station();
  bool associated();
  bool start_espnow(uint8_t channel, const uint8_t* peer_mac);
  void disable_power_save();
  bool power_save_off() { return ps_none_; }
  int8_t rssi_dbm();
  uint8_t channel();
  void take_deliveries(uint32_t& ok, uint32_t& failed);
  FakeAccessPoint* ap;
  FakeEspNowLink* espnow;  ///< set for an ESP-NOW board
  std::vector<uint32_t> start_times_ms;  ///< when each association attempt began

 private:
  bool started_;
  uint64_t started_us_;
  bool ps_none_;

 public:
  uint32_t disable_calls;
  uint32_t station_starts;
};

/// UDP socket: a datagram is sent only while the station is associated and the socket open;
/// each one is recorded with its time and whether power save was off at that moment.
class FakeUdpSocket : public armcap::UdpSocket {
 public:
  struct Datagram {
    uint64_t t_us;
    bool ps_off;
    std::vector<uint8_t> bytes;
  };
  explicit FakeUdpSocket(FakeStationRadio* radio) : opens(0), radio_(radio), open_(false) {}
  bool open(uint16_t local_port);
  SendResult send_packet(const uint8_t* data, size_t len);
  size_t receive_packet(uint8_t* buf, size_t cap);
  std::vector<Datagram> sent;
  std::deque<std::vector<uint8_t> > inbox;  ///< datagrams from the host
  uint32_t opens;

 private:
  FakeStationRadio* radio_;
  bool open_;
};

/// Dongle radio on the fake air.
class FakeDongleRadio : public armcap::DongleRadio {
 public:
  explicit FakeDongleRadio(FakeAir* air) : air_(air), ps_none_(false), started_(false) {}
  bool begin(uint8_t channel);
  bool receive(armcap::RadioPacket& out);
  bool send(const uint8_t* mac, const uint8_t* data, size_t len);
  void disable_power_save() { ps_none_ = true; }
  bool power_save_off() { return ps_none_; }
  uint32_t rx_overflows() { return 0; }
  void own_mac(uint8_t* mac);

 private:
  FakeAir* air_;
  bool ps_none_;
  bool started_;
};

/// A battery that reads a fixed voltage.
class FakeBattery : public armcap::Battery {
 public:
  explicit FakeBattery(uint16_t mv) : mv_(mv) {}
  uint16_t millivolts() { return mv_; }

 private:
  uint16_t mv_;
};

/// A serial port to the host with no flow limit: everything written is received.
class FakeHostPort : public armcap::Port {
 public:
  FakeHostPort() : open(true) {}
  bool connected() { return open; }
  size_t writable() { return open ? SIZE_MAX_WRITE : 0; }
  size_t write(const uint8_t* data, size_t len);
  int read_byte();
  static const size_t SIZE_MAX_WRITE = 4096;
  bool open;
  std::vector<uint8_t> received;
  std::deque<uint8_t> rx;
};

#endif
