"""biped_observer: the biped-observer core (Rust) from Python, numpy in and out.

Simulate, control and analyse the planar three-link biped of Lebastard, Aoustin & Plestan,
*Observer-based control of a walking biped robot without orientation measurement*, Robotica 24
(2006), whose absolute orientation is estimated from the joint encoders, and Drake's passive
compass gait. Units are SI throughout (s, m, kg, N·m), angles in rad.

    >>> import biped_observer as bo
    >>> sc = bo.Scenario.builtin("paper-smo")
    >>> run = bo.simulate(sc, observer="smo", steps=10)
    >>> run.outcome, run.x.shape[1]
    ('walking', 6)

Every function takes the command line's options under the flags' names (``friction=2.0`` is
``biped simulate --friction 2``) and checks them with the command line's code: bad input
raises ``ValueError`` with the message ``biped`` prints, an internal failure ``RuntimeError``.
The Rust code runs with the GIL released; sweeps (``basin``, ``poincare``, ``benchmark``) run
in parallel on all cores (``RAYON_NUM_THREADS`` limits them).

Your own estimator or controller in Python: see :class:`Observer` and :class:`Controller`.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Optional, Protocol, Tuple, Union, runtime_checkable

import numpy as np

from . import _core
from ._core import Measurement, Run, Scenario, __version__

__all__ = [
    "Scenario",
    "Run",
    "Measurement",
    "Observer",
    "Controller",
    "simulate",
    "inspect",
    "observability",
    "poincare",
    "return_map",
    "basin",
    "benchmark",
    "observers",
    "builtin_scenarios",
    "__version__",
]

ScenarioLike = Union[Scenario, str, "os.PathLike[str]"]


def _scenario(scenario: ScenarioLike) -> Scenario:
    """A `Scenario` from a `Scenario`, a built-in name or a TOML file's path."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str) and scenario in _core.builtin_scenarios():
        return Scenario.builtin(scenario)
    if isinstance(scenario, (str, os.PathLike)):
        return Scenario.from_toml(scenario)
    raise TypeError(f"scenario: expected a Scenario, a built-in name or a path, got {scenario!r}")


