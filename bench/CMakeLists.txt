# Benchmarks (not part of the test suite): bench_render (timings, exact depth errors, tolerance sweep,
# scaling curve; see bench/README.md and bench/run.sh) and bench_bounds (Google Benchmark micro
# benchmarks of the bar-test bounds).
find_package(benchmark REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL REQUIRED)

# The exact references live with the tests; reuse that target when the tests are configured too.
if(NOT TARGET barcast_exact_reference)
  add_library(barcast_bench_exact_reference STATIC ${PROJECT_SOURCE_DIR}/tests/exact/exact_reference.cpp)
  target_include_directories(barcast_bench_exact_reference PUBLIC ${PROJECT_SOURCE_DIR}/tests/exact)
  target_link_libraries(barcast_bench_exact_reference PUBLIC CGAL::CGAL)
  set(BARCAST_BENCH_EXACT barcast_bench_exact_reference)
else()
  set(BARCAST_BENCH_EXACT barcast_exact_reference)
endif()

add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE barcast::barcast ${BARCAST_BENCH_EXACT} CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(bench_render PRIVATE BARCAST_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_compile_options(bench_render PRIVATE -Wall -Wextra)

add_executable(bench_bounds bench_bounds.cpp)
target_link_libraries(bench_bounds PRIVATE barcast::barcast benchmark::benchmark)
target_compile_options(bench_bounds PRIVATE -Wall -Wextra)

# ---- Level-set peer: OpenVDB's LevelSetRayIntersector timed against the exact first crossing of
# the trilinear interpolant (tests/exact/levelset_reference.cpp, reused from tests/ when configured),
# and the benchmark level set (a procedural torus-knot mesh through tools::meshToLevelSet).
if(NOT TARGET barcast_levelset_reference)
  add_library(barcast_bench_levelset_reference STATIC ${PROJECT_SOURCE_DIR}/tests/exact/levelset_reference.cpp)
  target_include_directories(barcast_bench_levelset_reference PUBLIC ${PROJECT_SOURCE_DIR}/tests/exact)
  target_link_libraries(barcast_bench_levelset_reference PUBLIC OpenVDB::openvdb TBB::tbb glm::glm)
  set(BARCAST_BENCH_LEVELSET_REFERENCE barcast_bench_levelset_reference)
else()
  set(BARCAST_BENCH_LEVELSET_REFERENCE barcast_levelset_reference)
endif()

add_library(barcast_levelset_peer STATIC levelset_peer.cpp)
target_include_directories(barcast_levelset_peer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(barcast_levelset_peer PUBLIC ${BARCAST_BENCH_LEVELSET_REFERENCE} OpenVDB::openvdb TBB::tbb)
target_compile_options(barcast_levelset_peer PRIVATE -Wall -Wextra)

add_executable(bench_levelset_peer bench_levelset_peer.cpp)
target_link_libraries(bench_levelset_peer PRIVATE barcast_levelset_peer CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(bench_levelset_peer PRIVATE -Wall -Wextra)
# ---- end of the level-set peer block

# barcast against OpenVDB's LevelSetRayIntersector on the same level set and rays (bench/README.md).
add_executable(bench_levelset bench_levelset.cpp)
target_link_libraries(bench_levelset PRIVATE barcast::barcast barcast_levelset_peer CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(bench_levelset PRIVATE -Wall -Wextra)

# Fog volumes against vdb_render (run as a process) and barcast's converged image (bench/README.md).
add_executable(bench_fog bench_fog.cpp)
target_link_libraries(bench_fog PRIVATE barcast::barcast barcast_levelset_peer CLI11::CLI11 nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO)
target_compile_options(bench_fog PRIVATE -Wall -Wextra)

# Mesh conversion against vdb_tool -mesh2ls and batch throughput, both run as child processes (bench/README.md).
add_executable(bench_convert bench_convert.cpp)
target_link_libraries(bench_convert PRIVATE barcast::convert CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(bench_convert PRIVATE -Wall -Wextra)

# Expression objects (issue 3): the gyroid-in-sphere against a dense bisection reference
# (tests/exact/expression_reference.cpp, reused from tests/ when configured), and 1000 spheres as one
# formula against the same spheres as objects (bench/README.md).
if(NOT TARGET barcast_expression_reference)
  add_library(barcast_bench_expression_reference STATIC ${PROJECT_SOURCE_DIR}/tests/exact/expression_reference.cpp)
  target_include_directories(barcast_bench_expression_reference PUBLIC ${PROJECT_SOURCE_DIR}/tests/exact)
  target_link_libraries(barcast_bench_expression_reference PUBLIC barcast::barcast)
  target_compile_options(barcast_bench_expression_reference PRIVATE -Wall -Wextra)
  set(BARCAST_BENCH_EXPRESSION_REFERENCE barcast_bench_expression_reference)
else()
  set(BARCAST_BENCH_EXPRESSION_REFERENCE barcast_expression_reference)
endif()

add_executable(bench_expr bench_expr.cpp)
target_link_libraries(bench_expr PRIVATE barcast::barcast ${BARCAST_BENCH_EXPRESSION_REFERENCE} CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(bench_expr PRIVATE BARCAST_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_compile_options(bench_expr PRIVATE -Wall -Wextra)

# Textures: the showcase scene with and without its texture bindings (time, OIIO cache statistics),
# and the filter-mode error table of tests/test_texture_filter.cpp (tests/texture_filter_check.h,
# header-only, shared with the test) (bench/README.md).
add_executable(bench_texture bench_texture.cpp)
target_include_directories(bench_texture PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(bench_texture PRIVATE barcast::barcast CLI11::CLI11 nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO)
target_compile_options(bench_texture PRIVATE -Wall -Wextra)
