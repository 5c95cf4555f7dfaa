add_library(tdbn_data STATIC layout.cc resample.cc features.cc dataset.cc clip_library.cc)
tdbn_strict(tdbn_data)
target_include_directories(tdbn_data PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_data PUBLIC tdbn_mocap Eigen3::Eigen absl::status absl::statusor
                      absl::strings)
