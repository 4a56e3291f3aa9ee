# Benchmarks (not tests): bench/run_benchmarks.sh compares with VTK and CGAL in the same run.
add_executable(mesh_bench mesh_bench.cc)
target_link_libraries(mesh_bench PRIVATE mmt_core mmt_io)
# Load on an mmt-server: jobs from many clients at once, responses read and dropped.
add_executable(service_load service_load.cc)
target_link_libraries(service_load PRIVATE mmt_wire mmt_io)
