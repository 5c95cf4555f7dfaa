if(NOT TDBN_BUILD_BENCH)
  return()
endif()
tdbn_add_area_subdirectories()
