# Benchmarks (not tests): bench/run_benchmarks.sh compares with VTK and CGAL in the same run.
add_executable(mesh_bench mesh_bench.cc)
target_link_libraries(mesh_bench PRIVATE mmt_core mmt_io)
