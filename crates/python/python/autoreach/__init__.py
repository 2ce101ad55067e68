"""autoreach: a humanoid robot learns to reach online.

After Jamone, Natale, Nori, Metta and Sandini, "Autonomous online learning
of reaching behavior in a humanoid robot", IJHR 2012. The learners and the
lifelong runtime are written in Rust; this package calls them with numpy
arrays. See docs/python.md in the repository.
"""

from autoreach._autoreach import (
    BodyProtocolError,
    Issgpr,
    LearnError,
    Lwpr,
    Rfwr,
    RunFailed,
    __version__,
    run,
    segment,
)

__all__ = ["BodyProtocolError", "Issgpr", "LearnError", "Lwpr", "Rfwr", "RunFailed", "__version__", "run", "segment"]
