tdbn_test(client_text_test unit SOURCES control_spec_test.cc command_test.cc stats_test.cc
          LIBS tdbn_client_text TIMEOUT 30)
if(TARGET tdbn_client)
  tdbn_test(client_export_test unit SOURCES frame_export_test.cc LIBS tdbn_client tdbn_mocap
            TIMEOUT 30)
endif()
