add_library(tdbn_analysis STATIC pca.cc periodicity.cc trajectory.cc npss.cc motion_stats.cc
            classifier.cc)
tdbn_strict(tdbn_analysis)
target_include_directories(tdbn_analysis PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_analysis PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings)
