flytrap_add_test(test_planning SOURCES test_terms.cpp test_chomp.cpp test_pipeline.cpp LABELS unit oracle)

# Real-time: no allocation in solve (counting operator new + Eigen's runtime malloc check, which
# needs its own executable so the EIGEN_RUNTIME_NO_MALLOC definition is the same in every TU).
flytrap_add_test(test_planning_realtime SOURCES test_chomp_realtime.cpp LABELS unit realtime)
target_compile_definitions(test_planning_realtime PRIVATE EIGEN_RUNTIME_NO_MALLOC)

# 1000 random scenes (about a second in Release).
flytrap_add_test(test_planning_scenes SOURCES test_chomp_scenes.cpp LABELS slow)
