# End-to-end server throughput: runs the real tdbn-server and tdbn-load binaries as children.
if(NOT TARGET tdbn-server OR NOT TARGET tdbn-load)
  return()
endif()
add_executable(bench_server bench_server.cc)
tdbn_strict(bench_server)
target_compile_definitions(bench_server PRIVATE TDBN_SERVER_BIN="$<TARGET_FILE:tdbn-server>"
                           TDBN_LOAD_BIN="$<TARGET_FILE:tdbn-load>"
                           TDBN_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
target_link_libraries(bench_server PRIVATE benchmark::benchmark)
add_dependencies(bench_server tdbn-server tdbn-load)
