# Fault tests (issue #8): what happens to the server and its clients when processes die, peers
# misbehave, inputs are malformed or the disk is full. Against the real binaries and the real
# server on loopback, with the small walk/run model of tests/common.
if(NOT TARGET tdbn_server OR NOT TARGET tdbn_io OR NOT TARGET tdbn_test_support)
  return()
endif()
add_library(tdbn_fault_util STATIC fault_util.cc)
tdbn_strict(tdbn_fault_util)
target_link_libraries(tdbn_fault_util PUBLIC tdbn_test_support tdbn_grpc_proto tdbn_io
                      gRPC::grpc++ GTest::gtest)
tdbn_test(faults_input_test integration SOURCES input_faults_test.cc
          LIBS tdbn_fault_util tdbn_server tdbn_io tdbn_grpc_test_main TIMEOUT 120)
if(TARGET tdbn_client AND TARGET tdbn-server AND TARGET tdbn-client AND TARGET tdbn-train)
  tdbn_test(faults_process_test integration SOURCES process_faults_test.cc
            LIBS tdbn_fault_util tdbn_client tdbn_io tdbn_grpc_test_main TIMEOUT 120)
  add_dependencies(faults_process_test tdbn-server tdbn-client tdbn-train)
endif()
