// Feeds a file of host-to-device bytes through the firmware's CommandParser and prints what it
// understood, one line per command, then its counters. Used by tests/firmware/firmware_crosslang.rs.
//   HELLO_REQ | STREAM on | SET_FIELDS id fields | PING nonce
//   STATS frames framing crc parse
#include <stdio.h>

#include "../common/frame_encoder.h"

using namespace armcap;

static void print_command(const Command& c) {
  switch (c.type) {
    case msg::HELLO_REQ:
      printf("HELLO_REQ\n");
      break;
    case msg::STREAM:
      printf("STREAM %u\n", c.stream_on);
      break;
    case msg::SET_FIELDS:
      printf("SET_FIELDS %u %u\n", c.sensor_id, c.fields);
      break;
    case msg::PING:
      printf("PING %u\n", c.nonce);
      break;
    default:
      printf("UNKNOWN %u\n", c.type);
  }
}

int main(int argc, char** argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s INPUT\n", argv[0]);
    return 2;
  }
  FILE* in = fopen(argv[1], "rb");
  if (!in) {
    perror("open");
    return 2;
  }
  CommandParser parser;
  Command cmd;
  int c;
  while ((c = fgetc(in)) != EOF) {
    if (parser.feed(static_cast<uint8_t>(c), cmd)) print_command(cmd);
  }
  fclose(in);
  const CommandStats& s = parser.stats();
  printf("STATS %u %u %u %u\n", s.frames, s.framing_errors, s.crc_errors, s.parse_errors);
  return 0;
}
