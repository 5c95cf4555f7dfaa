# What every tdbn program's main shares: usage text and --help, abseil's mutex settings.
add_library(tdbn_cli STATIC usage.cc mutex_settings.cc)
tdbn_strict(tdbn_cli)
target_include_directories(tdbn_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_cli PUBLIC absl::flags_parse absl::flags_reflection absl::flags_usage
                      absl::flags_config absl::strings absl::synchronization)
# Flags name their files by __FILE__, which CMake makes absolute under this directory.
target_compile_definitions(tdbn_cli PRIVATE TDBN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# For the programs that use gRPC: main returns only once gRPC has shut down (grpc_exit.h).
if(TARGET gRPC::grpc)
  add_library(tdbn_cli_grpc STATIC grpc_exit.cc)
  tdbn_strict(tdbn_cli_grpc)
  target_include_directories(tdbn_cli_grpc PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(tdbn_cli_grpc PUBLIC gRPC::grpc absl::function_ref absl::time Threads::Threads)
endif()
