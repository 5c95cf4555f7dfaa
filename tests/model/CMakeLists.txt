tdbn_test(model_rbm_test unit SOURCES rbm_test.cc LIBS tdbn_model TIMEOUT 60)
tdbn_test(model_crbm_test unit SOURCES crbm_test.cc LIBS tdbn_model TIMEOUT 60)
