# The programs' command lines: --help lists each program's own flags. The test runs the programs
# the build made (all of them in a full build); it does not make the sanitizer presets, which
# build only what their tests need, compile the rest.
if(NOT TARGET tdbn_cli OR NOT TARGET tdbn_test_support)
  return()
endif()
tdbn_test(cli_usage_test unit SOURCES usage_test.cc LIBS tdbn_cli tdbn_test_support TIMEOUT 60)
tdbn_test(cli_mutex_settings_test unit SOURCES mutex_settings_test.cc LIBS tdbn_cli TIMEOUT 60)
if(TARGET tdbn_cli_grpc)
  tdbn_test(cli_grpc_exit_test unit SOURCES grpc_exit_test.cc LIBS tdbn_cli_grpc gRPC::grpc++
            TIMEOUT 60)
endif()
