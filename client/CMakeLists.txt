# Client side: text parsers and statistics (no gRPC), the MotionClient library, the CLIs.
add_library(tdbn_client_text STATIC control_spec.cc command.cc stats.cc)
tdbn_strict(tdbn_client_text)
target_include_directories(tdbn_client_text PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_client_text PUBLIC absl::status absl::statusor absl::strings
                      absl::str_format)

if(TARGET tdbn_grpc_proto)
  add_library(tdbn_client STATIC motion_client.cc multi_stream.cc steering.cc task_timer.cc transient.cc
                              frame_export.cc frame_copy.cc)
  tdbn_strict(tdbn_client)
  target_include_directories(tdbn_client PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(tdbn_client PUBLIC tdbn_client_text tdbn_grpc_proto tdbn_util gRPC::grpc++
                        tdbn_mocap absl::random_random absl::time)
endif()

if(TARGET tdbn_client)
  # The flags both tools connect with (ABSL_FLAG definitions: only the tools link this).
  add_library(tdbn_client_flags STATIC connection_flags.cc)
  tdbn_strict(tdbn_client_flags)
  target_link_libraries(tdbn_client_flags PUBLIC tdbn_client absl::flags)
  add_executable(tdbn-client tdbn_client_main.cc)
  tdbn_strict(tdbn-client)
  target_link_libraries(tdbn-client PRIVATE tdbn_client_flags tdbn_client tdbn_mocap tdbn_util absl::flags
                        absl::flags_parse tdbn_cli tdbn_cli_grpc absl::flags_usage)
  add_executable(tdbn-load tdbn_load_main.cc)
  tdbn_strict(tdbn-load)
  target_link_libraries(tdbn-load PRIVATE tdbn_client_flags tdbn_client absl::flags absl::flags_parse
                        tdbn_cli tdbn_cli_grpc absl::flags_usage Threads::Threads)
endif()
