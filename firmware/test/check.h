// The tiny check harness of the firmware's host unit tests: CHECK(cond) counts and reports,
// check_summary() prints the totals and gives the exit status.
//
// Owns counting only. Must not stop at the first failure: every check runs and is reported.
#ifndef ARMCAP_TEST_CHECK_H
#define ARMCAP_TEST_CHECK_H

#include <stdio.h>
#include <string.h>

namespace check {
/// Totals of this test binary (one definition per binary: the test's main file).
extern int failures;
extern int checks;
}  // namespace check

#define CHECK(cond)                                                                \
  do {                                                                             \
    ++check::checks;                                                               \
    if (!(cond)) {                                                                 \
      ++check::failures;                                                           \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);     \
    }                                                                              \
  } while (0)

/// Print "<name>: N checks, M failures"; returns the process exit status.
inline int check_summary(const char* name) {
  printf("%s: %d checks, %d failures\n", name, check::checks, check::failures);
  return check::failures == 0 ? 0 : 1;
}

/// Bytes of a hex string ("01 21 05"); returns the count written (at most cap).
inline size_t check_hex(const char* s, unsigned char* out, size_t cap) {
  size_t n = 0;
  unsigned v = 0;
  int off = 0;
  while (*s && n < cap) {
    if (sscanf(s, "%2x%n", &v, &off) != 1) break;
    out[n++] = static_cast<unsigned char>(v);
    s += off;
    while (*s == ' ') ++s;
  }
  return n;
}

#endif
