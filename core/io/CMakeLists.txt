# mmt_report: the JSON report, atomic file output and flag files (no image library, for the
# server too).
# mmt_io: image files (through ITK) and mesh files. No gRPC.
find_package(nlohmann_json REQUIRED)
find_package(ITK REQUIRED COMPONENTS ITKIOImageBase ITKIONIFTI ITKIONRRD ITKIOMeta)

add_library(mmt_report
  atomic_file.cc
  flag_file.cc
  output_file.cc
  report_json.cc
)
target_link_libraries(mmt_report PUBLIC mmt_core PRIVATE nlohmann_json::nlohmann_json)

# mmt_data_check: whether an image file holds all the data its header promises (no ITK, so
# the fuzz build, with clang, can link it).
find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)
add_library(mmt_data_check data_completeness.cc)
target_link_libraries(mmt_data_check PUBLIC mmt_core PRIVATE ZLIB::ZLIB BZip2::BZip2)

add_library(mmt_io
  gmsh_writer.cc
  image_io.cc
  spacing_guard.cc
  surface_writers.cc
  volume_writers.cc
  vtk_reader.cc
  vtk_writer.cc
)
target_link_libraries(mmt_io PUBLIC mmt_core mmt_report mmt_data_check
                      PRIVATE ${ITK_LIBRARIES} nlohmann_json::nlohmann_json ZLIB::ZLIB BZip2::BZip2)
target_include_directories(mmt_io SYSTEM PRIVATE ${ITK_INCLUDE_DIRS})
