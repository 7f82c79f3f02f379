"""The disturbance.* keys from their definitions: noise statistics (mean, variance, whiteness, the
band-limited process's correlation), where each disturbance enters the right-hand side, the
saturation bound along whole runs, the SNR's standard deviation, per-seed parameter factors, the
draws' determinism, kernel = reference bit for bit, and one-line errors."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from lbexp.api import compose, simulate
from lbexp.cli import app
from lbexp.config.plant import plant_of
from lbexp.config.schema import DisturbanceConfig
from lbexp.core import closed_loop, disturbance, problem
from lbexp.core.compiled import host

R = CliRunner()
SHORT = ["horizon=0.3", "solver.dt=1e-3", "dropout.period=0.05", "dropout.until=0.2", "gains.gamma_switch=[0.1]",
         "metrics.transient_end=0.1", "network.depth=3", "network.width=6", "offtraj.points=0", "record.interval=1e-3"]
ARM = ["plant=two_link", "gains.alpha=5", "gains.ke=5", "gains.ks=0.5"]
LONG = ["horizon=20", "solver.dt=1e-3"]     # 20,000 draws a component for the statistics


def _problem(over):
    cfg = compose(SHORT + over)
    return problem.build(cfg, plant_of(cfg))


def test_white_increments_and_measurement_noise_have_their_moments_and_are_white():
    p = _problem(LONG + ["disturbance.kind=white", "disturbance.amplitude=0.4", "disturbance.noise_std=0.05"])
    w, v = p.noise[:-1, disturbance.PROCESS, :], p.noise[:-1, disturbance.MEASURE, :]
    N, dt = w.shape[0], 1e-3
    assert p.noise.shape == (p.n_steps + 1, 2, 3) and p.noisy
    for z, std in ((w, 0.4 * math.sqrt(dt)), (v, 0.05)):
        se = std / math.sqrt(N)
        assert np.all(np.abs(z.mean(axis=0)) < 4 * se)                     # mean 0
        assert np.all(np.abs(z.var(axis=0) / std ** 2 - 1) < 4 * math.sqrt(2 / N))   # variance std^2
        lag1 = [np.corrcoef(z[1:, i], z[:-1, i])[0, 1] for i in range(3)]
        assert np.all(np.abs(lag1) < 4 / math.sqrt(N))                    # white: no lag-1 correlation
    # a new draw every step and component, and independent streams
    assert len(np.unique(w)) == w.size and abs(np.corrcoef(w[:, 0], v[:, 0])[0, 1]) < 4 / math.sqrt(N)


def test_band_limited_noise_is_the_stationary_ornstein_uhlenbeck_process():
    p = _problem(LONG + ["disturbance.kind=band", "disturbance.amplitude=0.7", "disturbance.frequency=2"])
    d = p.noise[:, disturbance.PROCESS, 0]
    a = math.exp(-2 * math.pi * 2 * 1e-3)
    # correlation time 1 / (2 pi f) = 80 ms: 20 s hold about 250 independent stretches
    assert abs(d.std() / 0.7 - 1) < 0.15
    assert abs(np.corrcoef(d[1:], d[:-1])[0, 1] - a) < 2e-3
    innov = d[1:] - a * d[:-1]                      # the innovations are white with std A sqrt(1 - a^2)
    assert abs(innov.std() / (0.7 * math.sqrt(1 - a * a)) - 1) < 0.03
    assert abs(np.corrcoef(innov[1:], innov[:-1])[0, 1]) < 4 / math.sqrt(len(innov))
    assert not p.noisy and np.all(p.noise[:, disturbance.MEASURE] == 0)


def test_the_band_process_starts_stationary_and_each_seed_draws_its_own():
    """The first value of the band process is drawn from its stationary law N(0, A^2) (over seeds),
    not 0; a seed gives its own path; the process is the recursion z_k+1 = a z_k + A sqrt(1 - a^2) xi."""
    from lbexp.api import edit
    cfg = compose(SHORT + ["disturbance.kind=band", "disturbance.amplitude=0.7", "disturbance.frequency=2"])
    plant = plant_of(cfg)

    def path(seed):             # composed once: a seed touches nothing Hydra resolves
        return problem.build(edit(cfg, {"seed": seed}), plant).noise[:, disturbance.PROCESS, 0]
    firsts = np.array([path(s)[0] for s in range(200)])
    assert abs(firsts.std() / 0.7 - 1) < 0.15 and abs(firsts.mean()) < 0.2
    a, b = path(1), path(2)
    assert not np.array_equal(a, b)
    rng = np.random.default_rng(9)
    out = disturbance.table(DisturbanceConfig(kind="band", amplitude=0.7, frequency=2.0), 3, 3, 50, 1e-3, np.zeros(3),
                            np.random.default_rng(4), rng)
    ref, xi_rng = np.empty((50, 3)), np.random.default_rng(4)
    xi = xi_rng.standard_normal((50, 3))
    z = 0.7 * xi_rng.standard_normal(3)
    a_ = math.exp(-2 * math.pi * 2 * 1e-3)
    for k in range(50):
        ref[k] = z
        z = a_ * z + 0.7 * math.sqrt(1 - a_ * a_) * xi[k]
    assert np.array_equal(out[:, disturbance.PROCESS], ref)


@pytest.mark.parametrize("kind, expect", [("constant", lambda t: 0.5), ("step", lambda t: 0.5 if t >= 0.2 else 0.0),
                                          ("sine", lambda t: 0.5 * math.sin(2 * math.pi * 3 * t))])
def test_a_deterministic_disturbance_enters_where_u_does(kind, expect):
    for plant in ([], ARM):
        over = plant + [f"disturbance.kind={kind}", "disturbance.amplitude=0.5",
                        {"constant": [], "step": ["disturbance.start=0.2"], "sine": ["disturbance.frequency=3"]}[kind]]
        over = [o for item in over for o in ([item] if isinstance(item, str) else item)]
        p, p0 = _problem(over), _problem(plant)
        x = np.random.default_rng(2).uniform(-1, 1, p.plant.n)
        for t in (0.1, 0.25, 0.37):
            dx, *_ = closed_loop.evaluate(p, t, x, p.theta0, p.masks[0], 10.0)
            dx0, *_ = closed_loop.evaluate(p0, t, x, p0.theta0, p0.masks[0], 10.0)
            d = np.full(p.plant.m, expect(t))
            if p.plant.order == 1:                  # x_dot = f + u + d
                np.testing.assert_allclose(dx - dx0, d, rtol=1e-12, atol=1e-13)
            else:                                   # M q_ddot = tau + d: q_dot unchanged, q_ddot moves by M^-1 d
                acc = np.empty(2)
                p.plant.mass_inv(x, d, acc)
                assert np.array_equal(dx[:2], dx0[:2])
                np.testing.assert_allclose(dx[2:] - dx0[2:], acc, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("plant", [[], ARM], ids=["paper", "two_link"])
def test_saturation_is_never_exceeded_along_a_run(plant):
    res = simulate(compose(SHORT + plant + ["disturbance.u_max=2.5"]))
    u = res.trajectories[[c for c in res.trajectories.columns if c[0] == "u" and c[1:].isdigit()]].to_numpy()
    assert res.metrics["status"] == "ok" and np.max(np.abs(u)) <= 2.5
    assert res.metrics["u_max"] == 2.5                     # it binds: the unsaturated law asks for more
    free = simulate(compose(SHORT + plant)).metrics["u_max"]
    assert free > 2.5


def test_measurement_noise_by_snr_and_what_the_controller_sees():
    p = _problem(["disturbance.noise_snr_db=20"])
    ts = np.arange(p.n_steps + 1) * p.dt
    X = np.array([_xd(p, t) for t in ts])
    want = np.sqrt(np.mean(X * X, axis=0)) / 10.0
    got = p.noise[:, disturbance.MEASURE, :].std(axis=0)
    np.testing.assert_allclose(got, want, rtol=0.15)                       # 301 draws: a 4 % standard error
    # e is the true error; the network and the law see x + v
    x, t = np.array([0.4, -0.3, 0.9]), 0.12
    k = 120
    dx, _, e, f, ph, u, _ = closed_loop.evaluate(p, t, x, p.theta0, p.masks[0], 10.0, p.noise[k])
    assert np.array_equal(e, x - _xd(p, t))
    q = _problem([])
    y = x + p.noise[k, disturbance.MEASURE]
    _, _, _, _, ph_y, u_y, _ = closed_loop.evaluate(q, t, y, p.theta0, p.masks[0], 10.0)
    assert np.array_equal(ph, ph_y) and np.array_equal(u, u_y)


def _xd(p, t):
    out = np.empty(p.plant.n)
    p.plant.xd(t, out)
    return out


def test_parameter_factors_are_drawn_per_seed_within_the_share_and_the_controller_keeps_the_nominal_model():
    nominal = np.array(plant_of(compose(SHORT + ARM)).nominal)
    prms = [_problem(ARM + ["disturbance.uncertainty=0.2", f"seed={s}"]).prm for s in range(20)]
    ratio = np.array(prms) / nominal
    assert np.all((ratio >= 0.8) & (ratio <= 1.2)) and len({tuple(r) for r in ratio}) == 20
    assert np.array_equal(_problem(ARM + ["disturbance.uncertainty=0.2", "seed=3"]).prm, prms[3])
    p = _problem(ARM + ["disturbance.uncertainty=0.2"])
    x = np.array([0.3, -0.5, 0.2, 0.1])
    dx, _, _, f, _, u, _ = closed_loop.evaluate(p, 0.2, x, p.theta0, p.masks[0], 10.0)
    ftrue, acc = np.empty(4), np.empty(2)
    p.plant.f_with(x, p.prm, ftrue)
    p.plant.mass_inv_with(x, p.prm, u, acc)
    assert np.array_equal(f, ftrue[2:]) and np.array_equal(dx[2:], ftrue[2:] + acc)


CASES = [["disturbance.kind=white", "disturbance.amplitude=0.3", "disturbance.noise_std=0.01", "disturbance.u_max=4"],
         ["disturbance.kind=band", "disturbance.amplitude=0.3", "disturbance.frequency=5", "disturbance.noise_snr_db=30"],
         ["disturbance.kind=sine", "disturbance.amplitude=1", "disturbance.frequency=2"]]


@pytest.mark.parametrize("plant", [[], ARM], ids=["paper", "two_link"])
@pytest.mark.parametrize("case", range(len(CASES)))
def test_kernel_equals_reference_bit_for_bit_under_disturbance(plant, case):
    p = _problem(plant + CASES[case] + (["disturbance.uncertainty=0.2"] if plant else []))
    a, b = host.simulate(p), closed_loop.simulate(p)
    assert a.status == b.status == 0
    for field in ("traj", "sums", "theta_final", "x_final"):
        assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True), field


def test_the_same_seed_gives_the_same_bits_whatever_the_batching_and_workers(tmp_path):
    # the host's lanes (the batched loop the rest of the suite compiles): 2 B seeds make two batches,
    # run by two workers, against the same seeds one by one in one worker
    from lbexp.core.compiled import target
    from lbexp.store import Store
    B = target.host_lanes()
    over = SHORT + CASES[0] + [f"seed=range(0,{2 * B})"]
    tables = {}
    for name, extra, want in (("b1", ["solver.batch=1", "runner.workers=1"], 1), ("bB", ["runner.workers=2"], B)):
        r = R.invoke(app, ["run", "-m", *over, *extra, "--store", str(tmp_path / name), "-q"])
        assert r.exit_code == 0, r.output
        st = Store(tmp_path / name)
        tables[name] = {rid: st.trajectory(rid) for rid in st.summary()["run_id"]}
        assert set(st.summary()["batch"]) == {want}                      # each really ran as asked
    assert tables["b1"].keys() == tables["bB"].keys() and len(tables["b1"]) == 2 * B    # batching is not hashed
    for rid, tr in tables["b1"].items():
        assert np.array_equal(tr.to_numpy(), tables["bB"][rid].to_numpy(), equal_nan=True)
    # and the disturbance is in the run id: the undisturbed runs are other runs
    r = R.invoke(app, ["run", *SHORT, "--store", str(tmp_path / "b1"), "-q"])
    assert r.exit_code == 0
    assert len(Store(tmp_path / "b1").summary()) == 2 * B + 1


@pytest.mark.parametrize("args, key", [
    (["disturbance.kind=gust"], "disturbance.kind"),
    (["disturbance.kind=sine", "disturbance.amplitude=0"], "disturbance.amplitude"),
    (["disturbance.kind=white", "disturbance.amplitude=0"], "disturbance.amplitude"),
    (["disturbance.kind=step", "disturbance.amplitude=1", "disturbance.start=10"], "disturbance.start"),
    (["disturbance.kind=sine", "disturbance.amplitude=1", "disturbance.start=1"], "disturbance.start"),
    (["disturbance.kind=constant", "disturbance.amplitude=1", "disturbance.frequency=2"], "disturbance.frequency"),
    (["disturbance.kind=white", "disturbance.amplitude=1", "disturbance.frequency=2"], "disturbance.frequency"),
    (["disturbance.kind=sine", "disturbance.amplitude=1", "disturbance.frequency=1e4", "solver.dt=1e-4"],
     "disturbance.frequency"),
    (["disturbance.kind=sine", "disturbance.amplitude=1", "disturbance.frequency=1e308"], "disturbance.frequency"),
    (["disturbance.noise_snr_db=7000"], "disturbance.noise_snr_db"),
    (["disturbance.noise_snr_db=7000", "projection.theta_bar=1000"], "disturbance.noise_snr_db"),
    (["disturbance.noise_snr_db=-7000"], "disturbance.noise_snr_db"),
    (["disturbance.noise_snr_db=314"], "disturbance.noise_snr_db"),
    (["network.init=authors", "network.init_file=tests/golden/x.npz"], "network.init"),
    (["disturbance.kind=white", "disturbance.amplitude=-1"], "disturbance.amplitude"),
    (["disturbance.kind=sine", "disturbance.amplitude=1", "disturbance.frequency=0"], "disturbance.frequency"),
    (["disturbance.kind=band", "disturbance.amplitude=1", "disturbance.frequency=1e4"], "disturbance.frequency"),
    (["disturbance.noise_std=0.1", "disturbance.noise_snr_db=20"], "disturbance.noise_snr_db"),
    (["disturbance.noise_std=-0.1"], "disturbance.noise_std"),
    (["disturbance.u_max=0"], "disturbance.u_max"),
    (["disturbance.uncertainty=0.1"], "disturbance.uncertainty"),
    (ARM + ["disturbance.uncertainty=1.5"], "disturbance.uncertainty"),
    (["disturbance.start=-1", "disturbance.kind=step", "disturbance.amplitude=1"], "disturbance.start"),
])
def test_a_bad_disturbance_setting_is_one_line_naming_the_key_and_writes_nothing(tmp_path, args, key):
    r = R.invoke(app, ["run", *args, "--store", str(tmp_path / "runs")])
    assert r.exit_code == 2 and r.output.startswith(f"error: {key}: ") and r.output.count("\n") == 1, r.output
    assert not (tmp_path / "runs").exists()


def test_values_just_inside_the_bounds_are_accepted():
    compose(SHORT + ["disturbance.noise_snr_db=313", "disturbance.kind=step", "disturbance.amplitude=1",
                     "disturbance.start=0.29"])
    compose(SHORT + ["disturbance.noise_snr_db=-313", "disturbance.kind=sine", "disturbance.amplitude=1",
                     f"disturbance.frequency={1 / (2 * math.pi * 1e-3)!r}"])


def test_kind_none_resets_the_keys_it_leaves_idle_so_one_grid_holds_both():
    """disturbance.kind=none with an amplitude, start and frequency is the undisturbed run: the
    same config, the same run id (the keys change nothing under kind none)."""
    from lbexp.record.identity import run_id
    plain = compose(SHORT)
    idle = compose(SHORT + ["disturbance.amplitude=0.5", "disturbance.start=0.1", "disturbance.frequency=3"])
    assert idle == plain and run_id(idle) == run_id(plain)
    assert compose(SHORT + ["disturbance.kind=sine", "disturbance.amplitude=0.5"]).disturbance.amplitude == 0.5
    from lbexp.config.sweep import expand
    jobs = expand(SHORT + ["disturbance.kind=none,sine", "disturbance.amplitude=0.5"])
    assert [c.disturbance.amplitude for c, _ in jobs] == [0.0, 0.5]
    assert run_id(jobs[0][0]) == run_id(plain)


def test_the_disturbance_experiment_is_one_grid_and_composes_under_cfg(tmp_path):
    from lbexp.config.sweep import expand
    jobs = expand(["experiment=ablate_disturbance", "seed=0", "horizon=6"])
    kinds = sorted({c.disturbance.kind for c, _ in jobs})
    assert kinds == sorted(disturbance.KINDS) and len(jobs) == 2 * len(disturbance.KINDS)
    r = R.invoke(app, ["run", "--cfg", "experiment=ablate_disturbance", "--store", str(tmp_path / "runs")])
    assert r.exit_code == 0 and "study: ablate_disturbance" in r.output, r.output
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("case", range(len(CASES)))
def test_each_lane_of_a_disturbed_batch_is_its_single_seed_run(case):
    from lbexp.core.compiled import target
    ps = [_problem(CASES[case] + [f"seed={s}"]) for s in (0, 1)]
    assert not np.array_equal(ps[0].noise, ps[1].noise) or CASES[case][0].endswith("sine")
    # the host's lanes, so that the suite compiles one batched loop; lanes past 2 carry copies
    for p, lane in zip(ps, host.simulate_batch(ps, target.host_lanes())):
        one = host.simulate(p)
        for field in ("traj", "sums", "theta_final", "x_final", "snap"):
            assert np.array_equal(getattr(lane, field), getattr(one, field), equal_nan=True), field
        assert (lane.status, lane.e_final, lane.max_abs_u) == (one.status, one.e_final, one.max_abs_u)
