tdbn_test(mocap_parsers_test unit SOURCES asf_test.cc amc_test.cc LIBS tdbn_mocap TIMEOUT 60)
