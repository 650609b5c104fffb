"""Analysis and design of the coordination controller.

* :func:`linearise` — a scenario's closed loop about an operating point, as
  ``control.StateSpace`` models (``.ct``, ``.dt``), with the sampled
  controller taken exactly from the Rust law (``law.py``);
* :mod:`fluidamp.analysis.passivity` — human/environment-port admittances,
  positive-realness sweeps up to Nyquist, ``control.ispassive``;
* :mod:`fluidamp.analysis.stability` — eigenvalues and stability maps
  versus m_v, gains and T_s, and the simulated counterpart;
* :mod:`fluidamp.analysis.design` — ``fluidamp design RIG.toml --rate HZ``.

Derivations and measured figures: docs/analysis.md.
"""

from fluidamp.analysis.law import CoordinationLaw, HydraulicModel
from fluidamp.analysis.linear import LinearModel, OperatingPoint, linearise, mode_margins, operating_point

__all__ = ["CoordinationLaw", "HydraulicModel", "LinearModel", "OperatingPoint", "linearise", "mode_margins", "operating_point"]
