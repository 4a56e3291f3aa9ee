find_package(GTest REQUIRED)
include(GoogleTest)

add_library(mmt_test_support test_support.cc mesh_readers.cc piece_support.cc volume_support.cc)
target_link_libraries(mmt_test_support PUBLIC mmt_core GTest::gtest)
if(MMT_SANITIZE)
  target_compile_definitions(mmt_test_support PUBLIC MMT_SANITIZED_BUILD)
  if(MMT_SANITIZE MATCHES "thread")
    target_compile_definitions(mmt_test_support PUBLIC MMT_THREAD_SANITIZED_BUILD)
  endif()
endif()

function(mmt_test name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE mmt_test_support GTest::gtest_main ${ARGN})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

mmt_test(cube_decomposition_test)
mmt_test(surface_sweep_test)
mmt_test(io_test mmt_io)
find_package(BZip2 REQUIRED)
find_package(ZLIB REQUIRED)
mmt_test(damaged_input_test mmt_io BZip2::BZip2 ZLIB::ZLIB)
find_package(nlohmann_json REQUIRED)
mmt_test(cli_test nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE MMT_BINARY="$<TARGET_FILE:mmt>")
add_dependencies(cli_test mmt)
mmt_test(pipeline_test)
mmt_test(packed_ints_test)
mmt_test(piece_stitching_test)
mmt_test(phantom_test mmt_io)
# Real volumes made by others; the tests skip when the folder is absent.
set(MMT_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Real segmented volumes")
target_compile_definitions(phantom_test PRIVATE MMT_SHARED_DATA="${MMT_SHARED_DATA}")
mmt_test(mesh_statistics_test)
# The files read back by independent readers (meshio, VTK: Debian's python3-meshio, python3-vtk9).
find_program(MMT_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(MMT_SYSTEM_PYTHON)
  add_test(NAME independent_readers
           COMMAND ${MMT_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/independent_readers_check.py
                   $<TARGET_FILE:mmt> ${CMAKE_CURRENT_BINARY_DIR}/independent_readers)
  set_tests_properties(independent_readers PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
if(MMT_SYSTEM_PYTHON)
  # The Python example client (client/python) against a real server process.
  add_test(NAME python_client
           COMMAND ${MMT_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python_client_check.py
                   $<TARGET_FILE:mmt> $<TARGET_FILE:mmt-server>
                   ${PROJECT_SOURCE_DIR}/client/python/mesh_client.py
                   ${CMAKE_CURRENT_BINARY_DIR}/python_client)
  set_tests_properties(python_client PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
mmt_test(volume_mesh_test)
mmt_test(volume_io_test mmt_io)
mmt_test(element_quality_test)
find_package(CGAL REQUIRED)
# Independent checks by CGAL (exact predicates): self-intersection, crossings.
add_library(mmt_cgal_checks cgal_checks.cc)
target_link_libraries(mmt_cgal_checks PUBLIC mmt_test_support PRIVATE CGAL::CGAL)
mmt_test(fe_mesh_test mmt_io mmt_cgal_checks)
target_compile_definitions(fe_mesh_test PRIVATE MMT_SHARED_DATA="${MMT_SHARED_DATA}")
mmt_test(smoothing_simplification_test mmt_cgal_checks)
mmt_test(triangle_intersection_test CGAL::CGAL)
mmt_test(box_pair_grid_test)
# Raw calls for the service tests.
add_library(mmt_call_support call_support.cc)
target_link_libraries(mmt_call_support PUBLIC mmt_wire)
mmt_test(service_test mmt_service mmt_client_commands mmt_call_support)
target_compile_definitions(service_test PRIVATE MMT_BINARY="$<TARGET_FILE:mmt>")
add_dependencies(service_test mmt)
mmt_test(security_test mmt_service mmt_client_commands)
mmt_test(scale_out_test mmt_service mmt_client_commands mmt_call_support)
target_compile_definitions(scale_out_test PRIVATE MMT_BINARY="$<TARGET_FILE:mmt>")
add_dependencies(scale_out_test mmt)
mmt_test(load_test mmt_wire)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
mmt_test(mesh_codec_test mmt_wire PkgConfig::ZSTD)
target_compile_definitions(load_test PRIVATE MMT_SERVER_BINARY="$<TARGET_FILE:mmt-server>")
add_dependencies(load_test mmt-server)
# The container image (deploy/build-image.sh) where buildah is present; label "image".
add_test(NAME image_build COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/image_build_check.sh)
set_tests_properties(image_build PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 3600 LABELS image RUN_SERIAL TRUE)
# Pictures (core/render): pixels, legend, VTU reader; SVG and PDF through independent readers.
mmt_test(render_test mmt_render mmt_io PkgConfig::CAIRO)
if(MMT_SYSTEM_PYTHON)
  add_test(NAME render_readers
           COMMAND ${MMT_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/render_readers_check.py
                   $<TARGET_FILE:mmt> ${CMAKE_CURRENT_BINARY_DIR}/render_readers)
  set_tests_properties(render_readers PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
