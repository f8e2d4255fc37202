flytrap_add_test(test_perception SOURCES test_epnp.cpp test_ranging.cpp test_gimbal_policy.cpp LABELS unit oracle)
