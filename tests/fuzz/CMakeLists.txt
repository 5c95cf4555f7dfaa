# libFuzzer harnesses (TDBN_FUZZ=ON, clang; see the `fuzz` preset and scripts/fuzz.sh). Every
# library is built with -fsanitize=fuzzer-no-link,address,undefined; only these link the fuzzer.
if(NOT TDBN_FUZZ)
  return()
endif()

# server_request_fuzz needs the session logic and the tdbn.v1 messages only, not the gRPC service
# (tdbn_server's MotionService, Server, pacing loop and the generated stubs are most of the fuzz
# build's time), so they are compiled here: messages without stubs, session.cc and convert.cc.
# If server/session.cc or server/convert.cc gain a dependency on another server/ file, add it here.
set(_fuzz_gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(_fuzz_proto ${PROJECT_SOURCE_DIR}/proto/tdbn/v1/motion_service.proto)
# protoc directly: protobuf_generate names its outputs relative to this folder, not to proto/.
add_custom_command(
  OUTPUT ${_fuzz_gen}/tdbn/v1/motion_service.pb.cc ${_fuzz_gen}/tdbn/v1/motion_service.pb.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_fuzz_gen}
  COMMAND protobuf::protoc --cpp_out ${_fuzz_gen} -I ${PROJECT_SOURCE_DIR}/proto ${_fuzz_proto}
  DEPENDS ${_fuzz_proto} protobuf::protoc
  COMMENT "tdbn.v1 messages for the fuzzers (no gRPC stubs)")
add_library(tdbn_fuzz_session STATIC ${_fuzz_gen}/tdbn/v1/motion_service.pb.cc
            ${PROJECT_SOURCE_DIR}/server/convert.cc ${PROJECT_SOURCE_DIR}/server/session.cc
            ${PROJECT_SOURCE_DIR}/server/frame_wire.cc
            ${PROJECT_SOURCE_DIR}/server/stream_request.cc)
target_include_directories(tdbn_fuzz_session PUBLIC ${_fuzz_gen} ${PROJECT_SOURCE_DIR})
target_link_libraries(tdbn_fuzz_session PUBLIC protobuf::libprotobuf tdbn_model tdbn_util
                      absl::status absl::statusor absl::strings absl::time Threads::Threads)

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
tdbn_fuzzer(amc_fuzz SOURCES amc_fuzz.cc LIBS tdbn_mocap tdbn_data)
tdbn_fuzzer(bvh_fuzz SOURCES bvh_fuzz.cc LIBS tdbn_mocap)
tdbn_fuzzer(model_file_fuzz SOURCES model_file_fuzz.cc LIBS tdbn_io tdbn_util)
tdbn_fuzzer(recipe_fuzz SOURCES recipe_fuzz.cc LIBS tdbn_io)
tdbn_fuzzer(server_request_fuzz SOURCES server_request_fuzz.cc LIBS tdbn_fuzz_session tdbn_io)
tdbn_fuzzer(client_text_fuzz SOURCES client_text_fuzz.cc LIBS tdbn_client_text)

get_property(_fuzzers GLOBAL PROPERTY TDBN_FUZZERS)
add_custom_target(tdbn_fuzzers DEPENDS ${_fuzzers})

# Regenerates corpus/model_file and corpus/server_request (binary seeds; committed). Not part of
# tdbn_fuzzers: build it on demand with --target tdbn_fuzz_make_seeds.
if(TDBN_BUILD_TESTS)
  add_executable(tdbn_fuzz_make_seeds EXCLUDE_FROM_ALL make_seeds.cc
                 ${PROJECT_SOURCE_DIR}/tests/io/test_model.cc)
  tdbn_strict(tdbn_fuzz_make_seeds)
  target_link_libraries(tdbn_fuzz_make_seeds PRIVATE tdbn_io tdbn_util tdbn_fuzz_session
                        GTest::gtest)
endif()
