# tdbn-train: recipe -> trained .tdbn model. The pipeline is a library so tests can drive it.
if(NOT TARGET tdbn_io OR NOT TARGET tdbn_model OR NOT TARGET tdbn_data OR NOT TARGET tdbn_mocap)
  return()
endif()
add_library(tdbn_train_pipeline STATIC train_pipeline.cc progress.cc)
tdbn_strict(tdbn_train_pipeline)
target_include_directories(tdbn_train_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(tdbn_train_pipeline PRIVATE TDBN_VERSION="${PROJECT_VERSION}")
target_link_libraries(tdbn_train_pipeline PUBLIC tdbn_io tdbn_model tdbn_data tdbn_mocap tdbn_util
                      absl::str_format)

add_executable(tdbn-train main.cc)
tdbn_strict(tdbn-train)
target_link_libraries(tdbn-train PRIVATE tdbn_train_pipeline absl::flags absl::flags_parse
                      tdbn_cli absl::flags_usage)
