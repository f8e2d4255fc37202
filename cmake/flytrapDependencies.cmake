# Finds flytrap's optional backend dependencies and wraps each in an imported target named
# flytrap_dep::<name>. Used by the build and installed beside flytrapConfig.cmake, so the exported
# backend targets resolve the same way in a consumer.
#
#   flytrap_find_backend(<ipopt|nlopt|suitesparse> <result-var>)
# sets <result-var> to TRUE when the dependency was found and its target exists.

include_guard(GLOBAL)

function(flytrap_find_backend name out)
  set(${out} FALSE PARENT_SCOPE)
  if(TARGET flytrap_dep::${name})
    set(${out} TRUE PARENT_SCOPE)
    return()
  endif()

  if(name STREQUAL "ipopt")
    find_package(PkgConfig QUIET)
    if(PKG_CONFIG_FOUND)
      pkg_check_modules(FLYTRAP_IPOPT QUIET IMPORTED_TARGET GLOBAL ipopt)
      if(FLYTRAP_IPOPT_FOUND)
        add_library(flytrap_dep::ipopt INTERFACE IMPORTED GLOBAL)
        set_target_properties(flytrap_dep::ipopt PROPERTIES INTERFACE_LINK_LIBRARIES PkgConfig::FLYTRAP_IPOPT)
        set(${out} TRUE PARENT_SCOPE)
      endif()
    endif()

  elseif(name STREQUAL "nlopt")
    # Debian ships two NLoptConfig.cmake files (nlopt and nlopt_cxx); the C++ header nlopt.hpp
    # only needs the C library, so look it up directly.
    find_path(FLYTRAP_NLOPT_INCLUDE_DIR nlopt.hpp)
    find_library(FLYTRAP_NLOPT_LIBRARY NAMES nlopt)
    if(FLYTRAP_NLOPT_INCLUDE_DIR AND FLYTRAP_NLOPT_LIBRARY)
      add_library(flytrap_dep::nlopt UNKNOWN IMPORTED GLOBAL)
      set_target_properties(flytrap_dep::nlopt PROPERTIES
        IMPORTED_LOCATION "${FLYTRAP_NLOPT_LIBRARY}"
        INTERFACE_INCLUDE_DIRECTORIES "${FLYTRAP_NLOPT_INCLUDE_DIR}")
      set(${out} TRUE PARENT_SCOPE)
    endif()

  elseif(name STREQUAL "suitesparse")
    # SuiteSparse 5.x (Debian 12) has no CMake config: find CHOLMOD and its companions by hand.
    find_path(FLYTRAP_CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
    set(_libs cholmod amd colamd camd ccolamd suitesparseconfig)
    set(_paths "")
    foreach(lib IN LISTS _libs)
      find_library(FLYTRAP_SS_${lib}_LIBRARY NAMES ${lib})
      if(NOT FLYTRAP_SS_${lib}_LIBRARY)
        return()
      endif()
      list(APPEND _paths "${FLYTRAP_SS_${lib}_LIBRARY}")
    endforeach()
    if(FLYTRAP_CHOLMOD_INCLUDE_DIR)
      add_library(flytrap_dep::suitesparse INTERFACE IMPORTED GLOBAL)
      set_target_properties(flytrap_dep::suitesparse PROPERTIES
        INTERFACE_LINK_LIBRARIES "${_paths}"
        INTERFACE_INCLUDE_DIRECTORIES "${FLYTRAP_CHOLMOD_INCLUDE_DIR}")
      set(${out} TRUE PARENT_SCOPE)
    endif()
  else()
    message(FATAL_ERROR "flytrap: unknown backend '${name}'")
  endif()
endfunction()
