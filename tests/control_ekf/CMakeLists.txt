# Wind model, disturbance EKF, yaw law and NMPC controller (issue 6).
flytrap_add_test(test_control_ekf SOURCES test_wind.cpp test_disturbance_ekf.cpp LABELS unit oracle)
