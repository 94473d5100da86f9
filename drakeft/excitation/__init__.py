"""Periodic band-limited excitation trajectories (Swevers et al., the paper's [15]).

Each joint follows a finite Fourier series with base frequency omega_f (rad/s)
and L harmonics:

    q_i(t)     = q_i0 + sum_l  a_il/(omega_f l) sin(omega_f l t)
                              - b_il/(omega_f l) cos(omega_f l t),
    qdot_i(t)  = sum_l a_il cos(omega_f l t) + b_il sin(omega_f l t),
    qddot_i(t) = sum_l omega_f l (-a_il sin(omega_f l t) + b_il cos(omega_f l t)).

The coefficients are constrained so that the arm starts at rest at a given
pose q(0) = q_start (the ready pose; 0 for the paper's experiment, Section V-B),
qdot(0) = qddot(0) = 0:

    sum_l a_il = 0,   sum_l l b_il = 0,   q_i0 = q_start,i + sum_l b_il/(omega_f l).

With these constraints q(t) - q_start is linear in (a, b), so a per-joint scale
keeps the trajectory inside position and velocity limits. `search_excitation`
picks coefficients that make the stacked base regressor well conditioned, and
`design_excitation` does so for any arm (a RobotModel) with position, velocity
and torque margins, and with the sampled control loop kept away from the poses
that destabilize it.

One module per idea: fourier (the trajectory and its YAML form; the kernel is
drakeft.kernels.excitation), search (search_excitation), design
(design_excitation). This package re-exports every public name.

Layer: numerics. Imports nothing from drakeft's systems.
"""

from drakeft.excitation.design import (
    EFFORT_FRACTION,
    HALF_RANGE_CAP,
    MAX_DAMPING_STEP_RATIO,
    POSITION_MARGIN,
    VELOCITY_FRACTION,
    ExcitationDesign,
    check_time_step,
    design_excitation,
    minimum_samples,
    stacked_condition_number,
)
from drakeft.excitation.fourier import (
    FourierExcitation,
    FourierExcitationConfig,
    check_initial_position,
    constrain_coefficients,
)
from drakeft.excitation.search import search_excitation

__all__ = [
    "FourierExcitationConfig",
    "FourierExcitation",
    "constrain_coefficients",
    "search_excitation",
    "design_excitation",
    "ExcitationDesign",
    "check_time_step",
    "minimum_samples",
    "check_initial_position",
    "stacked_condition_number",
    "EFFORT_FRACTION",
    "HALF_RANGE_CAP",
    "MAX_DAMPING_STEP_RATIO",
    "POSITION_MARGIN",
    "VELOCITY_FRACTION",
]
