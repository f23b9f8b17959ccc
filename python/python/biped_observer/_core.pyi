"""Type stubs of the native module `biped_observer._core` (python/src/*.rs)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

F64 = npt.NDArray[np.float64]

class Scenario:
    """A validated scenario of any registered robot (SI units, angles in rad); immutable."""

    @staticmethod
    def builtin(name: str) -> Scenario: ...
    @staticmethod
    def from_toml(path_or_text: Union[str, PathLike[str]]) -> Scenario: ...
    @staticmethod
    def builtins() -> List[str]: ...
    def to_toml(self) -> str: ...
    def replace(self, **overrides: Any) -> Scenario: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def name(self) -> str: ...
    @property
    def robot(self) -> str: ...
    def __eq__(self, other: object) -> bool: ...

class Measurement:
    """The encoders at one sample: never the true state. No constructor."""

    @property
    def t(self) -> float: ...
    @property
    def q(self) -> F64: ...
    @property
    def qdot(self) -> Optional[F64]: ...

class Run:
    """One run of the closed loop; arrays are float64 with n rows (one sample in record_every)."""

    t: F64
    step: npt.NDArray[np.int64]
    x: F64
    x_hat: F64
    torque: F64
    outputs: F64
    foot_height: F64
    det: F64
    steps: Dict[str, Any]
    outcome: str
    outcome_detail: Dict[str, Any]
    limit_cycle: Optional[Dict[str, Any]]
    fingerprint: Optional[str]
    steps_completed: int
    feedback: str
    columns: Dict[str, List[str]]
    @property
    def report(self) -> Dict[str, Any]: ...
    def to_json(self) -> str: ...

def simulate(
    scenario: Scenario,
    observer: Any = None,
    controller: Any = None,
    steps: int = 10,
    record_every: int = 10,
    **options: Any,
) -> Run: ...
def inspect(q: List[float], qdot: List[float], scenario: Optional[Scenario] = None) -> Dict[str, Any]: ...
def observability(scenario: Scenario, warmup: int = 30) -> Dict[str, Any]: ...
def poincare(
    scenario: Scenario,
    observer: Optional[str] = None,
    from_: float = -3.0,
    to: float = -0.5,
    points: int = 51,
    psi_error: Optional[float] = None,
    dpsi_error: Optional[float] = None,
    **options: Any,
) -> Dict[str, Any]: ...
def return_map(scenario: Scenario, observer: Optional[str] = None, **options: Any) -> Dict[str, Any]: ...
def basin(
    scenario: Scenario,
    observer: Any = None,
    grid: Optional[str] = None,
    max_steps: int = 25,
    progress: Optional[Callable[[int, int], Any]] = None,
    **options: Any,
) -> Dict[str, Any]: ...
def benchmark(scenario: Scenario, quick: bool = False) -> Dict[str, Any]: ...
def observers() -> List[Dict[str, str]]: ...
def builtin_scenarios() -> List[str]: ...
