add_executable(tdbn-render render_main.cc)
tdbn_strict(tdbn-render)
target_link_libraries(tdbn-render PRIVATE tdbn_experiments_report tdbn_mocap absl::flags
                      absl::flags_parse tdbn_cli absl::flags_usage absl::strings)
