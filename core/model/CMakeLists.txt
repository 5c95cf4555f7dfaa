add_library(tdbn_model STATIC model.cc rbm.cc crbm.cc decoder.cc tdbn.cc kernel.cc generator.cc)
tdbn_strict(tdbn_model)
# kernel.cc is built for several vector widths (target_clones); without contraction every clone
# rounds alike, so frames do not depend on the CPU that made them.
set_source_files_properties(kernel.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_include_directories(tdbn_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_model PUBLIC absl::status absl::statusor absl::strings absl::span
                      Eigen3::Eigen)
# Generation converts features to skeleton channels with the data layer; until tdbn_data exists,
# only the training half of this library is usable (the generator's objects are not linked in).
if(TARGET tdbn_data)
  target_link_libraries(tdbn_model PUBLIC tdbn_data)
endif()
