"""Estimation and scheduling core: numpy/scipy only, never imports rclpy or message modules.

The same code serves the offline engine, the training-data generator and the ROS nodes;
it takes and returns plain types (numpy arrays, frozen dataclasses, int nanoseconds).
Symbols (x, P, H, R, K, S, omega) are defined in :mod:`dmv_sched.core.dmv`.

Estimation modules:

- :mod:`~dmv_sched.core.belief`: :class:`Belief` (x, P, stamp_ns), validated and immutable.
- :mod:`~dmv_sched.core.motion`: unicycle propagation, Jacobians F, G and noise Q.
- :mod:`~dmv_sched.core.measurement`: range-bearing model (the UTIAS bearing), H_i, H_j.
- :mod:`~dmv_sched.core.omega`: omega* = argmin logdet P(omega), reduced to a scalar
  convex function of five invariants and solved by safeguarded Halley steps.
- :mod:`~dmv_sched.core.dmv`: the DMV update, its batched trace merit, a naive-EKF baseline.
- :mod:`~dmv_sched.core.gating`: chi-square innovation gate.
- :mod:`~dmv_sched.core.sequential`: sequential updates over several measurements.
- :mod:`~dmv_sched.core.angles`, :mod:`~dmv_sched.core.errors` (:class:`CoreError`).
"""
