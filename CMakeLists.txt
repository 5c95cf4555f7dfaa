cmake_minimum_required(VERSION 3.25)
project(tdbn VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TDBN_BUILD_TESTS "Build the tests" ON)
option(TDBN_BUILD_BENCH "Build the benchmarks" ON)
option(TDBN_SANITIZE "Sanitizers to build with: address;undefined or thread" "")
option(TDBN_FUZZ "Build the libFuzzer harnesses in tests/fuzz (clang only)" OFF)
set(TDBN_TEST_TIMEOUT_SCALE 1 CACHE STRING "Multiplies every test's TIMEOUT (sanitizer presets)")

# Debian 12 packages: Protobuf has no CMake config (FindProtobuf module), gRPC, absl, Eigen, GTest
# and benchmark do.
find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(Eigen3 3.4 CONFIG REQUIRED NO_MODULE)
if(TDBN_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  enable_testing()
endif()
if(TDBN_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
endif()

if(TDBN_SANITIZE)
  string(REPLACE ";" "," _tdbn_san "${TDBN_SANITIZE}")
  add_compile_options(-fsanitize=${_tdbn_san} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${_tdbn_san})
endif()

if(TDBN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TDBN_FUZZ needs clang++ (libFuzzer): use the fuzz preset")
  endif()
  # Coverage instrumentation everywhere; only the harnesses link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings as errors on our own code only: generated protobuf sources get no -Werror.
function(tdbn_strict target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror)
endfunction()

# tdbn_test(NAME LABEL SOURCES... [LIBS ...]): one GoogleTest binary registered with CTest under
# LABEL (unit, integration, behaviour, docker), run from the repository root so that data/ resolves.
function(tdbn_test name label)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  tdbn_strict(${name})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  math(EXPR T_TIMEOUT "${T_TIMEOUT} * ${TDBN_TEST_TIMEOUT_SCALE}")
  set_tests_properties(${name} PROPERTIES LABELS ${label} TIMEOUT ${T_TIMEOUT}
                       ENVIRONMENT "TDBN_SOURCE_DIR=${PROJECT_SOURCE_DIR};TDBN_BINARY_DIR=${PROJECT_BINARY_DIR}")
endfunction()

# Adds every immediate subfolder of the current source dir that has a CMakeLists.txt (tests/,
# bench/ and tools/ hold one folder per area, each owning its own list).
function(tdbn_add_area_subdirectories)
  file(GLOB _areas LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
  foreach(area ${_areas})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
      add_subdirectory(${area})
    endif()
  endforeach()
endfunction()

# Folders land one issue at a time; each owns its CMakeLists.txt.
foreach(dir proto core tools server client tests bench)
  if(EXISTS ${PROJECT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# `cmake --install` puts the command-line tools in <prefix>/bin (the Docker image and demo use it).
# Component `service` is what the container image needs (server, client for its health check,
# trainer for the built-in model); `tools` is the rest.
foreach(tool tdbn-server tdbn-client tdbn-train)
  if(TARGET ${tool})
    install(TARGETS ${tool} RUNTIME DESTINATION bin COMPONENT service)
  endif()
endforeach()
foreach(tool tdbn-load tdbn-convert tdbn-experiments tdbn-render)
  if(TARGET ${tool})
    install(TARGETS ${tool} RUNTIME DESTINATION bin COMPONENT tools)
  endif()
endforeach()
