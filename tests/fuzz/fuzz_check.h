// A check that stops the fuzzer (and names what failed) when a property does not hold.
#ifndef MMT_TESTS_FUZZ_FUZZ_CHECK_H_
#define MMT_TESTS_FUZZ_FUZZ_CHECK_H_

#include <cstdio>
#include <cstdlib>
#include <string>

#define MMT_FUZZ_CHECK(condition, what)                                                \
  do {                                                                                 \
    if (!(condition)) {                                                                \
      std::fprintf(stderr, "%s:%d: %s: %s\n", __FILE__, __LINE__, #condition,          \
                   std::string(what).c_str());                                         \
      std::abort();                                                                    \
    }                                                                                  \
  } while (false)

#endif  // MMT_TESTS_FUZZ_FUZZ_CHECK_H_
