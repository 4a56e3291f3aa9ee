find_package(GTest REQUIRED)
include(GoogleTest)

add_library(mmt_test_support test_support.cc mesh_readers.cc)
target_link_libraries(mmt_test_support PUBLIC mmt_core GTest::gtest)

function(mmt_test name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE mmt_test_support GTest::gtest_main ${ARGN})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

mmt_test(cube_decomposition_test)
mmt_test(surface_sweep_test)
mmt_test(io_test mmt_io)
find_package(nlohmann_json REQUIRED)
mmt_test(cli_test nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE MMT_BINARY="$<TARGET_FILE:mmt>")
add_dependencies(cli_test mmt)
mmt_test(pipeline_test)
mmt_test(phantom_test mmt_io)
# Real volumes made by others; the tests skip when the folder is absent.
set(MMT_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Real segmented volumes")
target_compile_definitions(phantom_test PRIVATE MMT_SHARED_DATA="${MMT_SHARED_DATA}")
