# cmake -DCLANG_FORMAT=... -DSOURCE_DIR=... -P check_format.cmake: fails naming every C++ source
# under our folders whose layout differs from what clang-format makes of it with the repo's
# .clang-format.
set(_sources)
foreach(dir core server client tools tests bench)
  file(GLOB_RECURSE _found RELATIVE ${SOURCE_DIR} ${SOURCE_DIR}/${dir}/*.cc ${SOURCE_DIR}/${dir}/*.h)
  list(APPEND _sources ${_found})
endforeach()
list(LENGTH _sources _count)
if(_count EQUAL 0)
  message(FATAL_ERROR "no sources found under ${SOURCE_DIR}")
endif()
# One run for all files: each violation is reported as "<file>:<line>:<col>: error: ...".
execute_process(COMMAND ${CLANG_FORMAT} --dry-run -Werror --style=file ${_sources}
                WORKING_DIRECTORY ${SOURCE_DIR} RESULT_VARIABLE _rc OUTPUT_QUIET
                ERROR_VARIABLE _report)
if(_rc EQUAL 0)
  message(STATUS "${_count} sources laid out as .clang-format says")
  return()
endif()
string(REGEX MATCHALL "[^\n:]+:[0-9]+:[0-9]+: error" _hits "${_report}")
set(_drifted)
foreach(hit ${_hits})
  string(REGEX REPLACE ":[0-9]+:[0-9]+: error$" "" _file "${hit}")
  list(APPEND _drifted ${_file})
endforeach()
list(REMOVE_DUPLICATES _drifted)
if(NOT _drifted)
  message(FATAL_ERROR "clang-format failed (exit ${_rc}):\n${_report}")
endif()
list(JOIN _drifted "\n  " _list)
message(FATAL_ERROR "not laid out as .clang-format says (run clang-format -i on them):\n  ${_list}")
