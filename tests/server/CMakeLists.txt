# Server tests need the generator and training (core/model) and datasets (core/data).
if(NOT TARGET tdbn_server OR NOT TARGET tdbn_data)
  return()
endif()
tdbn_test(server_session_test unit SOURCES session_test.cc pacing_loop_test.cc frame_wire_test.cc
          stream_request_test.cc model_repository_test.cc
          LIBS tdbn_server tdbn_io tdbn_test_support TIMEOUT 60)
tdbn_test(server_integration_test integration SOURCES server_test.cc reflection_test.cc
          server_main_test.cc LIBS tdbn_server tdbn_test_support tdbn_grpc_test_main TIMEOUT 120)
# server_main_test runs the tdbn-server binary (its flags).
if(TARGET tdbn-server)
  add_dependencies(server_integration_test tdbn-server)
endif()
