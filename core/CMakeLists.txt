# mmt_core: the meshing algorithms. No gRPC, no image library, no logging.
add_library(mmt_core
  fe/fe_stage.cc
  fe/sliver_flips.cc
  fe/shaping_grid.cc
  fe/surface_shaping.cc
  fe/tetrahedral_mesher.cc
  fe/wedge_opening.cc
  grid/label_volume.cc
  grid/mode_downsample.cc
  grid/phantom.cc
  grid/volume_crop.cc
  huge_page_heap.cc
  interface_mesh.cc
  measure/mesh_statistics.cc
  measure/triangle_shape.cc
  measure/volume_statistics.cc
  mesh_job.cc
  mesh_pipeline.cc
  packed_ints.cc
  prefault.cc
  refine/mesh_distance.cc
  refine/cost_order.cc
  refine/surface_simplification.cc
  refine/surface_smoothing.cc
  refine/surface_topology.cc
  refine/windowed_sinc.cc
  refine/triangle_grid.cc
  refine/box_pair_grid.cc
  refine/triangle_intersection.cc
  sweep/cube_decomposition.cc
  sweep/cube_table.cc
  sweep/mesh_extraction.cc
  sweep/mesh_sink.cc
  sweep/piece_stitching.cc
  sweep/plane_ranks.cc
  sweep/slab_extractor.cc
  sweep/slab_stitcher.cc
  sweep/slab_sweep.cc
  thread_pool.cc
)
find_package(OpenMesh REQUIRED)
# TetGen 1.5 (AGPL-3.0; Debian libtet1.5-dev): the FE mesher's constrained tetrahedralization.
find_path(TETGEN_INCLUDE_DIR tetgen.h REQUIRED)
find_library(TETGEN_LIBRARY tet REQUIRED)
target_include_directories(mmt_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mmt_core
  PUBLIC absl::status absl::statusor absl::strings absl::str_format absl::time
         absl::flat_hash_map absl::flat_hash_set Threads::Threads
  PRIVATE OpenMeshCore ${TETGEN_LIBRARY}
)
target_include_directories(mmt_core PRIVATE ${TETGEN_INCLUDE_DIR})
add_subdirectory(io)
add_subdirectory(render)
