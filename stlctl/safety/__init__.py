"""Safety filter: a discrete-time CBF program on the learned model (see :mod:`stlctl.safety.cbf`)."""

from stlctl.safety.barriers import BarrierRows
from stlctl.safety.cbf import CBFFilter, FilterModel
from stlctl.safety.config import CBFConfig

__all__ = ["BarrierRows", "CBFFilter", "CBFConfig", "FilterModel"]
