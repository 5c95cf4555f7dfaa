tdbn_test(data_test unit SOURCES layout_test.cc resample_test.cc features_test.cc dataset_test.cc
          LIBS tdbn_data TIMEOUT 60)
