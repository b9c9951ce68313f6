"""The one settings mechanism (stlctl/settings.py) on the loop's TrainConfig: overrides, types,
checks, removed keys, old config.yaml files, and the listing."""

from __future__ import annotations

import dataclasses

import pytest

from stlctl.errors import UserError
from stlctl.loop.config import TrainConfig, from_dict, resolve, to_dict
from stlctl.settings import SettingsError, describe, parse_sets


def leaf_fields(cls: type, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(cls):
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default  # type: ignore[misc]
        if dataclasses.is_dataclass(default):
            out += leaf_fields(type(default), f"{prefix}{f.name}.")
        else:
            out.append(prefix + f.name)
    return out


def test_overrides_are_coerced_to_the_field_types() -> None:
    cfg = resolve(parse_sets(["model.hidden=[16, 8]", "cbf.weights=[1, 2]", "improve.lr=1", "cycles=3",
                              "cbf.solver_options={verbose: false}", "cbf.weights=null"]))
    assert cfg.model.hidden == (16, 8) and cfg.improve.lr == 1.0 and isinstance(cfg.improve.lr, float)
    assert cfg.cycles == 3 and cfg.cbf.weights is None and cfg.cbf.solver_options == (("verbose", False),)
    assert from_dict(to_dict(cfg)) == cfg  # config.yaml round trip


def test_exponent_without_a_dot_is_a_number() -> None:
    # YAML 1.1 reads "1e-3" as text; --set improve.lr=1e-3 must still mean 0.001.
    assert resolve(parse_sets(["improve.lr=1e-3"])).improve.lr == pytest.approx(1e-3)
    with pytest.raises(SettingsError, match="improve.lr: expected a finite number"):
        resolve(parse_sets(["improve.lr=.nan"]))
    with pytest.raises(SettingsError, match="improve.lr: expected float"):
        resolve(parse_sets(["improve.lr=fast"]))


@pytest.mark.parametrize("overrides,needle", [
    ({"cycles": 0}, "train.cycles: must be >= 1"),
    ({"cycles": 2.5}, "train.cycles: expected int"),
    ({"emergency_stop": "yes"}, "train.emergency_stop: expected bool"),
    ({"model": {"hidden": [16, "a"]}}, "train.model.hidden: expected int"),
    ({"model": {"dropout": 1.0}}, "train.model.dropout: must be in [0, 1)"),
    ({"explore": {"centre": "middle"}}, "train.explore.centre: expected one of box, zero"),
    ({"cbf": {"backend": "gurobi"}}, "train.cbf.backend: expected one of clarabel, cvxpy"),
    ({"cbf": {"weights": [1.0, -1.0]}}, "train.cbf.weights: every weight must be > 0"),
    ({"device": "tpu"}, "train.device: expected one of cpu, cuda"),
    ({"improve": 3}, "train.improve: expected a mapping"),
    ({"model": {"n_samples": 10}}, "train.model.n_samples: this setting was removed: it had no effect; "
                                   "the filter's dropout samples are cbf.n_z"),
    ({"cbf": {"nonsense": 1}}, "train.cbf: unknown setting 'nonsense'"),
])
def test_every_bad_value_is_named_by_its_key(overrides: dict, needle: str) -> None:
    with pytest.raises(SettingsError) as info:
        resolve(overrides)
    assert needle in str(info.value)
    assert isinstance(info.value, UserError)


def test_an_old_config_yaml_still_reads() -> None:
    old = to_dict(TrainConfig())  # as written before the inert keys went and run_steps was declared
    del old["run_steps"]
    old["model"].update(n_samples=20, seed=0)
    old["improve"]["seed"] = 0
    old["from_a_later_version"] = 1
    assert from_dict(old) == TrainConfig()


def test_describe_lists_every_leaf_once_with_help() -> None:
    cfg = resolve({"cbf": {"alpha": 0.5}, "seed": 4})
    rows = describe(cfg, TrainConfig())
    assert [r.key for r in rows] == leaf_fields(TrainConfig)
    assert all(r.help for r in rows), [r.key for r in rows if not r.help]
    changed = {r.key: (r.default, r.value) for r in rows if r.changed}
    assert changed == {"cbf.alpha": (0.8, 0.5), "seed": (0, 4)}


def test_direct_construction_is_checked_too() -> None:
    from stlctl.learn.config import ImproveConfig
    from stlctl.loop.config import ExploreConfig

    with pytest.raises(SettingsError, match="correlation: must be in"):
        ExploreConfig(correlation=1.0)
    with pytest.raises(SettingsError, match="n_rollouts: must be >= 1"):
        ImproveConfig(n_rollouts=0)
