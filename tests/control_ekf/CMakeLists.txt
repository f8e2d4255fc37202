# Wind model, disturbance EKF, yaw law and NMPC controller (issue 6).
flytrap_add_test(test_control_ekf SOURCES test_wind.cpp test_disturbance_ekf.cpp LABELS unit oracle)

# Closed loop and real time: Eigen's heap use is trapped too (EIGEN_RUNTIME_NO_MALLOC).
flytrap_add_test(test_nmpc_controller SOURCES test_nmpc_controller.cpp LABELS unit realtime)
target_compile_definitions(test_nmpc_controller PRIVATE EIGEN_RUNTIME_NO_MALLOC)
