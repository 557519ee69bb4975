"""The planning service: the grasshopper optimisation algorithm (GOA) choosing the robot's
next position (the paper's contribution), behind a plug-in interface for other planners.

- :mod:`services.planner.goa`: GOA as a general vectorised optimiser.
- :mod:`services.planner.base`: the planner plug-in interface and registry by name.
- :mod:`services.planner.core`: the GOA planner (pure: time is an argument).
- :mod:`services.planner.shell`: the Zenoh service around it.
"""
