# A tiny downstream project: finds an installed flytrap and builds against it.
#   -DCOMPONENTS="ipopt;nlopt"   require these backend components and link them
cmake_minimum_required(VERSION 3.25)
project(flytrap_consumer LANGUAGES CXX)
set(COMPONENTS "" CACHE STRING "flytrap backend components to require")

find_package(flytrap 0.1 REQUIRED COMPONENTS ${COMPONENTS})

add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE flytrap::flytrap)
foreach(_comp IN LISTS COMPONENTS)
  target_link_libraries(consumer PRIVATE flytrap::${_comp})
endforeach()
