# Server tests need the generator and training (core/model) and datasets (core/data).
if(NOT TARGET tdbn_server OR NOT TARGET tdbn_data)
  return()
endif()
add_library(tdbn_server_test_model STATIC test_model.cc)
tdbn_strict(tdbn_server_test_model)
target_link_libraries(tdbn_server_test_model PUBLIC tdbn_model tdbn_data tdbn_mocap)
tdbn_test(server_session_test unit SOURCES session_test.cc
          LIBS tdbn_server tdbn_server_test_model TIMEOUT 60)
tdbn_test(server_integration_test integration SOURCES server_test.cc
          LIBS tdbn_server tdbn_server_test_model TIMEOUT 120)
