"""``goa-mpc``: GOA over a short-horizon trajectory, one cost and one constraint set
(docs/planner-mpc.md). One room per concern:

- ``options.py``    the settings (``options.goa-mpc.*``), relative to the robot;
- ``knowledge.py``  what it knows between cycles: static points, the scan's view, coasting;
- ``problem.py``    one cycle's local problem: knots, rollout, the cost and its constraint;
- ``candidates.py`` the initial agents (warm start, brake, route, evasive motions);
- ``stall.py``      a way the route grid lets through but the margin does not;
- ``planner.py``    the plug-in: the cycle and its outputs.
"""
from .options import NAME, GoaMpcOptions, options_of
from .planner import GoaMpcPlanner
from .problem import PENALTY, phi

__all__ = ["NAME", "PENALTY", "GoaMpcOptions", "GoaMpcPlanner", "options_of", "phi"]
