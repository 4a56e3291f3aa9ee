# mmt_core: the meshing algorithms. No gRPC, no image library, no logging.
add_library(mmt_core
  cube_decomposition.cc
  cube_table.cc
  mesh_distance.cc
  mesh_extraction.cc
  mesh_job.cc
  interface_mesh.cc
  label_volume.cc
  mesh_pipeline.cc
  mesh_sink.cc
  mesh_statistics.cc
  mode_downsample.cc
  phantom.cc
  piece_stitching.cc
  plane_ranks.cc
  slab_extractor.cc
  slab_stitcher.cc
  slab_sweep.cc
  surface_simplification.cc
  surface_smoothing.cc
  surface_topology.cc
  thread_pool.cc
  triangle_grid.cc
  triangle_intersection.cc
  volume_crop.cc
  volume_statistics.cc
)
find_package(OpenMesh REQUIRED)
target_include_directories(mmt_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mmt_core
  PUBLIC absl::status absl::statusor absl::strings absl::str_format absl::time
         absl::flat_hash_map absl::flat_hash_set Threads::Threads
  PRIVATE OpenMeshCore
)
add_subdirectory(io)
