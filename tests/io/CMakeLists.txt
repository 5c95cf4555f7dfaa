tdbn_test(io_model_file_test unit SOURCES model_file_test.cc test_model.cc LIBS tdbn_io
          TIMEOUT 60)
tdbn_test(io_recipe_test unit SOURCES recipe_test.cc LIBS tdbn_io TIMEOUT 60)
if(TARGET tdbn-train)
  tdbn_test(io_train_cli_test integration SOURCES train_cli_test.cc LIBS tdbn_io tdbn_model
            tdbn_util TIMEOUT 120)
  add_dependencies(io_train_cli_test tdbn-train)
endif()
if(TARGET tdbn_train_pipeline)
  tdbn_test(io_progress_test unit SOURCES progress_test.cc LIBS tdbn_train_pipeline TIMEOUT 60)
endif()
