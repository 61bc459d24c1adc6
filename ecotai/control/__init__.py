"""One control step of the eco controller as forecast → plan → track → supervise.

- :mod:`~ecotai.control.forecast`: the lead's 10 Hz history and forecast (``LeadForecast``).
- :mod:`~ecotai.control.release`: when a lead standing at (or leaving) a stop line moves off.
- :mod:`~ecotai.control.planner`: every cost and constraint; the kernels solve
  (``Planner.plan -> PlanResult`` with a :class:`~ecotai.control.plan.PlanMode`).
- :mod:`~ecotai.control.tracker`: the plan → one smooth target speed and BSG torque.
- :mod:`~ecotai.control.supervisor`: named override rules, each with its reason.
- :mod:`~ecotai.control.thresholds`: standing speeds and stop distances of every stage.

Nothing here imports ``ecotai.controllers`` or ``ecotai.sim``.
"""
