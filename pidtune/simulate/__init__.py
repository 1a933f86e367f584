"""Closed-loop simulation with an exact delay, saturation, anti-windup and discrete control.

A plant with an exact input delay (x' = A x + B v, v(t) = w(t - L), w = sat(u) + d)
in a loop with a continuous or discrete controller, simulated for a setpoint step
and then a load step at the plant input. One concept per submodule, each with its
mathematics and sources in its docstring:

- :mod:`.realisation` -- the :class:`Realisation` type and the LTI loop it forms with a
  plant (:func:`loop_matrices`), below both the realisations and the engine.
- :mod:`.realise` -- controllers as LTI maps from ``[r, m, aw]`` to u (PID with
  b, c, Tf and back-calculation anti-windup, dynamic, state feedback, loops), their
  discretisation, and the loop broken at the plant input (:func:`loop_state_space`).
- :mod:`.stepping` -- the exact stepping: Van Loan hold integrals, the exact
  fractional delay by a first-order hold on the delayed input, delay-free loops
  stepped exactly between saturation switches, ideal-derivative impulses, and the
  vectorised passes over unsaturated stretches.
- :mod:`.timescale` -- the simulation step: the loop's time scales, and the fast modes it
  need not resolve between samples.
- :mod:`.loop` -- the drivers :func:`simulate_loop`, :func:`simulate_state_feedback`,
  :func:`simulate_system` (step and horizon choice) and :class:`LoopResponse`.

The public API is re-exported here (``from pidtune.simulate import simulate_loop``).
"""
from .loop import LoopResponse, effective_limits, simulate_loop, simulate_state_feedback, simulate_system
from .realisation import LoopMatrices, Realisation, loop_matrices
from .realise import (controller_realisation, default_tracking_time, discretise_realisation, loop_state_space,
                      pid_realisation)

__all__ = ["LoopResponse", "Realisation", "LoopMatrices", "loop_matrices", "pid_realisation", "controller_realisation", "loop_state_space",
           "default_tracking_time", "discretise_realisation", "effective_limits", "simulate_loop", "simulate_state_feedback", "simulate_system"]
