# Reporting and plotting plumbing (no model dependency), then the experiments and the CLI.
add_library(tdbn_experiments_report STATIC report.cc plot.cc)
tdbn_strict(tdbn_experiments_report)
target_include_directories(tdbn_experiments_report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_experiments_report PUBLIC tdbn_util Eigen3::Eigen absl::status
                      absl::strings absl::str_format)

add_library(tdbn_experiments_lib STATIC experiments.cc)
tdbn_strict(tdbn_experiments_lib)
target_link_libraries(tdbn_experiments_lib PUBLIC tdbn_experiments_report tdbn_analysis tdbn_model tdbn_data
                      tdbn_mocap absl::statusor)

add_executable(tdbn-experiments main.cc)
tdbn_strict(tdbn-experiments)
target_link_libraries(tdbn-experiments PRIVATE tdbn_experiments_lib tdbn_io absl::flags
                      absl::flags_parse tdbn_cli absl::flags_usage)
