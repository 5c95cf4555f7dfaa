tdbn_test(model_rbm_test unit SOURCES rbm_test.cc LIBS tdbn_model TIMEOUT 60)
tdbn_test(model_crbm_test unit SOURCES crbm_test.cc LIBS tdbn_model TIMEOUT 60)
# Generation needs the data layer (features -> channels).
if(TARGET tdbn_data)
  tdbn_test(model_tdbn_test unit SOURCES tdbn_test.cc LIBS tdbn_model TIMEOUT 60)
  tdbn_test(model_generator_test unit SOURCES generator_test.cc LIBS tdbn_model TIMEOUT 60)
endif()
