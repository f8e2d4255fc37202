# One tiny test per backend that was found: proves the backend target links and runs.
foreach(_backend ipopt nlopt suitesparse)
  if(TARGET flytrap::${_backend})
    flytrap_add_test(test_link_${_backend} SOURCES test_link_${_backend}.cpp LIBS flytrap::${_backend} LABELS unit)
  endif()
endforeach()
