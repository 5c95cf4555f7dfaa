tdbn_test(client_text_test unit SOURCES control_spec_test.cc command_test.cc stats_test.cc
          LIBS tdbn_client_text TIMEOUT 30)
if(TARGET tdbn_client)
  tdbn_test(client_export_test unit SOURCES frame_export_test.cc frame_copy_test.cc LIBS tdbn_client tdbn_mocap
            TIMEOUT 30)
  tdbn_test(client_timer_test unit SOURCES task_timer_test.cc LIBS tdbn_client absl::time
            TIMEOUT 60)
endif()
# Against a real server (in-process, and the tdbn-server binary for health) with the small model
# trained from CMU subject 35 by tests/common.
if(TARGET tdbn_client AND TARGET tdbn_server AND TARGET tdbn_data AND TARGET tdbn_io)
  tdbn_test(client_integration_test integration
            SOURCES client_integration_test.cc
            LIBS tdbn_client tdbn_server tdbn_io tdbn_test_support tdbn_grpc_test_main TIMEOUT 120)
  add_dependencies(client_integration_test tdbn-server tdbn-client tdbn-load)
endif()
