flytrap_add_test(test_perception SOURCES test_epnp.cpp LABELS unit oracle)
