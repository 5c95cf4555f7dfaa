# The .tdbn model file (versioned, checksummed, atomic) and training recipes (protobuf text).
add_library(tdbn_io STATIC model_check.cc model_proto.cc model_file.cc recipe.cc)
tdbn_strict(tdbn_io)
target_include_directories(tdbn_io PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_io PUBLIC tdbn_proto tdbn_model tdbn_util Eigen3::Eigen absl::status
                      absl::statusor absl::strings)
