tdbn_test(experiments_report_test unit SOURCES report_test.cc plot_test.cc
          LIBS tdbn_experiments_report)

if(TARGET tdbn-train AND TARGET tdbn-experiments)
  tdbn_test(experiments_behaviour_test behaviour
            SOURCES behaviour_test.cc default_motion_test.cc default_model.cc
            LIBS tdbn_util tdbn_io tdbn_model tdbn_data tdbn_mocap tdbn_analysis absl::status
                 absl::statusor absl::strings
            TIMEOUT 300)
  target_compile_definitions(experiments_behaviour_test PRIVATE
                             TDBN_TRAIN_BIN="$<TARGET_FILE:tdbn-train>"
                             TDBN_EXPERIMENTS_BIN="$<TARGET_FILE:tdbn-experiments>")
  add_dependencies(experiments_behaviour_test tdbn-train tdbn-experiments)
endif()
