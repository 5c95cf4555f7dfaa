tdbn_test(io_model_file_test unit SOURCES model_file_test.cc test_model.cc LIBS tdbn_io
          TIMEOUT 60)
