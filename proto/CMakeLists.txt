# Wire and file contracts. tdbn_proto: messages only (the .tdbn model file, training recipes), used
# by core/. tdbn_grpc_proto: the gRPC service and the standard health service, used by the edge.
set(_proto_root ${CMAKE_CURRENT_SOURCE_DIR})
set(_gen ${CMAKE_CURRENT_BINARY_DIR})

function(tdbn_proto_library name)
  cmake_parse_arguments(P "GRPC" "" "PROTOS;DEPS" ${ARGN})
  set(_files)
  foreach(p ${P_PROTOS})
    if(EXISTS ${_proto_root}/${p})
      list(APPEND _files ${_proto_root}/${p})
    endif()
  endforeach()
  if(NOT _files)
    return()
  endif()
  add_library(${name} STATIC ${_files})
  target_include_directories(${name} PUBLIC ${_gen})
  target_link_libraries(${name} PUBLIC protobuf::libprotobuf ${P_DEPS})
  protobuf_generate(TARGET ${name} LANGUAGE cpp IMPORT_DIRS ${_proto_root} PROTOC_OUT_DIR ${_gen})
  if(P_GRPC)
    target_link_libraries(${name} PUBLIC gRPC::grpc++)
    protobuf_generate(TARGET ${name} LANGUAGE grpc IMPORT_DIRS ${_proto_root} PROTOC_OUT_DIR ${_gen}
                      GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                      PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>")
  endif()
endfunction()

tdbn_proto_library(tdbn_proto PROTOS tdbn/file/v1/model.proto tdbn/file/v1/recipe.proto)
tdbn_proto_library(tdbn_grpc_proto GRPC PROTOS tdbn/v1/motion_service.proto grpc/health/v1/health.proto)
