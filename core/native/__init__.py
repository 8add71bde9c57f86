"""The weighted-QP rollout compiled: control tick and loop in C++ (rollout.cpp), no Python per
tick.

A rollout's time was physics 37 %, ProxSuite 25 % and Python glue around Pinocchio and NumPy
the rest (py-spy, results/README.md). `CompiledRollout` takes the scenario's own Python objects
(robot model, tasks, contacts, simulator, trajectories, stop rules) and runs the same
equations in C++: the tick of `core.control.controller.WholeBodyController` and the loop of
`Scenario.run`, calling Pinocchio, ProxSuite and MuJoCo directly. The Python loop stays the
reference (and runs the momentum controller); tests/core/test_native.py holds the two equal.
Built by the package build (CMakeLists.txt, scikit-build-core): `pip install` compiles it;
`loading.available()` says whether it can run here.
"""
