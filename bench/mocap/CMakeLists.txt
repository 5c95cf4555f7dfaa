add_executable(bench_mocap bench_mocap.cc)
tdbn_strict(bench_mocap)
target_link_libraries(bench_mocap PRIVATE tdbn_data tdbn_mocap benchmark::benchmark)
