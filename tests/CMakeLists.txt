if(NOT TDBN_BUILD_TESTS)
  return()
endif()
tdbn_add_area_subdirectories()
