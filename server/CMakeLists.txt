# The gRPC edge. tdbn_server: session logic (plain classes) plus the callback service; the binary
# adds flags, model-file loading and signal handling.
add_library(tdbn_server STATIC convert.cc frame_wire.cc session.cc session_registry.cc model_repository.cc
            pacing_loop.cc stream_request.cc motion_service.cc server.cc)
tdbn_strict(tdbn_server)
target_include_directories(tdbn_server PUBLIC ${PROJECT_SOURCE_DIR})
# OpenSSL (gRPC's own TLS library) checks a TLS certificate and key at start (server.cc).
find_package(OpenSSL REQUIRED)
target_link_libraries(tdbn_server PUBLIC tdbn_grpc_proto tdbn_model gRPC::grpc++
                      gRPC::grpc++_reflection absl::status absl::statusor absl::strings
                      tdbn_util absl::random_random absl::time Threads::Threads
                      PRIVATE OpenSSL::Crypto)

# The binary links the generator (core/model) and the model file reader (core/io).
add_executable(tdbn-server server_main.cc)
tdbn_strict(tdbn-server)
target_link_libraries(tdbn-server PRIVATE tdbn_server tdbn_io tdbn_util absl::flags
                      absl::flags_parse tdbn_cli tdbn_cli_grpc absl::flags_usage)
