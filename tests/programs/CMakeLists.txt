# The programs' command lines: --help lists each program's own flags.
if(NOT TARGET tdbn_cli OR NOT TARGET tdbn_test_support)
  return()
endif()
tdbn_test(cli_usage_test unit SOURCES usage_test.cc LIBS tdbn_cli tdbn_test_support TIMEOUT 60)
foreach(program tdbn-server tdbn-client tdbn-load tdbn-train tdbn-experiments tdbn-convert
        tdbn-render)
  if(TARGET ${program})
    add_dependencies(cli_usage_test ${program})
  endif()
endforeach()
