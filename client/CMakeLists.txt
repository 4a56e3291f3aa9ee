find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)

add_library(mmt_client_commands
  health_command.cc
  mesh_command.cc
  phantom_command.cc
  progress_bar.cc
  remote_mesh.cc
  render_command.cc
  scale_out.cc
  transport_diagnosis.cc
)
target_link_libraries(mmt_client_commands PUBLIC mmt_core mmt_io mmt_render mmt_wire spdlog::spdlog)

add_executable(mmt main.cc)
target_link_libraries(mmt PRIVATE mmt_client_commands CLI11::CLI11)
install(TARGETS mmt RUNTIME DESTINATION bin)
