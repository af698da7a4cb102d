// Non-blocking output queue (see out_queue.h).
#include "out_queue.h"

#include <string.h>

namespace armcap {

bool OutQueue::push(const uint8_t* frame, size_t len, bool control) {
  size_t limit = CAPACITY;
  if (!control) limit -= CONTROL_RESERVE;
  if (len == 0 || used_ + len > limit) {
    if (control) {
      ++dropped_control_;
    } else {
      ++dropped_samples_;
    }
    return false;
  }
  const size_t first = len < CAPACITY - head_ ? len : CAPACITY - head_;
  memcpy(buf_ + head_, frame, first);
  memcpy(buf_, frame + first, len - first);
  head_ = (head_ + len) % CAPACITY;
  used_ += len;
  return true;
}

size_t OutQueue::pump(ByteSink& sink) {
  size_t moved = 0;
  while (used_ > 0) {
    size_t room = sink.writable();
    if (room == 0) break;
    size_t chunk = used_ < CAPACITY - tail_ ? used_ : CAPACITY - tail_;
    if (chunk > room) chunk = room;
    const size_t n = sink.write(buf_ + tail_, chunk);
    if (n == 0) break;
    tail_ = (tail_ + n) % CAPACITY;
    used_ -= n;
    moved += n;
  }
  return moved;
}

}  // namespace armcap
