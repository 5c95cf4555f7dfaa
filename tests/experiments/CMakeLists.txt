tdbn_test(experiments_report_test unit SOURCES report_test.cc plot_test.cc
          LIBS tdbn_experiments_report)
