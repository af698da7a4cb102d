// Frames packed into packets (see packet_port.h).
#include "packet_port.h"

#include <string.h>

namespace armcap {

namespace {
const uint8_t DELIMITER = 0x00;
}  // namespace

PacketPort::PacketPort()
    : link_(0), max_packet_(MAX_PACKET), up_(false), used_(0), complete_(0), in_len_(0),
      in_pos_(0), in_ended_(true) {
  memset(&stats_, 0, sizeof stats_);
}

void PacketPort::begin(PacketLink* link, size_t max_packet) {
  link_ = link;
  max_packet_ = max_packet < MAX_PACKET ? max_packet : MAX_PACKET;
}

void PacketPort::set_connected(bool up) {
  if (!up && used_ > 0) {
    stats_.frames_dropped += count_frames(out_, complete_);
    used_ = complete_ = 0;
  }
  up_ = up;
}

size_t PacketPort::writable() { return up_ ? BUFFER - used_ : 0; }

size_t PacketPort::count_frames(const uint8_t* p, size_t n) {
  size_t frames = 0;
  for (size_t i = 0; i < n; ++i) frames += p[i] == DELIMITER ? 1 : 0;
  return frames;
}

// Bytes are copied as they come; a delimiter that would start the buffer or follow another
// one is an empty frame (the firmware's lone separator) and never goes into a packet.
size_t PacketPort::write(const uint8_t* data, size_t len) {
  size_t taken = 0;
  while (taken < len && used_ < BUFFER) {
    const uint8_t b = data[taken++];
    if (b == DELIMITER) {
      if (used_ == complete_) continue;  // empty frame
      out_[used_++] = b;
      complete_ = used_;
    } else {
      out_[used_++] = b;
    }
  }
  if (complete_ >= max_packet_) send_ready(false);
  return taken;
}

// The longest run of whole frames from the front that fits one packet (0 if the first
// frame alone is too big).
size_t PacketPort::take_len() const {
  size_t take = 0;
  for (size_t i = 0; i < complete_ && i < max_packet_; ++i) {
    if (out_[i] == DELIMITER) take = i + 1;
  }
  return take;
}

void PacketPort::drop_front(size_t n) {
  memmove(out_, out_ + n, used_ - n);
  used_ -= n;
  complete_ -= n;
}

// all = false: only packets that are as full as they can get (more whole frames are waiting
// than one packet holds); all = true: everything whole, e.g. at the end of a loop pass.
void PacketPort::send_ready(bool all) {
  while (complete_ > 0 && (all || complete_ >= max_packet_)) {
    size_t take = take_len();
    if (take == 0) {  // one frame longer than a packet: it can never be sent
      const void* z = memchr(out_, DELIMITER, complete_);
      take = static_cast<const uint8_t*>(z) - out_ + 1;
      stats_.frames_dropped += 1;
      drop_front(take);
      continue;
    }
    const PacketLink::SendResult r = link_->send_packet(out_, take);
    if (r == PacketLink::BUSY) {
      ++stats_.busy;
      return;
    }
    const size_t frames = count_frames(out_, take);
    if (r == PacketLink::SENT) {
      ++stats_.packets_sent;
      stats_.frames_sent += frames;
    } else {
      stats_.frames_dropped += frames;
    }
    drop_front(take);
  }
}

void PacketPort::flush() {
  if (up_ && link_) send_ready(true);
}

// A received packet holds whole frames; if one ends without its delimiter, a delimiter is
// handed out before the next packet so its bytes never glue onto the next frame.
int PacketPort::read_byte() {
  if (in_pos_ == in_len_) {
    if (!link_) return -1;
    const size_t n = link_->receive_packet(in_, sizeof in_);
    if (n == 0) return -1;
    in_len_ = n;
    in_pos_ = 0;
    if (!in_ended_) {
      in_ended_ = true;
      return DELIMITER;
    }
  }
  const uint8_t b = in_[in_pos_++];
  in_ended_ = b == DELIMITER;
  return b;
}

}  // namespace armcap
