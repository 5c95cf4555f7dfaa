# tdbn_test_support: what the integration tests share — a small walk/run model trained from the
# shipped CMU data, a TCP proxy that can reset connections, and child processes that are always
# reaped.
if(NOT TARGET tdbn_model OR NOT TARGET tdbn_data OR NOT TARGET tdbn_mocap OR NOT TARGET tdbn_io)
  return()
endif()
add_library(tdbn_test_support STATIC test_model.cc tcp_proxy.cc subprocess.cc)
tdbn_strict(tdbn_test_support)
target_include_directories(tdbn_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_test_support PUBLIC tdbn_model tdbn_data tdbn_mocap tdbn_io absl::strings
                      Threads::Threads)

# The main of the test binaries that use gRPC in-process (an object library: its main() is linked
# in before the linker would look for gtest_main's).
if(TARGET tdbn_cli_grpc)
  add_library(tdbn_grpc_test_main OBJECT grpc_test_main.cc)
  tdbn_strict(tdbn_grpc_test_main)
  target_link_libraries(tdbn_grpc_test_main PUBLIC tdbn_cli_grpc GTest::gtest)
endif()
