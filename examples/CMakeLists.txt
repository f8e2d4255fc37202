# Each example app lives in its own subdirectory with a CMakeLists.txt (globbed, so apps never
# edit a shared list). Apps register a short run as a ctest test with the label "example".
file(GLOB _flytrap_example_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(_dir IN LISTS _flytrap_example_dirs)
  if(IS_DIRECTORY ${_dir} AND EXISTS ${_dir}/CMakeLists.txt)
    add_subdirectory(${_dir})
  endif()
endforeach()
