// Small file helpers shared by the host simulations: timed command scripts in, binary
// records out.
//
// Owns the script format ("<t_ms> <hex bytes>" per line) and little-endian record writing.
// Must not know any scenario.
#ifndef ARMCAP_SIM_IO_H
#define ARMCAP_SIM_IO_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include <string>
#include <vector>

/// Bytes the simulated host sends at a time.
struct TimedBytes {
  uint32_t t_ms;
  std::vector<uint8_t> bytes;
};

/// Read a script of "<t_ms> <hex bytes>" lines (missing file = no commands).
inline std::vector<TimedBytes> read_script(const char* path) {
  std::vector<TimedBytes> out;
  FILE* f = fopen(path, "r");
  if (!f) return out;
  char line[4096];
  while (fgets(line, sizeof line, f)) {
    char* p = line;
    TimedBytes tb;
    tb.t_ms = static_cast<uint32_t>(strtoul(p, &p, 10));
    for (;;) {
      char* q = p;
      const unsigned long b = strtoul(p, &q, 16);
      if (q == p) break;
      tb.bytes.push_back(static_cast<uint8_t>(b));
      p = q;
    }
    out.push_back(tb);
  }
  fclose(f);
  return out;
}

/// Append `v` little-endian in `n` bytes.
inline void put_le(std::vector<uint8_t>& out, uint64_t v, int n) {
  for (int i = 0; i < n; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

/// Write `bytes` to `path`; false on failure.
inline bool save_file(const std::string& path, const std::vector<uint8_t>& bytes) {
  FILE* f = fopen(path.c_str(), "wb");
  if (!f) return false;
  const bool ok = fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  return fclose(f) == 0 && ok;
}

#endif
