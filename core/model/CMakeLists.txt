add_library(tdbn_model STATIC model.cc rbm.cc crbm.cc)
tdbn_strict(tdbn_model)
target_include_directories(tdbn_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_model PUBLIC absl::status absl::statusor absl::strings absl::span
                      Eigen3::Eigen)
