add_library(tdbn_mocap STATIC skeleton.cc rotation.cc text_reader.cc asf.cc amc.cc fk.cc bvh.cc)
tdbn_strict(tdbn_mocap)
target_include_directories(tdbn_mocap PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_mocap PUBLIC tdbn_util Eigen3::Eigen absl::status absl::statusor
                      absl::strings absl::str_format absl::flat_hash_map)
