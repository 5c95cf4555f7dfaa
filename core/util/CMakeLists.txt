add_library(tdbn_util STATIC file.cc fork_join.cc host_port.cc sha256.cc utf8.cc)
tdbn_strict(tdbn_util)
target_include_directories(tdbn_util PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_util PUBLIC absl::function_ref absl::status absl::statusor absl::strings absl::time
                      Threads::Threads)
