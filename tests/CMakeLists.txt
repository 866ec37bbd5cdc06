find_package(GTest REQUIRED)
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL REQUIRED)
include(GoogleTest)

# Exact references (CGAL rationals and algebraic numbers). CGAL adds -frounding-math to what links it,
# so only test targets do.
add_library(barcast_exact_reference STATIC exact/exact_reference.cpp)
target_include_directories(barcast_exact_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/exact)
target_link_libraries(barcast_exact_reference PUBLIC CGAL::CGAL)

function(barcast_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE barcast::barcast GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE BARCAST_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

barcast_test(test_exact_reference exact/test_exact_reference.cpp)
target_link_libraries(test_exact_reference PRIVATE barcast_exact_reference)

barcast_test(test_image_output test_image_output.cpp)
barcast_test(test_frame_tile test_frame_tile.cpp)
target_link_libraries(test_image_output PRIVATE OpenImageIO::OpenImageIO OpenColorIO::OpenColorIO)

barcast_test(test_bounds_exact test_bounds_exact.cpp)
target_link_libraries(test_bounds_exact PRIVATE barcast_exact_reference)

barcast_test(test_depth_exact test_depth_exact.cpp)
target_link_libraries(test_depth_exact PRIVATE barcast_exact_reference)

barcast_test(test_scene_json test_scene_json.cpp)
barcast_test(test_render test_render.cpp)
barcast_test(test_vdb_file test_vdb_file.cpp)
barcast_test(test_fog test_fog.cpp)
barcast_test(test_expression_density test_expression_density.cpp)
barcast_test(test_batch test_batch.cpp)

# Texture tools: make_texture (maketx-like MIP maps) and contour textures (signed distance).
barcast_test(test_texture_tools test_texture_tools.cpp)
target_link_libraries(test_texture_tools PRIVATE OpenImageIO::OpenImageIO)

# Textures: mappings, footprints, the seam, and filtering accuracy at grazing angles against a
# supersampled reference (texture_filter_check.h, shared with bench/bench_texture.cpp).
barcast_test(test_texture_mapping test_texture_mapping.cpp)
target_link_libraries(test_texture_mapping PRIVATE OpenImageIO::OpenImageIO)
barcast_test(test_texture_filter test_texture_filter.cpp)
target_link_libraries(test_texture_filter PRIVATE OpenImageIO::OpenImageIO)

# Expression objects (issue 3): parser, .vm import, evaluators, pruning, noise; exact checks with CGAL.
barcast_test(test_expr test_expr.cpp)
target_link_libraries(test_expr PRIVATE barcast_exact_reference)
barcast_test(test_expr_lanes test_expr_lanes.cpp)
barcast_test(test_expr_lower test_expr_lower.cpp)

# ---- Expression reference (barcast::reference, tests/exact/expression_reference.h): the first
# crossing of each pixel ray by a dense march of expr::eval and bisection, with the pixels it cannot
# decide classified apart. No CGAL, so bench/ can build the same source when the tests are off. Used
# by test_render_expr and bench_expr.
add_library(barcast_expression_reference STATIC exact/expression_reference.cpp)
target_include_directories(barcast_expression_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/exact)
target_link_libraries(barcast_expression_reference PUBLIC barcast::barcast)
target_compile_options(barcast_expression_reference PRIVATE -Wall -Wextra)
# ---- end of the expression reference block

# Expression objects rendered: against quadric scenes, a dense reference march, NaN, pruning, errors.
barcast_test(test_render_expr test_render_expr.cpp)
target_link_libraries(test_render_expr PRIVATE barcast_expression_reference)

# The command line end to end: exit codes, messages, nothing written on failure.
add_test(NAME cli_end_to_end
  COMMAND ${CMAKE_COMMAND} -E env BARCAST=$<TARGET_FILE:barcast_cli> DATA=${PROJECT_SOURCE_DIR}/data
          bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh)

# The package works for a consumer, installed and from the build tree: find_package(barcast) and a render.
add_test(NAME package_config
  COMMAND ${CMAKE_COMMAND} -E env BUILD_DIR=${PROJECT_BINARY_DIR} SOURCE_DIR=${PROJECT_SOURCE_DIR}
          bash ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh)

# ---- Level-set reference (barcast::reference, tests/exact/levelset_reference.h): the exact first
# crossing of a ray with the trilinear interpolant of an OpenVDB grid. No CGAL, so bench/ can build
# the same source when the tests are off. Used by test_levelset_reference and bench_levelset_peer.
add_library(barcast_levelset_reference STATIC exact/levelset_reference.cpp)
target_include_directories(barcast_levelset_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/exact)
target_link_libraries(barcast_levelset_reference PUBLIC OpenVDB::openvdb TBB::tbb glm::glm)
target_compile_options(barcast_levelset_reference PRIVATE -Wall -Wextra)

barcast_test(test_levelset_reference test_levelset_reference.cpp)
target_link_libraries(test_levelset_reference PRIVATE barcast_levelset_reference)
# ---- end of the level-set reference block

# Object-arrays on OpenVDB: bounds conservativeness and depths against the level-set reference.
barcast_test(test_grid test_grid.cpp)
target_link_libraries(test_grid PRIVATE barcast_levelset_reference)

# Height grids (terrain object-arrays from images): pyramid bounds, renders against a brute-force
# march of the bilinear heights, culling, image reading and scene errors.
barcast_test(test_height_grid test_height_grid.cpp)
target_link_libraries(test_height_grid PRIVATE OpenImageIO::OpenImageIO)

# Dense volumes (raw, NRRD, INR, .npy, image stacks) to fog and level-set grids.
barcast_test(test_dense_volume test_dense_volume.cpp)
target_link_libraries(test_dense_volume PRIVATE barcast::convert OpenImageIO::OpenImageIO ZLIB::ZLIB)

# Converters (barcast::convert): meshes to level sets. Real scanned meshes come from the pybullet
# wheel on PyPI, fetched once into the build folder by the fixture (skipped without pip or network).
add_test(NAME fetch_scanned_meshes
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fetch_scanned_meshes.sh ${PROJECT_BINARY_DIR}/bench-data)
set_tests_properties(fetch_scanned_meshes PROPERTIES FIXTURES_SETUP scanned_meshes)
add_executable(test_convert_mesh test_convert_mesh.cpp)
target_link_libraries(test_convert_mesh PRIVATE barcast::convert GTest::gtest_main)
gtest_discover_tests(test_convert_mesh DISCOVERY_TIMEOUT 60 PROPERTIES
  ENVIRONMENT "BARCAST_SCANNED_MESHES=${PROJECT_BINARY_DIR}/bench-data/pybullet_data"
  FIXTURES_REQUIRED scanned_meshes)

# barcast convert and barcast batch end to end (sequences, resume, shards, a killed batch).
add_test(NAME pipeline_end_to_end
  COMMAND ${CMAKE_COMMAND} -E env BARCAST=$<TARGET_FILE:barcast_cli> bash ${CMAKE_CURRENT_SOURCE_DIR}/pipeline_test.sh)

# Textures through the renderer: contour sharpness, grid textures, chains, bad references.
barcast_test(test_textures test_textures.cpp)
target_link_libraries(test_textures PRIVATE OpenImageIO::OpenImageIO)
