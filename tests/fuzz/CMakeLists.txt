# libFuzzer targets (configure with clang and MMT_SANITIZE=address,undefined,fuzzer-no-link).
# Run with tests/fuzz/run_fuzzers.sh; the seed corpora are in tests/fuzz/corpus/.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "MMT_BUILD_FUZZERS needs clang (CXX=clang++)")
endif()
find_package(GTest REQUIRED)
if(NOT TARGET mmt_test_support)
  add_library(mmt_fuzz_support ../test_support.cc ../piece_support.cc ../volume_support.cc)
  target_link_libraries(mmt_fuzz_support PUBLIC mmt_core GTest::gtest)
  set(MMT_FUZZ_SUPPORT mmt_fuzz_support)
else()
  set(MMT_FUZZ_SUPPORT mmt_test_support)
endif()

function(mmt_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

mmt_fuzzer(request_stream_fuzzer mmt_wire)
mmt_fuzzer(mesh_fuzzer ${MMT_FUZZ_SUPPORT})
add_executable(fuzz_seeds fuzz_seeds.cc)
target_link_libraries(fuzz_seeds PRIVATE mmt_wire)
