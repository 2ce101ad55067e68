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
