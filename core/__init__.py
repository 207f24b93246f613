"""The shared core of canloop: what the edges (``fmu``, ``controllers``, ``can_bridge``) and the
application (``canloop``) all build on, importing none of them (docs/architecture.md).

errors, types (pose, reference sample, command), the controller protocol and status bits, the
tracking-error models (paper eqs. 3-5), the reference trajectory and the waypoint planner,
scenarios (model and loader), the signal log and run-folder format, metrics, and the
closed-loop stepping.
"""
