# Ipopt and NLopt backends of the NMPC tracking OCP, checked against our RtiSolver (SQP mode),
# against each other and against independent KKT residuals and finite differences.
if(TARGET flytrap::ipopt AND TARGET flytrap::nlopt)
  flytrap_add_test(test_control_backends
    SOURCES test_nmpc_ipopt.cpp test_nmpc_nlopt.cpp test_rti_vs_ipopt_extras.cpp
    LIBS flytrap::ipopt flytrap::nlopt
    LABELS unit oracle)
endif()
