"""The order of a WMM's parameters in the parameter tuple of the generated terms
(:mod:`robot._terms`) and of the compiled kernel (:mod:`robot.kernel`).

:mod:`robot.codegen` generates both from this order and re-exports it as
``robot.codegen.PARAMS``; it lives in a module of its own so that the modules a run imports
(the plant, the controller, the dynamics) take it without compiling the generator (560 lines,
about 9 ms of every start without a bytecode cache)."""

PARAMS = ("b", "d", "r", "L_a", "L1", "L2", "Lcm1", "Lcm2", "m_c", "I_c", "m_w", "I_w",
          "m1", "m2", "I1", "I2", "c_R", "c_L", "c1", "c2")
