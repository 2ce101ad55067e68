"""Type stubs of the extension module autoreach._autoreach."""

from os import PathLike
from typing import Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

# --- learners ---

_Vector = Union[npt.ArrayLike, Sequence[float]]
_Matrix = npt.ArrayLike
_Path = Union[str, "PathLike[str]"]
_F64 = npt.NDArray[np.float64]

class LearnError(ValueError):
    """A value the learners cannot take (parameter, sample shape or value, model file)."""

class Rfwr:
    """Receptive Field Weighted Regression; help(Rfwr) lists every keyword with its default."""

    def __init__(
        self,
        n_in: int,
        n_out: int,
        *,
        norm_in: Union[float, _Vector] = ...,
        norm_out: Union[float, _Vector] = ...,
        kernel: str = ...,
        metric: str = ...,
        init_d: Union[float, _Vector] = ...,
        init_alpha: float = ...,
        w_gen: float = ...,
        w_prune: float = ...,
        init_lambda: float = ...,
        final_lambda: float = ...,
        tau_lambda: float = ...,
        penalty: float = ...,
        update_d: bool = ...,
        meta: bool = ...,
        meta_rate: float = ...,
        init_p: float = ...,
        cutoff: float = ...,
        max_rfs: Optional[int] = ...,
        regress_on: Optional[Sequence[int]] = ...,
    ) -> None: ...
    def update(self, x: _Vector, y: _Vector) -> Optional[_F64]:
        """Learns (x, y); returns the prediction at x made before, or None."""
    def update_batch(self, X: _Matrix, Y: _Matrix) -> _F64:
        """Learns the rows in order (GIL released); (n, n_out) pre-update predictions, NaN rows for None."""
    def predict(self, x: _Vector) -> Optional[_F64]:
        """The prediction at x, or None (null output)."""
    def predict_batch(self, X: _Matrix) -> _F64:
        """(n, n_out) predictions at the rows of X (GIL released), NaN rows for None."""
    def predict_with_jacobian(self, x: _Vector) -> Optional[Tuple[_F64, _F64]]:
        """(y, J) with J = dy/dx of shape (n_out, n_in), or None."""
    def jacobian(self, x: _Vector) -> Optional[_F64]:
        """J = dy/dx, shape (n_out, n_in), or None."""
    def predict_with_confidence(self, x: _Vector) -> Optional[Tuple[_F64, _F64]]:
        """Raises NotImplementedError: RFWR has no confidence bounds."""
    @property
    def n_in(self) -> int: ...
    @property
    def n_out(self) -> int: ...
    @property
    def n_receptive_fields(self) -> int: ...
    @property
    def n_updates(self) -> int: ...
    @property
    def params(self) -> dict:
        """The constructor's arguments: Rfwr(**m.params) has the same parameters."""
    def save(self, path: _Path) -> None:
        """JSON if path ends in .json, postcard otherwise (the Rust files)."""
    @staticmethod
    def load(path: _Path) -> "Rfwr":
        """Reads a file written by save() or by Rust."""
    def to_bytes(self) -> bytes:
        """The postcard bytes of save()."""
    @staticmethod
    def from_bytes(data: bytes) -> "Rfwr": ...
    def __getnewargs__(self) -> Tuple[int, int]: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...

class Lwpr:
    """Locally Weighted Projection Regression; help(Lwpr) lists every keyword with its default."""

    def __init__(
        self,
        n_in: int,
        n_out: int,
        *,
        norm_in: Union[float, _Vector] = ...,
        norm_out: Union[float, _Vector] = ...,
        kernel: str = ...,
        metric: str = ...,
        init_d: Union[float, _Vector] = ...,
        init_alpha: float = ...,
        w_gen: float = ...,
        w_prune: float = ...,
        init_lambda: float = ...,
        final_lambda: float = ...,
        tau_lambda: float = ...,
        penalty: float = ...,
        update_d: bool = ...,
        meta: bool = ...,
        meta_rate: float = ...,
        init_s2: float = ...,
        add_threshold: float = ...,
        cutoff: float = ...,
        max_rfs: Optional[int] = ...,
    ) -> None: ...
    def update(self, x: _Vector, y: _Vector) -> Optional[_F64]:
        """Learns (x, y); returns the prediction at x made before, or None."""
    def update_batch(self, X: _Matrix, Y: _Matrix) -> _F64:
        """Learns the rows in order (GIL released); (n, n_out) pre-update predictions, NaN rows for None."""
    def predict(self, x: _Vector) -> Optional[_F64]:
        """The prediction at x, or None (null output)."""
    def predict_batch(self, X: _Matrix) -> _F64:
        """(n, n_out) predictions at the rows of X (GIL released), NaN rows for None."""
    def predict_with_jacobian(self, x: _Vector) -> Optional[Tuple[_F64, _F64]]:
        """(y, J) with J = dy/dx of shape (n_out, n_in), or None."""
    def jacobian(self, x: _Vector) -> Optional[_F64]:
        """J = dy/dx, shape (n_out, n_in), or None."""
    def predict_with_confidence(self, x: _Vector) -> Optional[Tuple[_F64, _F64]]:
        """(y, sigma): the prediction and one standard deviation per output, or None."""
    @property
    def n_in(self) -> int: ...
    @property
    def n_out(self) -> int: ...
    @property
    def n_receptive_fields(self) -> int:
        """Summed over the outputs' receptive-field sets."""
    @property
    def n_updates(self) -> int: ...
    @property
    def params(self) -> dict:
        """The constructor's arguments: Lwpr(**m.params) has the same parameters."""
    def save(self, path: _Path) -> None:
        """JSON if path ends in .json, postcard otherwise (the Rust files)."""
    @staticmethod
    def load(path: _Path) -> "Lwpr":
        """Reads a file written by save() or by Rust."""
    def to_bytes(self) -> bytes:
        """The postcard bytes of save()."""
    @staticmethod
    def from_bytes(data: bytes) -> "Lwpr": ...
    def __getnewargs__(self) -> Tuple[int, int]: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...

