"""AFG sampling distribution (eqs. 14-16)."""
import numpy as np
from scipy import stats

from cdpr_model.poses import tilt_of, yaw_of
from cdpr_planner import PlannerConfig, make_sampler

LO = np.zeros(3)
HI = np.array([3.67, 4.24, 2.76])
GOAL = np.array([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])


def _sampler(seed=0, **cfg):
    return make_sampler(LO, HI, GOAL, PlannerConfig(**cfg), np.random.default_rng(seed))


def test_goal_bias_frequency():
    s = _sampler(goal_bias=0.7)
    _, centres, to_goal = s.draw_with_centres(20000)
    # binomial: 0.7 ± 4.5 σ
    sigma = np.sqrt(0.7 * 0.3 / 20000)
    assert abs(to_goal.mean() - 0.7) < 4.5 * sigma
    assert np.allclose(centres[to_goal], GOAL)


def test_distance_follows_inverse_density():
    s = _sampler(seed=3)
    poses, centres, _ = s.draw_with_centres(5000)
    d = np.linalg.norm(poses[:, :3] - centres[:, :3], axis=1)
    d_min, d_max = 0.05, float(np.max(HI - LO))     # D_max defaults to the largest extent
    assert d.min() >= d_min - 1e-12 and d.max() <= d_max + 1e-12
    # P(D) ∝ 1/D on [D_min, D_max]  <=>  CDF = ln(D/D_min) / ln(D_max/D_min)
    cdf = lambda x: np.log(np.clip(x, d_min, d_max) / d_min) / np.log(d_max / d_min)
    assert stats.kstest(d, cdf).pvalue > 1e-3
    # and a uniform law on [D_min, D_max] is clearly rejected (the test has power)
    assert stats.kstest(d, stats.uniform(d_min, d_max - d_min).cdf).pvalue < 1e-6


def test_paper_direction_law_and_sphere_option():
    for mode in ("paper", "sphere"):
        s = _sampler(seed=4, direction_mode=mode)
        u = s.directions(20000)
        assert np.allclose(np.linalg.norm(u, axis=1), 1.0)
        # uniform on the sphere <=> z uniform on [-1, 1] (Archimedes); ψ ~ U(0, 2π) is not
        p = stats.kstest(u[:, 2], stats.uniform(-1, 2).cdf).pvalue
        assert (p > 1e-3) if mode == "sphere" else (p < 1e-6)


def test_orientation_rule_is_a_partial_yaw_turn():
    s = _sampler(seed=5)
    poses, centres, _ = s.draw_with_centres(4000)
    assert np.all(tilt_of(poses) < 1e-9)                      # rotation about z only
    dyaw = np.angle(np.exp(1j * (yaw_of(poses) - yaw_of(centres))))
    assert np.all(np.abs(dyaw) <= np.pi + 1e-9)
    # λ_r·wrap(Ω_r) with λ_r ~ U(0,1), wrap(Ω_r) ~ U(-π, π): E|Δβ| = π/4
    assert abs(np.mean(np.abs(dyaw)) - np.pi / 4) < 0.05


def test_uniform_sampler_covers_the_frame():
    s = _sampler(seed=6, sampler="uniform", uniform_goal_bias=0.0)
    p = s.draw(5000)
    assert np.all((p[:, :3] >= LO) & (p[:, :3] <= HI))
    p = p[~np.all(p == GOAL, axis=1)]
    for k in range(3):
        assert stats.kstest(p[:, k], stats.uniform(LO[k], HI[k] - LO[k]).cdf).pvalue > 1e-3


def test_same_seed_same_samples():
    a = _sampler(seed=11).draw(50)
    b = _sampler(seed=11).draw(50)
    c = _sampler(seed=12).draw(50)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
