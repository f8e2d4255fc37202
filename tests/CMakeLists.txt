find_package(GTest REQUIRED)
include(GoogleTest)

# Test support: matchers, finite differences, the counting allocator (an OBJECT library so the
# replacement operator new is linked into every test executable).
add_library(flytrap_test_support OBJECT support/alloc_guard.cpp)
target_include_directories(flytrap_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flytrap_test_support PUBLIC flytrap::flytrap GTest::gtest)

# Path of ../shared (reference data); tests skip with a message when it is absent.
get_filename_component(FLYTRAP_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" ABSOLUTE)

# flytrap_add_test(<name> SOURCES ... [LIBS ...] [LABELS ...] [TIMEOUT s])
# One GoogleTest executable; each TEST becomes a ctest test carrying the labels.
function(flytrap_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE flytrap_test_support flytrap::flytrap GTest::gtest_main ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE FLYTRAP_SHARED_DIR="${FLYTRAP_SHARED_DIR}")
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST
    PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT})
endfunction()

file(GLOB _flytrap_test_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(_dir IN LISTS _flytrap_test_dirs)
  if(IS_DIRECTORY ${_dir} AND EXISTS ${_dir}/CMakeLists.txt AND NOT _dir MATCHES "/packaging$")
    add_subdirectory(${_dir})
  endif()
endforeach()
