# tdbn-convert: ASF/AMC → BVH / CSV / AMC.
add_executable(tdbn-convert main.cc)
tdbn_strict(tdbn-convert)
target_link_libraries(tdbn-convert PRIVATE tdbn_data tdbn_mocap tdbn_util absl::flags
                      absl::flags_parse tdbn_cli absl::flags_usage)