class Issgpr:
    """Incremental Sparse Spectrum Gaussian Process Regression; help(Issgpr) lists every keyword with its default."""

    def __init__(
        self,
        n_in: int,
        n_out: int,
        *,
        norm_in: Union[float, _Vector] = ...,
        norm_out: Union[float, _Vector] = ...,
        length_scale: Union[float, _Vector] = ...,
        n_features: int = ...,
        signal_var: float = ...,
        noise_var: float = ...,
        forgetting: float = ...,
        null_variance: float = ...,
        seed: int = ...,
    ) -> None: ...
    def update(self, x: _Vector, y: _Vector) -> Optional[_F64]:
        """Learns (x, y); returns the prediction at x made before, or None."""
    def update_batch(self, X: _Matrix, Y: _Matrix) -> _F64:
        """Learns the rows in order (GIL released); (n, n_out) pre-update predictions, NaN rows for None."""
    def predict(self, x: _Vector) -> Optional[_F64]:
        """The prediction at x, or None (null output: latent variance above null_variance * signal_var)."""
    def predict_batch(self, X: _Matrix) -> _F64:
        """(n, n_out) predictions at the rows of X (GIL released), NaN rows for None."""
    def predict_with_jacobian(self, x: _Vector) -> Optional[Tuple[_F64, _F64]]:
        """(y, J) with J = dy/dx of shape (n_out, n_in), or None."""
    def jacobian(self, x: _Vector) -> Optional[_F64]:
        """J = dy/dx, shape (n_out, n_in), or None."""
    def predict_with_confidence(self, x: _Vector) -> Optional[Tuple[_F64, _F64]]:
        """(y, sigma): the prediction and one standard deviation (latent and noise) per output, or None."""
    @property
    def n_in(self) -> int: ...
    @property
    def n_out(self) -> int: ...
    @property
    def n_features(self) -> int:
        """The number D of random frequencies."""
    @property
    def n_receptive_fields(self) -> int:
        """The feature count 2 * n_features (fixed)."""
    @property
    def n_updates(self) -> int: ...
    @property
    def params(self) -> dict:
        """The constructor's arguments: Issgpr(**m.params) has the same parameters."""
    def save(self, path: _Path) -> None:
        """JSON if path ends in .json, postcard otherwise (the Rust files)."""
    @staticmethod
    def load(path: _Path) -> "Issgpr":
        """Reads a file written by save() or by Rust."""
    def to_bytes(self) -> bytes:
        """The postcard bytes of save()."""
    @staticmethod
    def from_bytes(data: bytes) -> "Issgpr": ...
    def __getnewargs__(self) -> Tuple[int, int]: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...

# --- runtime ---

from typing import Any, Callable, Dict, List, Protocol

class BodyProtocolError(ValueError):
    """A body's method returned something the Body protocol does not allow (docs/python.md)."""

class RunFailed(RuntimeError):
    """A run that could not go on: no target found, a stuck trial, a checkpoint or file error."""

class Body(Protocol):
    """What autoreach.run drives (docs/python.md, The Body protocol)."""

    def info(self) -> Dict[str, Any]: ...
    def sense(self) -> Dict[str, Any]: ...
    def act(self, command: Dict[str, _F64]) -> None: ...

def run(
    body: Body,
    trials: Optional[int] = None,
    *,
    seed: Optional[int] = None,
    out: _Path = "run-out",
    config: Optional[_Path] = None,
    learner: Optional[str] = None,
    targets: Optional[str] = None,
    checkpoint_every: Optional[int] = None,
    resume: bool = False,
    progress: Union[bool, Callable[[Dict[str, Any]], None], None] = None,
    probes_at: Optional[List[int]] = None,
    closed_loop_probe: Optional[bool] = None,
) -> Dict[str, Any]:
    """Run the lifelong reaching behaviour on `body`; returns summary.json's content
    (plus "probes" when probes were asked for). Defaults of a fresh run: 300 trials,
    seed 1, the paper's agent, "reaching" targets, no checkpoints, a progress bar."""

def segment(
    image: npt.NDArray[np.uint8], principal_point: Optional[Tuple[float, float]] = None
) -> Dict[str, Optional[Tuple[float, float]]]:
    """Find the green hand ball and the red target in an RGB(A) image (px from the principal point)."""
