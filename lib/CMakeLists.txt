add_library(barcast
  barcast/atomic_file.cpp
  barcast/batch_plan.cpp
  barcast/batch_run.cpp
  barcast/camera.cpp
  barcast/contour_texture.cpp
  barcast/density_line.cpp
  barcast/expr_eval.cpp
  barcast/expr_lanes.cpp
  barcast/expr_lower.cpp
  barcast/expr_parse.cpp
  barcast/expr_slope.cpp
  barcast/expr_tape.cpp
  barcast/expr_vm.cpp
  barcast/expression_density.cpp
  barcast/expression_scene.cpp
  barcast/frame_buffer.cpp
  barcast/frame_tile.cpp
  barcast/grid_bounds.cpp
  barcast/grid_object.cpp
  barcast/grid_ray.cpp
  barcast/height_grid.cpp
  barcast/freeform.cpp
  barcast/image_output.cpp
  barcast/json_file.cpp
  barcast/mapping.cpp
  barcast/noise.cpp
  barcast/pixel_footprint.cpp
  barcast/poly1.cpp
  barcast/polynomial.cpp
  barcast/polynomial_rays.cpp
  barcast/quadric.cpp
  barcast/renderer.cpp
  barcast/scene_json.cpp
  barcast/shading.cpp
  barcast/shadow_cache.cpp
  barcast/tape.cpp
  barcast/texture.cpp
  barcast/texture_json.cpp
  barcast/texture_make.cpp
  barcast/texture_shader.cpp
  barcast/vdb_file.cpp
  barcast/vdb_scene.cpp
  barcast/volume_integrator.cpp
  barcast/volume_render.cpp
  barcast/work_scene.cpp
)
add_library(barcast::barcast ALIAS barcast)
target_include_directories(barcast PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(barcast
  PUBLIC glm::glm TBB::tbb nlohmann_json::nlohmann_json OpenVDB::openvdb
  PRIVATE OpenImageIO::OpenImageIO OpenColorIO::OpenColorIO)
# -fno-math-errno: square roots compile to one instruction and vectorize (nothing here reads the
# errno of a math function).
target_compile_options(barcast PRIVATE -Wall -Wextra -fno-math-errno)
# GCC's straight-line vectorizer (SLP, on in Release's -O3) packs an Interval returned in two
# registers through two 8-byte stores and one 16-byte load, which store forwarding cannot serve: a
# stall on every bound. Off for the library, on for the renderer, whose quadric rows it pays for.
# Measured with it off everywhere but the renderer: tanglecube (Z and N, one thread) 32.7 -> 31.2 ms,
# gyroid in a sphere (two threads) 383 -> 358 ms, benchmark level set 0.201 -> 0.191 s, sphere
# unchanged (off in the renderer too: sphere 14.3 -> 21.7 ms).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(barcast PRIVATE -fno-tree-slp-vectorize)
  # -fno-trapping-math in the renderer: without it the loop vectorizer will not if-convert the
  # selects of the quadric rows' roots (a comparison might trap), and leaves them scalar. Nothing
  # here reads or traps floating-point exceptions; values are unchanged.
  set_source_files_properties(barcast/renderer.cpp PROPERTIES COMPILE_OPTIONS "-ftree-slp-vectorize;-fno-trapping-math")
  # The lanes' min, max and comparisons vectorise only without trapping math too (values unchanged).
  set_source_files_properties(barcast/expr_lanes.cpp barcast/expr_slope.cpp PROPERTIES COMPILE_OPTIONS "-fno-trapping-math")
endif()
# Where image_output finds barcast's OCIO config when $OCIO is unset: installed, else the source tree.
target_compile_definitions(barcast PRIVATE
  BARCAST_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/barcast"
  BARCAST_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

install(TARGETS barcast EXPORT barcastTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY barcast DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(EXPORT barcastTargets NAMESPACE barcast:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/barcast)
include(CMakePackageConfigHelpers)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/barcastConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/barcastConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/barcast)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/barcastConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/barcastConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/barcastConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/BarcastDependencies.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/barcast)

# ---- barcast::convert: meshes and dense volumes to OpenVDB grids (the `barcast convert` steps).
# A library of its own because it links CGAL (mesh repair), which adds -frounding-math to what it
# compiles: the renderer's sources stay free of it.
add_library(barcast_convert
  barcast/dense_image_stack.cpp
  barcast/dense_inr.cpp
  barcast/dense_npy.cpp
  barcast/dense_nrrd.cpp
  barcast/dense_to_grid.cpp
  barcast/dense_volume.cpp
  barcast/mesh_soup.cpp
  barcast/mesh_to_level_set.cpp
  barcast/winding_number.cpp
)
add_library(barcast::convert ALIAS barcast_convert)
set_target_properties(barcast_convert PROPERTIES EXPORT_NAME convert)
target_link_libraries(barcast_convert
  PUBLIC barcast
  PRIVATE CGAL::CGAL OpenImageIO::OpenImageIO ZLIB::ZLIB)
target_compile_options(barcast_convert PRIVATE -Wall -Wextra)
install(TARGETS barcast_convert EXPORT barcastTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})

# The build tree is a package too: find_package(barcast) with barcast_DIR=<build>/lib uses the
# libraries where they were built (and the headers where they are), without installing.
export(EXPORT barcastTargets NAMESPACE barcast:: FILE ${CMAKE_CURRENT_BINARY_DIR}/barcastTargets.cmake)
configure_file(${PROJECT_SOURCE_DIR}/cmake/BarcastDependencies.cmake ${CMAKE_CURRENT_BINARY_DIR}/BarcastDependencies.cmake COPYONLY)
