# Generation needs the data layer (features -> channels).
if(TARGET tdbn_data)
  add_executable(bench_model model_bench.cc)
  tdbn_strict(bench_model)
  target_link_libraries(bench_model PRIVATE tdbn_model benchmark::benchmark)
endif()
