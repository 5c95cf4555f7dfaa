# Client side: text parsers and statistics (no gRPC), the MotionClient library, the CLIs.
add_library(tdbn_client_text STATIC control_spec.cc command.cc stats.cc)
tdbn_strict(tdbn_client_text)
target_include_directories(tdbn_client_text PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_client_text PUBLIC absl::status absl::statusor absl::strings
                      absl::str_format)
