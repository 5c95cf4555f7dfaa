tdbn_test(analysis_test unit SOURCES pca_test.cc periodicity_test.cc trajectory_test.cc
          npss_test.cc motion_stats_test.cc classifier_test.cc LIBS tdbn_analysis)
