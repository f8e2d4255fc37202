cmake_minimum_required(VERSION 3.25)
project(flytrap VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Header-only C++20 library for high-speed aerial search-and-intercept")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(flytrapDependencies)

set(_flytrap_top_level ${PROJECT_IS_TOP_LEVEL})
option(FLYTRAP_BUILD_TESTS "Build the flytrap tests" ${_flytrap_top_level})
option(FLYTRAP_BUILD_EXAMPLES "Build the flytrap example apps" ${_flytrap_top_level})
option(FLYTRAP_BUILD_BENCH "Build the flytrap benchmarks" OFF)
set(FLYTRAP_WITH_IPOPT AUTO CACHE STRING "Ipopt NMPC backend (AUTO|ON|OFF)")
set(FLYTRAP_WITH_NLOPT AUTO CACHE STRING "NLopt backends (AUTO|ON|OFF)")
set(FLYTRAP_WITH_SUITESPARSE AUTO CACHE STRING "CHOLMOD sparse solvers (AUTO|ON|OFF)")
foreach(_opt IPOPT NLOPT SUITESPARSE)
  set_property(CACHE FLYTRAP_WITH_${_opt} PROPERTY STRINGS AUTO ON OFF)
endforeach()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# ---- the core: header-only, Eigen only --------------------------------------------------------
add_library(flytrap INTERFACE)
add_library(flytrap::flytrap ALIAS flytrap)
target_compile_features(flytrap INTERFACE cxx_std_20)
target_link_libraries(flytrap INTERFACE Eigen3::Eigen)
target_include_directories(flytrap INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)

# ---- backends: one INTERFACE target each, defining FLYTRAP_HAS_<NAME> ------------------------
set(FLYTRAP_INSTALLED_BACKENDS "")
foreach(_backend ipopt nlopt suitesparse)
  string(TOUPPER ${_backend} _BACKEND)
  set(_mode "${FLYTRAP_WITH_${_BACKEND}}")
  string(TOUPPER "${_mode}" _mode)
  if(NOT _mode MATCHES "^(AUTO|ON|OFF)$")
    message(FATAL_ERROR "FLYTRAP_WITH_${_BACKEND} must be AUTO, ON or OFF (got '${_mode}')")
  endif()
  set(FLYTRAP_HAVE_${_BACKEND} FALSE)
  if(NOT _mode STREQUAL "OFF")
    flytrap_find_backend(${_backend} _found)
    if(_found)
      set(FLYTRAP_HAVE_${_BACKEND} TRUE)
    elseif(_mode STREQUAL "ON")
      message(FATAL_ERROR "FLYTRAP_WITH_${_BACKEND}=ON but its dependency was not found "
                          "(run scripts/install-deps)")
    endif()
  endif()
  if(FLYTRAP_HAVE_${_BACKEND})
    add_library(flytrap_${_backend} INTERFACE)
    add_library(flytrap::${_backend} ALIAS flytrap_${_backend})
    set_target_properties(flytrap_${_backend} PROPERTIES EXPORT_NAME ${_backend})
    target_link_libraries(flytrap_${_backend} INTERFACE flytrap::flytrap flytrap_dep::${_backend})
    target_compile_definitions(flytrap_${_backend} INTERFACE FLYTRAP_HAS_${_BACKEND}=1)
    list(APPEND FLYTRAP_INSTALLED_BACKENDS ${_backend})
  endif()
  message(STATUS "flytrap backend ${_backend}: ${FLYTRAP_HAVE_${_BACKEND}} (mode ${_mode})")
endforeach()

# ---- install and export -----------------------------------------------------------------------
set(FLYTRAP_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/flytrap)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS flytrap EXPORT flytrapTargets)
install(EXPORT flytrapTargets NAMESPACE flytrap:: DESTINATION ${FLYTRAP_CMAKE_DIR})
foreach(_backend IN LISTS FLYTRAP_INSTALLED_BACKENDS)
  install(TARGETS flytrap_${_backend} EXPORT flytrap-${_backend}Targets)
  install(EXPORT flytrap-${_backend}Targets NAMESPACE flytrap:: DESTINATION ${FLYTRAP_CMAKE_DIR})
endforeach()
configure_package_config_file(cmake/flytrapConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/flytrapConfig.cmake INSTALL_DESTINATION ${FLYTRAP_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/flytrapConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/flytrapConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/flytrapConfigVersion.cmake
              cmake/flytrapDependencies.cmake
        DESTINATION ${FLYTRAP_CMAKE_DIR})

# ---- tests, examples, benchmarks --------------------------------------------------------------
# Each module adds its own subdirectory with a CMakeLists.txt; the parent globs them so modules
# never edit a shared list.
if(FLYTRAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FLYTRAP_BUILD_EXAMPLES)
  if(NOT FLYTRAP_BUILD_TESTS)
    enable_testing()
  endif()
  add_subdirectory(examples)
endif()
if(FLYTRAP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
