"""Safety filter: a discrete-time CBF program on the learned model (see :mod:`stlctl.safety.cbf`)."""

from stlctl.safety.barriers import BarrierRows
from stlctl.safety.cbf import CBFFilter, FilterModel, model_callables
from stlctl.safety.config import CBFConfig, cbf_help

__all__ = ["BarrierRows", "CBFFilter", "CBFConfig", "FilterModel", "cbf_help", "model_callables"]