@runtime_checkable
class Observer(Protocol):
    """What the Rust loop calls on a Python observer of the three-link biped, each sample.

    States are float64 arrays of shape (6,) ``[ddelta1, ddelta2, dpsi, delta1, delta2, psi]``
    (rad/s, rad): the joint velocities, the torso's angular velocity, the joint angles, the
    torso's absolute orientation. The observer receives a :class:`Measurement` (the encoders'
    ``q`` and, if ``uses_velocities``, ``qdot``), never the true state.
    """

    #: Whether :attr:`Measurement.qdot` is filled (optional attribute, default True).
    uses_velocities: bool

    def reset(self, x_hat0: np.ndarray) -> None:
        """Restart from the estimate ``x_hat0`` (just before an impact), forgetting the past."""

    def update(self, measurement: Measurement, torque: np.ndarray, dt: float) -> np.ndarray:
        """Advance over one sample period ``dt`` (s) under the held ``torque`` (N·m, shape (2,)),
        correct with ``measurement`` and return the new estimate (shape (6,))."""

    def impact(self, torque: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        """A foot contact ``dt`` (s) after the last sample: return the estimate predicted to the
        contact, ``x_hat_minus``, and after the impact map (eq. 25), ``x_hat_plus``."""


@runtime_checkable
class Controller(Protocol):
    """A Python controller of the three-link biped, in place of the decoupling controller."""

    def torque(self, x_hat: np.ndarray) -> np.ndarray:
        """The torques ``[torque1, torque2]`` (N·m) for the estimate ``x_hat`` (shape (6,))."""


def simulate(
    scenario: ScenarioLike,
    observer: Union[str, Observer, Callable[[], Observer], None] = None,
    *,
    controller: Optional[Controller] = None,
    steps: int = 10,
    record_every: int = 10,
    **options: Any,
) -> Run:
    """Run the closed loop (plant, sensors, observer, controller) for ``steps`` steps.

    ``observer``: a registered observer's name (``"smo"``, ``"step-by-step"``, ``"high-gain"``,
    ``"ekf"``; ``"none"`` for true-state feedback; default: the scenario's), or a Python
    :class:`Observer` (an instance or its class). ``controller``: a Python :class:`Controller`.
    ``record_every``: keep one sample in N in the arrays (as ``--record-every``).
    ``options``: the CLI's loop flags, e.g. ``feedback="true-state"``, ``friction=2.0`` (N·m),
    ``noise=1e-4`` (rad), ``velocity_noise`` (rad/s), ``encoder_counts=4096``, ``seed=3``,
    ``sample_rate`` (Hz), ``velocities="differentiated"``, ``differentiator="levant"``,
    ``contact="sampled"``, ``guard="contact"``, ``ground_tolerance`` (m), ``model_error=0.05``,
    ``singularity="prop3"``, ``discretization="implicit"``.

    Returns a :class:`Run`; ``run.to_json()`` is ``biped simulate --json``'s output for the
    same run, and ``run.fingerprint`` its fingerprint.
    """
    return _core.simulate(
        _scenario(scenario),
        observer,
        controller,
        steps,
        record_every,
        **options,
    )


def inspect(q, qdot, scenario: Optional[ScenarioLike] = None) -> dict:
    """The model at ``(q, qdot)``: ``d``, ``c``, ``g``, ``b`` (numpy), ``swing_foot``, ``hip``
    (m), ``swing_foot_height`` (m), ``energy``, ``kinetic_energy``, ``potential_energy`` (J),
    ``impact`` (``x_plus``, ``impulse`` N·s, ...), as ``biped inspect --json``. ``q`` (rad) and
    ``qdot`` (rad/s) are ``[delta1, delta2, psi]`` and their rates for the three-link biped,
    ``[theta_st, theta_sw]`` for the compass gait."""
    sc = None if scenario is None else _scenario(scenario)
    return _core.inspect(list(map(float, q)), list(map(float, qdot)), sc)


def observability(scenario: ScenarioLike = "paper-smo", *, warmup: int = 30) -> dict:
    """Determinants of the observability maps along a nominal step (Figs. 2, 9, 10), as
    ``biped observability --json``; ``result["determinants"]`` holds the samples (``t_s`` and
    one column per map, dimensionless by convention) as numpy arrays."""
    return _core.observability(_scenario(scenario), warmup)


def poincare(
    scenario: ScenarioLike = "paper-smo",
    observer: Optional[str] = None,
    *,
    from_: float = -3.0,
    to: float = -0.5,
    points: int = 51,
    psi_error: Optional[float] = None,
    dpsi_error: Optional[float] = None,
    **options: Any,
) -> dict:
    """The restricted Poincaré map λ (section IV.2.2, Fig. 7) on ``points`` values of the
    estimated stance-leg rate from ``from_`` to ``to`` (rad/s), its fixed point and slope, as
    ``biped poincare --json``; ``result["lambda"]`` is the grid as numpy columns. ``psi_error``
    (rad), ``dpsi_error`` (rad/s): the real state's error at ``T_I^0`` (default: the
    scenario's)."""
    return _core.poincare(
        _scenario(scenario), observer, from_, to, points, psi_error, dpsi_error, **options
    )


def return_map(scenario: ScenarioLike = "paper-smo", observer: Optional[str] = None, **options: Any) -> dict:
    """The full return map on the impact surface (fixed point, Jacobian, eigenvalues), as
    ``biped return-map --json``."""
    return _core.return_map(_scenario(scenario), observer, **options)


def basin(
    scenario: ScenarioLike = "paper-smo",
    observer: Union[str, Callable[[], Observer], None] = None,
    *,
    grid: Optional[str] = None,
    max_steps: int = 25,
    progress: Optional[Callable[[int, int], Any]] = None,
    **options: Any,
) -> dict:
    """The basin of attraction over initial estimation errors (Fig. 8), in parallel, as
    ``biped basin --json``; ``result["basin"]`` holds the points (``psi_rad``,
    ``dpsi_rad_per_s``, ``thetadot1_rad_per_s``, ``converged``, ``steps``, ``outcome``).
    ``grid``: the robot's axes, as ``biped basin --grid`` (default the robot's): the three-link
    biped's ``"NPSIxNDPSIxNTHETA"`` over ψ in [0.8, 1.2] ψ_d, ψ̇ in [-0.1, 0.1] rad/s and the
    estimated stance-leg rate in [-3, -0.5] rad/s (default 5x5x11); RABBIT's over the torso's
    angle and rate offsets and θ̇⁻ (5x5x11); the compass gait's 2-D ``"NSTANCExNSWING"``
    around its cycle's post-impact rates (20x20).
    ``progress(done, total)`` is called as points complete (from worker threads). A Python
    observer is given as its class (or a zero-argument factory): each worker makes its own."""
    return _core.basin(_scenario(scenario), observer, grid, max_steps, progress, **options)


def benchmark(scenario: ScenarioLike = "paper-smo", quick: bool = False) -> dict:
    """The sensor benchmark of the scenario's robot's estimators (``biped benchmark --scenario
    S --json``): on the three-link biped (``"paper-smo"``, on which its matrix is defined) with
    its tables ``benchmark`` (the cells) and ``benchmark-runs`` (every run); on RABBIT
    (``"rabbit"`` or a RABBIT scenario) its own matrix with the table ``rabbit-benchmark``.
    ``quick=True`` runs the reduced matrix."""
    return _core.benchmark(_scenario(scenario), quick)


def observers() -> list:
    """The registered observers (``name``, ``label``, ``description``, ``measures``)."""
    return _core.observers()


def builtin_scenarios() -> list:
    """The names :meth:`Scenario.builtin` accepts."""
    return _core.builtin_scenarios()
