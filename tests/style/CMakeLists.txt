# Our sources as .clang-format lays them out: a file that drifted fails the test and is named, so
# `clang-format -i` on it is the fix. Skipped (not registered) where clang-format is not installed.
find_program(TDBN_CLANG_FORMAT NAMES clang-format clang-format-14)
if(NOT TDBN_CLANG_FORMAT)
  message(STATUS "clang-format not found: format_check is not registered")
  return()
endif()
add_test(NAME format_check
         COMMAND ${CMAKE_COMMAND} -DCLANG_FORMAT=${TDBN_CLANG_FORMAT} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_format.cmake)
set_tests_properties(format_check PROPERTIES LABELS style TIMEOUT 120)
