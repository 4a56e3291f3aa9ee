# mmt-server: the gRPC meshing service, a thin layer over the core.
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_library(GRPCPP_REFLECTION grpc++_reflection REQUIRED)
find_package(prometheus-cpp REQUIRED)

add_library(mmt_service
  access_control.cc
  idle_memory_release.cc
  job_scheduler.cc
  mesh_call.cc
  mesh_server.cc
  service_metrics.cc
  upload_watchdog.cc
)
target_link_libraries(mmt_service PUBLIC mmt_wire mmt_report mmt_render spdlog::spdlog ${GRPCPP_REFLECTION}
                      PRIVATE prometheus-cpp::pull prometheus-cpp::core)

add_executable(mmt-server server_main.cc)
target_link_libraries(mmt-server PRIVATE mmt_service CLI11::CLI11)
install(TARGETS mmt-server RUNTIME DESTINATION bin)
