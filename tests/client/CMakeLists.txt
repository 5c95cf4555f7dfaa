tdbn_test(client_text_test unit SOURCES control_spec_test.cc command_test.cc stats_test.cc
          LIBS tdbn_client_text TIMEOUT 30)
