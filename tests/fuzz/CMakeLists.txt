# libFuzzer harnesses (TDBN_FUZZ=ON, clang; see the `fuzz` preset and scripts/fuzz.sh). Every
# library is built with -fsanitize=fuzzer-no-link,address,undefined; only these link the fuzzer.
if(NOT TDBN_FUZZ)
  return()
endif()

function(tdbn_fuzzer name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  tdbn_strict(${name})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_compile_definitions(${name} PRIVATE TDBN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_property(GLOBAL APPEND PROPERTY TDBN_FUZZERS ${name})
endfunction()

tdbn_fuzzer(asf_fuzz SOURCES asf_fuzz.cc LIBS tdbn_mocap)
tdbn_fuzzer(amc_fuzz SOURCES amc_fuzz.cc LIBS tdbn_mocap)
tdbn_fuzzer(bvh_fuzz SOURCES bvh_fuzz.cc LIBS tdbn_mocap)
tdbn_fuzzer(model_file_fuzz SOURCES model_file_fuzz.cc LIBS tdbn_io tdbn_util)
tdbn_fuzzer(recipe_fuzz SOURCES recipe_fuzz.cc LIBS tdbn_io)
tdbn_fuzzer(server_request_fuzz SOURCES server_request_fuzz.cc LIBS tdbn_server tdbn_io)

# Regenerates corpus/model_file and corpus/server_request (binary seeds; committed).
add_executable(tdbn_fuzz_make_seeds make_seeds.cc ${PROJECT_SOURCE_DIR}/tests/io/test_model.cc)
tdbn_strict(tdbn_fuzz_make_seeds)
target_link_libraries(tdbn_fuzz_make_seeds PRIVATE tdbn_io tdbn_util tdbn_grpc_proto GTest::gtest)

get_property(_fuzzers GLOBAL PROPERTY TDBN_FUZZERS)
add_custom_target(tdbn_fuzzers DEPENDS ${_fuzzers})
