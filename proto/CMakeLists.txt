# mmt_proto: the service's messages and stubs (generated), and mmt_wire: what server and
# client share on top of them (slab compression, the one absl <-> gRPC status mapping, meshes
# to and from messages). The core knows none of this.
find_package(Protobuf REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GRPCPP REQUIRED IMPORTED_TARGET grpc++)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(MMT_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${MMT_PROTO_OUT})
add_library(mmt_proto mmt/v1/mesh_service.proto grpc/health/v1/health.proto)
protobuf_generate(TARGET mmt_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR} PROTOC_OUT_DIR ${MMT_PROTO_OUT})
protobuf_generate(TARGET mmt_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=${GRPC_CPP_PLUGIN}"
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR} PROTOC_OUT_DIR ${MMT_PROTO_OUT})
target_include_directories(mmt_proto SYSTEM PUBLIC ${MMT_PROTO_OUT})
target_link_libraries(mmt_proto PUBLIC protobuf::libprotobuf PkgConfig::GRPCPP)
target_compile_options(mmt_proto PRIVATE -w)
# protoc's files each define the same file-local tables: never one unity source.
set_target_properties(mmt_proto PROPERTIES UNITY_BUILD OFF)

pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
find_package(ZLIB REQUIRED)
add_library(mmt_wire
  mesh_messages.cc
  request_messages.cc
  mesh_codec.cc
  slab_codec.cc
  slab_stream.cc
  status_conversion.cc
)
target_include_directories(mmt_wire PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mmt_wire PUBLIC mmt_proto mmt_core PRIVATE PkgConfig::ZSTD ZLIB::ZLIB)
