tdbn_test(util_test unit SOURCES sha256_test.cc file_test.cc fork_join_test.cc utf8_test.cc host_port_test.cc LIBS tdbn_util)
