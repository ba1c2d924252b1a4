"""The speed-ups that skip work keep every number: each fast path against the plain computation it replaces."""

from __future__ import annotations

import numpy as np
import pytest

import baselines
from baselines.fuzzy import _centroid
from gc_env import PlantParams


def _centroid_everywhere(act: np.ndarray, out_mf: np.ndarray, universe: np.ndarray, tol: float) -> np.ndarray:
    """The aggregation and centroid over the whole universe and every set, in the same order (the former loop)."""
    out = np.empty(act.shape[0])
    for b in range(act.shape[0]):
        area = moment = 0.0
        for x in range(universe.shape[0]):
            agg = 0.0
            for k in range(out_mf.shape[0]):
                m = min(act[b, k], out_mf[k, x])
                if m > agg:
                    agg = m
            area += agg
            moment += agg * universe[x]
        c = moment / area if area > 0.0 else 0.0
        out[b] = 0.0 if abs(c) < tol else c
    return out


def test_the_centroid_over_the_firing_sets_is_the_whole_universes_bit_for_bit() -> None:
    fz = baselines.FuzzyFrictionCompensator(PlantParams())
    rng = np.random.default_rng(1)
    act = rng.uniform(0.0, 1.0, size=(400, 5))
    act[rng.uniform(size=act.shape) < 0.6] = 0.0  # most sets silent, as on the rig
    act[:20] = 0.0  # nothing fires
    act[20:40, :] = 0.0
    act[20:40, 2] = rng.uniform(0.0, 1.0, 20)  # ZE alone (symmetric: the centroid is a rounding residue)
    act[40, 3] = np.nan  # a NaN activation visits everything
    act[41] = [1e-300, 0.0, 0.0, 0.0, 5e-324]  # denormal activations
    out = np.empty(act.shape[0])
    _centroid(act, fz._out_mf, fz.universe, fz.zero_tolerance, fz._support, out)
    expected = _centroid_everywhere(act, fz._out_mf, fz.universe, fz.zero_tolerance)
    np.testing.assert_array_equal(out, expected)
    assert (out != 0.0).sum() > 300  # most rows fire: the test compares real centroids, not zeros


@pytest.mark.parametrize("velocity, torque", [(0.0, 0.0), (0.0, 0.004), (-0.002, 0.01), (0.05, -0.02)])
def test_the_compensators_surface_is_unchanged(velocity: float, torque: float) -> None:
    """Through ``compensate`` too (memberships, rules, centroid) against the loop over everything."""
    fz = baselines.FuzzyFrictionCompensator(PlantParams())
    act = fz.rule_strengths(np.array([velocity]), np.array([torque]))
    expected = _centroid_everywhere(act, fz._out_mf, fz.universe, fz.zero_tolerance)
    np.testing.assert_array_equal(fz.compensate(np.array([velocity]), np.array([torque])), expected)


def _shipped() -> list[str]:
    from agents.pretrained import available

    return list(available())


@pytest.mark.parametrize("name", _shipped())
def test_an_agents_deterministic_shortcut_is_sb3s_predict_bit_for_bit(name: str) -> None:
    """Every shipped agent with an action distribution takes the shortcut (the distribution not built), and its
    actions are SB3's own."""
    th = pytest.importorskip("torch")
    import agents
    from agents.pretrained import _deterministic_forward, _torch_policy, batch_invariant_predict

    policy = _torch_policy(agents.load_pretrained(name).policy)
    fast = _deterministic_forward(policy)
    if getattr(policy, "actor", None) is not None and not hasattr(policy.actor, "action_dist"):  # TD3: mu(features)
        assert fast is None
        fast = policy.actor
    rng = np.random.default_rng(2)
    obs = rng.normal(0.0, 2.0, size=(203, policy.observation_space.shape[0])).astype(np.float32)
    with th.no_grad():
        tensor, _ = policy.obs_to_tensor(obs)
        assert th.equal(fast(tensor), policy._predict(tensor, deterministic=True))
    expected, _ = policy.predict(np.concatenate([obs, np.repeat(obs[-1:], 5, axis=0)]), deterministic=True)
    action, _ = batch_invariant_predict(policy, obs)  # padded to 208 rows, as SB3's predict above
    np.testing.assert_array_equal(action, expected[:203])
    alone, _ = batch_invariant_predict(policy, obs[7])
    np.testing.assert_array_equal(alone, action[7])


class _Distorted:
    """A deterministic forward that differs from the policy's own: the first batch must catch it."""

    def __init__(self, fast):
        self.fast = fast

    def __call__(self, obs):
        return self.fast(obs) + 1e-3


def test_a_shortcut_that_disagrees_on_the_first_batch_is_dropped() -> None:
    pytest.importorskip("torch")
    import agents
    from agents import pretrained

    policy = pretrained._torch_policy(agents.load_pretrained("sac_residual").policy)
    pretrained._FAST[policy] = _Distorted(pretrained._deterministic_forward(policy))
    pretrained._CHECKED.pop(policy, None)
    obs = np.zeros((8, policy.observation_space.shape[0]), dtype=np.float32)
    first = pretrained._predict_torch(policy, obs, True)
    assert pretrained._FAST[policy] is None  # SB3's own path from now on
    np.testing.assert_array_equal(pretrained._predict_torch(policy, obs, True), first)
    expected, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(first, expected)


def test_two_suites_rolled_out_together_give_each_suites_own_rows_and_traces() -> None:
    """The main job runs validation and test in one batch per controller and length: each suite's scored rows and
    step traces are those of the suite run alone, bit for bit (the suites share case and rig names)."""
    import math

    from experiments import compare

    specs = (compare.SuiteSpec("quick", include_agents=False), compare.SuiteSpec("quick", include_agents=False, seed=650_000))
    built = [s.build() for s in specs]
    entries = [e for e in built[0][1] if e.name in ("passive", "PI + fuzzy (paper)", "oracle")]
    together = compare.evaluate_suites([b[0] for b in built], entries, progress=False)
    for (cases, _), (rows, traces) in zip(built, together, strict=True):
        alone, alone_traces = compare.evaluate(cases, entries, progress=False)
        assert len(rows) == len(alone) == len(cases) * len(entries)
        for r, a in zip(rows, alone, strict=True):
            assert r.keys() == a.keys()
            assert all(r[k] == a[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(r[k])) for k in a)
        assert traces.keys() == alone_traces.keys() and traces
        for k, t in traces.items():
            np.testing.assert_array_equal(t.acc_error, alone_traces[k].acc_error)
    first, second = (r for r, _ in together)
    assert [r["rms_acc_error"] for r in first] != [r["rms_acc_error"] for r in second]  # two different suites
