# Benchmarks (not tests): run bench/run_benchmarks.sh, which compares with VTK in the same run.
add_executable(surface_bench surface_bench.cc)
target_link_libraries(surface_bench PRIVATE mmt_core mmt_io)
