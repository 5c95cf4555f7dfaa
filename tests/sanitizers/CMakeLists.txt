# The tsan canary (see tsan_canary.cc): built only in ThreadSanitizer builds, never a CTest test.
if(NOT TDBN_SANITIZE STREQUAL "thread" OR NOT TARGET tdbn_server OR NOT TARGET tdbn_client)
  return()
endif()
add_executable(tsan_canary tsan_canary.cc)
tdbn_strict(tsan_canary)
target_link_libraries(tsan_canary PRIVATE tdbn_server tdbn_client tdbn_test_support)
