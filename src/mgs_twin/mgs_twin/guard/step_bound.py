"""The longest exchange step the speed loop tolerates (issue 14, item 10).

``mgs run --step 1e6`` (a 1 s exchange) "completed" with a motor that never
turned: the speed loop samples the step-mean speed once per exchange step and
its command reaches the shaft steps later.  The bound, from the loop's phase
margin (the speed_loop module docstring and
``mgs_controller/test/test_review_fixes.py::_discrete_margins`` give the chain):

    L(s) ≈ ω_c/s · (1 + ω_z/s) · e^{-s τ},   ω_z = ω_c / n_i,
    τ(Δt) = 3.5 Δt + 1/α

τ: three exchange steps of schedule delay (speed at t_k -> command at t_{k+1}
-> drive over [t_{k+1}, t_{k+2}] -> torque held by the gearbox), half a step of
the step-mean speed, and the current loop's lag 1/α.  At the crossover ω_c
(the loop's bandwidth on the drivetrain's inertia J_total, the design inertia
of the gains; the shaft's torsional modes lie > 10x above it) the phase margin is

    PM(Δt) = 90° − atan(1/n_i) − ω_c τ(Δt)

and the step is refused when PM < :data:`PM_MIN_DEG` = 30° (the usual lower end
of a robust design; Åström & Murray, *Feedback Systems*, 2008, Sec. 10.3)::

    Δt_max = ((90° − atan(1/n_i) − 30°) · π/180 / ω_c − 1/α) / 3.5

Defaults (ω_c = 25 rad/s, n_i = 4, α = 1500 rad/s): Δt_max = 8.98 ms, so 8.9 ms
in whole 100 µs periods.  At Δt = 1 ms the formula gives PM = 69.8°, the exact
discrete chain 71.4° (test_review_fixes.py): the approximation is within 2° of it.
For SMC the loop near s = 0 is a PI with ω_c = K_P D = c − B/J + K2 + K1/φ and
n_i = ω_c² / (K_I D) (speed_loop docstring); torque mode has no speed loop and no bound.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Optional

#: Smallest phase margin of the speed loop accepted [deg].
PM_MIN_DEG = 30.0
#: Exchange steps of delay in the loop (schedule delay + half a step of the step-mean speed).
DELAY_STEPS = 3.5


def speed_loop_crossover(ctl) -> tuple:
    """(ω_c [rad/s], n_i [1]) of the speed loop ``ctl`` (SpeedLoopParams), or None (torque mode)."""
    if ctl.kind == "torque":
        return None
    if ctl.kind == "smc":
        b_j = ctl.damping / ctl.inertia
        wc = ctl.smc_c - b_j + ctl.smc_k2 + ctl.smc_k1 / ctl.smc_phi
        ki_d = ctl.smc_c * (ctl.smc_k2 + ctl.smc_k1 / ctl.smc_phi)
        return wc, (wc * wc / ki_d if ki_d > 0 else math.inf)
    return ctl.bandwidth, ctl.integral_ratio


def phase_margin_deg(wc: float, n_i: float, alpha: float, dt_s: float) -> float:
    """PM(Δt) of the module docstring [deg]."""
    return 90.0 - math.degrees(math.atan(1.0 / n_i)) - math.degrees(wc * (DELAY_STEPS * dt_s + 1.0 / alpha))


def max_exchange_step_s(wc: float, n_i: float, alpha: float) -> float:
    """Δt_max of the module docstring [s] (<= 0: no step is stable enough)."""
    budget = math.radians(90.0 - math.degrees(math.atan(1.0 / n_i)) - PM_MIN_DEG)
    return (budget / wc - 1.0 / alpha) / DELAY_STEPS


def check_exchange_step(scenario, parameters: Optional[Mapping[str, Mapping[str, Any]]] = None) -> None:
    """Raise :class:`~mgs_twin.scenario.ScenarioError` when the scenario's exchange step
    leaves the speed loop less than :data:`PM_MIN_DEG` of phase margin (message: the
    step, the bound, the loop's bandwidth)."""
    from ..physics import effective_params
    from ..scenario import ScenarioError
    parameters = parameters or {}
    ctl = effective_params("controller", scenario, parameters.get("controller"))
    loop = speed_loop_crossover(ctl)
    if loop is None:
        return
    wc, n_i = loop
    alpha = effective_params("motor", scenario, parameters.get("motor")).current.alpha
    dt = scenario.step_ns * 1e-9
    dt_max = max_exchange_step_s(wc, n_i, alpha)
    if dt > dt_max:
        allowed = math.floor(dt_max * 1e4 + 1e-9) * 100        # whole 100 us control periods [us]
        raise ScenarioError(
            f"{scenario.source}: field 'step_us' ({dt * 1e6:g} us) is longer than the {ctl.kind} speed loop "
            f"tolerates: at a {wc:g} rad/s crossover it leaves {phase_margin_deg(wc, n_i, alpha, dt):.0f} deg "
            f"of phase margin (at least {PM_MIN_DEG:g} needed; mgs_twin/guard/step_bound.py); use "
            + (f"step_us <= {allowed:g}" if allowed > 0 else "a lower bandwidth"))
