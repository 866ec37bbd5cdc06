# Dependencies of the library and tools: all Debian 12 packages (see README). Also installed with
# the package config, so consumers of find_package(barcast) resolve them the same way.

# Some of Debian's package configs list include directories that do not exist (OpenImageIO names
# OpenCV's; OpenColorIO's config, installed one level too shallow, computes "/include"). CMake
# refuses those, so keep the existing ones and add the real directory where needed.
function(barcast_fix_includes target)
  get_target_property(_done ${target} BARCAST_INCLUDES_FIXED)
  if(_done)
    return()
  endif()
  set_target_properties(${target} PROPERTIES BARCAST_INCLUDES_FIXED TRUE)
  get_target_property(_inc ${target} INTERFACE_INCLUDE_DIRECTORIES)
  set(_kept ${ARGN})
  foreach(_dir IN LISTS _inc)
    if(EXISTS "${_dir}" AND NOT _dir STREQUAL "/include")
      list(APPEND _kept "${_dir}")
    endif()
  endforeach()
  set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
endfunction()

find_package(glm CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
barcast_fix_includes(OpenImageIO::OpenImageIO)
find_package(OpenColorIO CONFIG REQUIRED PATHS /usr/share/cmake)
barcast_fix_includes(OpenColorIO::OpenColorIO /usr/include)
find_package(nlohmann_json CONFIG REQUIRED)
# Debian ships OpenVDB's own find module, outside CMake's search path; it also needs Boost.IOStreams
# (libboost-iostreams-dev), for delayed loading.
# The module also sets BUILD_SHARED_LIBS ON in our scope; keep the caller's choice (static by default).
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
set(_barcast_build_shared "${BUILD_SHARED_LIBS}")
find_package(OpenVDB REQUIRED)
set(BUILD_SHARED_LIBS "${_barcast_build_shared}")
# barcast::convert: CGAL repairs meshes (header-only, with GMP/MPFR), zlib reads gzip-encoded volumes.
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL REQUIRED)
find_package(ZLIB REQUIRED)
if(BARCAST_BUILD_TOOLS)
  find_package(CLI11 CONFIG REQUIRED)
endif()
