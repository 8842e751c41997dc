"""Batched collision-free local navigation (paper Eq. 1): the simulator that moves the crowd.

The simulator never plans or learns: its caller hands it a desired displacement per agent and
calls ``Simulator.step``, which moves every alive agent as close to it as the no-overlap,
no-obstacle constraints allow (the method: ``sim.crowd.simulator``). ``CrowdState`` is the
frozen state of ``E`` environments of ``N`` agent slots, ``NavigatorConfig`` its parameters.
The compiled loops behind the step (``_navigator_kernel``) are private.
"""

from sim.crowd.simulator import CrowdState, NavigatorConfig, Simulator

__all__ = ["CrowdState", "NavigatorConfig", "Simulator"]
