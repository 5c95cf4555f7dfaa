tdbn_test(io_model_file_test unit SOURCES model_file_test.cc test_model.cc LIBS tdbn_io
          TIMEOUT 60)
tdbn_test(io_recipe_test unit SOURCES recipe_test.cc LIBS tdbn_io TIMEOUT 60)
