tdbn_test(mocap_parsers_test unit SOURCES asf_test.cc amc_test.cc LIBS tdbn_mocap TIMEOUT 60)
tdbn_test(mocap_kinematics_test unit SOURCES fk_test.cc bvh_test.cc LIBS tdbn_mocap TIMEOUT 60)
