"""The spec API on inputs users plausibly pass (second QA pass): partial ``signals=`` declarations,
specs that read no signal, and shape errors that say what the signal needs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import stlctl


def test_signals_declares_vector_dims_and_other_free_names_stay_scalars() -> None:
    # docs/api.md: "Without a robot, free names are scalar signals; give vector signals' dimensions
    # with signals=". Declaring p alone made x an "unknown name" with a hint about "the robot's signals".
    spec = stlctl.load_spec("task = F[0, 1] (p.y >= 1) and G[0, 1] (x <= 3)", signals={"p": 2})
    assert spec.signals == {"p": 2, "x": 1}
    assert spec.robustness({"p": np.ones((2, 2)), "x": np.zeros(2)}) == pytest.approx(0.0)
    with pytest.raises(stlctl.UserError, match="out of range for a 2-vector"):
        stlctl.load_spec("task = F[0, 1] (p.z >= 1)", signals={"p": 2})  # the declaration still holds


def test_a_spec_that_reads_no_signal_takes_any_one_for_batch_and_length() -> None:
    spec = stlctl.load_spec("task = true")
    assert spec.robustness(np.zeros(3)) == spec.robustness({"y": np.zeros(3)}) > 0   # an array was refused
    assert spec.satisfied(torch.zeros(2, 3, 1)).tolist() == [True, True]
    for fn in (spec.robustness, spec.trace, spec.satisfied):
        with pytest.raises(stlctl.SignalShapeError, match="reads no signal"):  # was ValueError (exit 70 class)
            fn({})


def test_shape_errors_name_the_signal_and_the_shapes_it_takes() -> None:
    reach = stlctl.load_spec("point_mass_reach", robot="point_mass")
    p = np.zeros((21, 2))
    # a 1-D array for the 2-vector p said "expected shape (T,), (T, d) or (B, T, d), got (21,)"
    with pytest.raises(stlctl.SignalShapeError, match=r"'p' has 2 component\(s\): expected shape \(T, 2\) or "
                       r"\(B, T, 2\), got \(21,\); or give the robot's states, \(T, 4\)"):
        reach.robustness(p[:, 0])
    with pytest.raises(stlctl.SignalShapeError, match=r"the array has 3 \(shape \(21, 3\)\); expected \(T, 2\)"):
        reach.robustness(np.zeros((21, 3)))
    scalar = stlctl.load_spec("task = F[0, 3] (x >= 1)")
    with pytest.raises(stlctl.SignalShapeError, match=r"expected shape \(T,\), \(T, 1\) or \(B, T, 1\), got "
                       r"\(1, 1, 4, 1\)"):
        scalar.robustness(np.zeros((1, 1, 4, 1)))
    assert scalar.robustness(np.array([[0.0], [0.5], [1.5], [0.2]], dtype=np.float32)) == pytest.approx(0.5)


def test_a_spec_pickles_after_use_and_runs_in_a_spawned_process() -> None:
    # The compiled modules (lambdas) and the robot's signal maps (closures) made pickle.dumps fail
    # once the spec had been evaluated, or at all with a robot: no ProcessPoolExecutor, no spawn.
    import multiprocessing as mp
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    reach = stlctl.load_spec("point_mass_reach", robot="point_mass")
    states = np.zeros((21, 4))
    want = reach.robustness(states, semantics="sound")
    back = pickle.loads(pickle.dumps(reach))
    assert back.robot.name == "point_mass" and back.robustness(states, semantics="sound") == want
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        assert list(pool.map(reach.robustness, [states])) == [reach.robustness(states)]


def test_true_false_arguments_refuse_other_values() -> None:
    # strict_until="no" meant strict; Controller.act(x, filter=None) ran the policy without its filter.
    spec = stlctl.load_spec("task = F[0, 3] (x >= 1)")
    for bad in ("no", None, 1):
        for fn in (spec.robustness, spec.trace, spec.satisfied):
            with pytest.raises(stlctl.UserError, match="strict_until must be True or False"):
                fn(np.zeros(4), strict_until=bad)
    assert isinstance(pytest.raises(TypeError, spec.robustness, np.zeros(4), strict_until=None).value,
                      stlctl.UserError)
    assert spec.robustness(np.zeros(4), strict_until=np.bool_(True)) == -1.0


def test_a_spec_file_whose_path_has_an_equals_sign_is_a_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Hydra-style folders (outputs/seed=3/spec.stl): a str with '=' was parsed as spec text ("unexpected 'seed'").
    (tmp_path / "seed=3").mkdir()
    (tmp_path / "seed=3" / "spec.stl").write_text("task = F[0, 3] (x >= 1)\n")
    monkeypatch.chdir(tmp_path)
    for path in ("seed=3/spec.stl", str(tmp_path / "seed=3" / "spec.stl")):
        spec = stlctl.load_spec(path)
        assert spec.name == "spec" and spec.horizon == 3
    assert stlctl.load_spec("task = F[0, 2] (x >= 1)").name == "<spec>"    # text is still text


def test_gym_make_takes_the_public_spec_and_misuse_is_a_user_error() -> None:
    pytest.importorskip("gymnasium")
    import stlctl.gym

    # stlctl.load_spec's Spec went through str(): "unexpected 'Spec'" at 1:1
    spec = stlctl.load_spec("point_mass_reach", robot="point_mass")
    env = stlctl.gym.make(spec, "point_mass")
    assert env.steps == spec.horizon == 20
    with pytest.raises(stlctl.UserError, match="call reset"):    # was a bare RuntimeError
        env.step([0.0, 0.0])
    env.reset(seed=0)
    for _ in range(env.steps):
        env.step([0.0, 0.0])
    with pytest.raises(RuntimeError, match="the episode is over"):  # still a RuntimeError too
        env.step([0.0, 0.0])


def test_signals_with_a_robot_must_agree_with_the_robots_own() -> None:
    # signals= replaced the robot's dims: robustness of the robot's states then failed with KeyError 'q'
    # or the engine's ValueError "(B, T+1, 3), got (1, 3, 2)"
    for sig in ({"q": 1}, {"p": 3}):
        with pytest.raises(stlctl.SignalShapeError, match="does not match robot point_mass"):
            stlctl.load_spec("task = F[0, 1] (p.x >= 1)", robot="point_mass", signals=sig)
    spec = stlctl.load_spec("task = F[0, 1] (p.x >= 1)", robot="point_mass", signals={"p": 2})
    assert spec.robustness(np.zeros((3, 4))) == -1.0


def test_a_dict_with_keys_that_are_not_names_is_a_signal_error() -> None:
    spec = stlctl.load_spec("task = F[0, 2] (x >= 1)")
    with pytest.raises(stlctl.SignalShapeError, match=r"missing signal\(s\) x \(given: 1\)"):  # was TypeError in join
        spec.robustness({1: np.zeros(3)})
