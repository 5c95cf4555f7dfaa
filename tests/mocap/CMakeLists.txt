tdbn_test(mocap_parsers_test unit SOURCES asf_test.cc amc_test.cc text_reader_test.cc LIBS tdbn_mocap TIMEOUT 60)
tdbn_test(mocap_kinematics_test unit SOURCES fk_test.cc bvh_test.cc LIBS tdbn_mocap TIMEOUT 60)
if(TARGET tdbn-convert)
  tdbn_test(convert_cli_test unit SOURCES convert_cli_test.cc LIBS tdbn_mocap tdbn_util TIMEOUT 60)
  add_dependencies(convert_cli_test tdbn-convert)
  target_compile_definitions(convert_cli_test PRIVATE
                             TDBN_CONVERT_BINARY="$<TARGET_FILE:tdbn-convert>")
endif()
