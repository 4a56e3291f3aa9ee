cmake_minimum_required(VERSION 3.25)
# C is enabled for ITK's CMake configuration (its HDF5 module compiles a C test).
project(mmt VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(MMT_BUILD_TESTS "Build the test suites" ON)
option(MMT_BUILD_BENCH "Build the benchmarks" ON)

find_package(absl REQUIRED)
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Sanitized builds for CI: "address,undefined" or "thread". Any report fails the test.
set(MMT_SANITIZE "" CACHE STRING "Sanitizers to build with: address,undefined or thread")
if(MMT_SANITIZE)
  add_compile_options(-fsanitize=${MMT_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${MMT_SANITIZE})
endif()
option(MMT_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" OFF)

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)
if(MMT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MMT_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
if(MMT_BUILD_BENCH)
  add_subdirectory(bench)
endif()
