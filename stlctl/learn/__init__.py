"""Learning: the dropout dynamics model, the LSTM policy, and policy improvement (paper Sec. IV).

>>> from stlctl.learn import DynamicsModel, LSTMPolicy, improve_policy, train_model
"""

from stlctl.learn.config import ImproveConfig, ModelConfig, PolicyConfig
from stlctl.learn.improve import improve_policy, pool_sampler, rollout, uniform_sampler
from stlctl.learn.model import (
    DynamicsModel,
    ModelDivergedError,
    Transitions,
    renormalise_sincos,
    train_model,
)
from stlctl.learn.policy import FastPolicy, LSTMPolicy

__all__ = [
    "DynamicsModel", "FastPolicy", "ImproveConfig", "LSTMPolicy", "ModelConfig", "ModelDivergedError",
    "PolicyConfig", "Transitions", "improve_policy", "pool_sampler", "renormalise_sincos",
    "rollout", "train_model", "uniform_sampler",
]
