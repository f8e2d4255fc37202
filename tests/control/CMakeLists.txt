# NMPC core: model, OCP, RtiSolver. Two executables: the unit / oracle / closed-loop tests, and the
# real-time (no-allocation) test compiled with EIGEN_RUNTIME_NO_MALLOC.
flytrap_add_test(test_control SOURCES test_model.cpp test_qp.cpp test_rti.cpp test_soft.cpp LABELS unit oracle)
flytrap_add_test(test_control_realtime SOURCES test_realtime.cpp LABELS realtime)
target_compile_definitions(test_control_realtime PRIVATE EIGEN_RUNTIME_NO_MALLOC)
