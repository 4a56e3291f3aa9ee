# mmt_render: pictures of meshes (3-D view, slices, legend) drawn with cairo. No gRPC.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET GLOBAL cairo)
add_library(mmt_render
  label_colors.cc
  picture.cc
  preview.cc
  render_mesh.cc
  slice_renderer.cc
  surface_renderer.cc
)
target_link_libraries(mmt_render PUBLIC mmt_core mmt_report PRIVATE PkgConfig::CAIRO)
