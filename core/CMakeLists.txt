# core/ is a pure library (Eigen, abseil, protobuf for the model file): no gRPC, no sockets, no
# global state. One static library per module; each folder owns its CMakeLists.txt.
foreach(dir util mocap data model io analysis)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
