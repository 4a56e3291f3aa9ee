find_package(GTest REQUIRED)
include(GoogleTest)

add_library(mmt_test_support test_support.cc)
target_link_libraries(mmt_test_support PUBLIC mmt_core GTest::gtest)

function(mmt_test name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE mmt_test_support GTest::gtest_main ${ARGN})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

mmt_test(cube_decomposition_test)
mmt_test(surface_sweep_test)
