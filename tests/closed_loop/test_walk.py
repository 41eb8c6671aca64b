"""The C core's binding (rabbit.walk): self-described layouts, clear errors, walkers in
threads, the research hook, the exported configuration, and the C core's location of an
impact in a tick (Walker.locate_impact)."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import walk_from

from rabbit import walk_config
from rabbit.gait import load_gait
from rabbit.knobs import knob_map
from rabbit.reachable import reachable_range
from rabbit.scenario import Demand, Scenario, load_scenario
from rabbit.sim.low_level import LowLevel
from rabbit.sim.options import HybridOptions
from rabbit.sim.orbit_start import post_impact_orbit_state
from rabbit.simulate import simulate
from rabbit.walk import Config, Core, ScenarioDriver, Walker, WalkError

pytestmark = requires_gcc


@pytest.fixture(scope="module")
def family():
    return load_gait("family")


@pytest.fixture(scope="module")
def core(family):
    return Core.of(family.library)


def _config(core, family, v=1.2, **kw):
    sc = Scenario(name="t", knobs=("pace",), demand=Demand(initial=v), **kw)
    knobs = knob_map(family, sc.high_level)
    reach = reachable_range(knobs, sc.knobs, sc.high_level)
    opts = HybridOptions(torque_limit=150.0, friction=0.7)
    return walk_config.scenario(core, sc, knobs, opts, reach)


def test_layouts_come_from_the_c_core(core):
    cfg, sample, step, scenario = core.layouts
    assert {"dt", "gains", "family_coeffs", "valid_range"} <= set(cfg.fields)
    assert cfg.fields["gains"].length == 16
    assert sample.fields["x"].length == 14 and core.sample_dtype.itemsize == sample.size
    assert {"t_impact", "average_speed", "saturated", "alpha1"} <= set(step.fields)
    assert {"demand_kind", "demand_changes", "dist_amplitude"} <= set(scenario.fields)
    assert not {"demand_kind", "dist_amplitude"} & set(cfg.fields)  # the scenario's, not the
    # controller's


def test_flags_counts_and_enums_are_typed_int(core):
    """No flag, count or enum of the configuration is a double; the dtype says so."""
    cfg = core.layouts[0]
    dtype = cfg.dtype()
    ints = {
        "M", "substeps", "reinit_u", "contact", "torque_filter", "record", "knob_map",
        "active",
        "failure_bits", "valid_knob", "family_n_chart", "family_n_segments", "high_level",
        "saturation_bisections", "feedback", "critic_enabled",
    }  # fmt: skip
    for name in ints:
        assert dtype[name].base == np.dtype(np.intc), name
    doubles = set(cfg.fields) - ints
    assert all(dtype[n].base == np.dtype(np.float64) for n in doubles)
    scen = core.layouts[3].dtype()
    for name in ("demand_kind", "demand_n_changes", "dist_first_step", "dist_n_steps"):
        assert scen[name].base == np.dtype(np.intc), name
    c = Config(core)
    assert c["M"] == 5 and isinstance(c["M"], int) and isinstance(c["dt"], float)
    with pytest.raises(ValueError, match="holds integers"):
        c["substeps"] = 1.5


def test_config_fields_are_named_and_checked(core):
    cfg = Config(core)
    assert cfg["dt"] == 1e-3 and cfg["torque_limit"] == 150.0
    with pytest.raises(KeyError, match="no field 'dtt'"):
        cfg["dtt"] = 1.0
    with pytest.raises(ValueError, match="holds 2 values"):
        cfg["torso_bounds"] = [1.0, 2.0, 3.0]


def test_bad_configuration_is_refused_with_its_reason(core, family):
    cfg = _config(core, family)
    cfg["dt"] = -1.0
    with pytest.raises(WalkError, match=r"dt must be in \[1e-6, 0.1\] s"):
        Walker(family.library, cfg)
    cfg = _config(core, family)
    cfg["M"] = 4
    with pytest.raises(WalkError, match="no generated functions for M = 4"):
        Walker(family.library, cfg)


def test_bad_scenario_is_refused_with_its_reason(core, family):
    cfg = _config(core, family)
    cfg.driver["demand_n_changes"] = 65
    with pytest.raises(WalkError, match="demand_n_changes must be in 0..RABBIT_WALK_CHANGES_MAX"):
        Walker(family.library, cfg)


def test_the_observer_converges_to_a_constant_disturbance_at_its_rate(core, family):
    """A constant joint disturbance from the first tick: the momentum observer's estimate
    (samples' dhat) follows tau (1 - (1 - K_O dt)^k), k ticks after its start, within 1 %
    of |tau|, and is reset
    at the impact; off (K_O = 0), dhat stays 0."""
    K, dt = 50.0, 1e-3
    tau = np.array([8.0, -5.0, 6.0, 3.0])
    cfg = _config(core, family, v=1.0)
    cfg.driver = None
    cfg["observer_gain"] = K
    w = Walker(family.library, cfg)
    w.set_demand(1.0)
    w.set_disturbance(tau)
    s = w.run(2).samples
    dhat = np.asarray(s["dhat"]).reshape(-1, 4)
    first = np.asarray(s["step"]) == 0
    k = np.arange(first.sum())
    expect = tau * (1.0 - (1.0 - K * dt) ** k)[:, None]
    err = np.abs(dhat[first] - expect).max(axis=1)
    assert err.max() < 0.01 * np.abs(tau).max(), err.max()  # measured: 0.16 %
    assert np.abs(dhat[first][-50:] - tau).max() < 1e-3 * np.abs(tau).max()
    second = np.flatnonzero(np.asarray(s["step"]) == 1)
    assert np.all(dhat[second[0]] == 0.0)  # reset at the impact
    cfg["observer_gain"] = 0.0
    w = Walker(family.library, cfg)
    w.set_demand(1.0)
    w.set_disturbance(tau)
    assert np.all(np.asarray(w.run(1).samples["dhat"]) == 0.0)


def test_the_demand_is_a_live_input(core, family):
    """Without the scenario driver the walker holds its start speed; the same schedule set
    tick by tick from Python through set_demand walks exactly as the C scenario driver."""
    cfg = _config(core, family, v=1.2)
    driven = Walker(family.library, cfg).run(4)
    held = _config(core, family, v=1.2)
    held.driver = None
    out = Walker(family.library, held).run(4)
    assert len(set(out.steps["v_desired"])) == 1 and out.steps["v_desired"][0] != 1.2
    live = Walker(family.library, held)
    live.set_demand(1.2)
    by_hand = live.run(4, on_tick=lambda w: w.set_demand(1.2))
    assert by_hand.steps.tobytes() == driven.steps.tobytes()
    assert not np.array_equal(out.steps["pace"], driven.steps["pace"])


def test_walkers_in_threads_equal_serial_runs(core, family):
    """Each walker owns its struct and work arrays; ctypes releases the GIL in the C run."""
    speeds = (0.8, 1.2, 1.5, 1.0)

    def walk(v):
        out = Walker(family.library, _config(core, family, v)).run(6)
        return out.steps.copy(), out.samples.copy()

    serial = [walk(v) for v in speeds]
    results = [None] * len(speeds)

    def job(i):
        results[i] = walk(speeds[i])

    threads = [threading.Thread(target=job, args=(i,)) for i in range(len(speeds))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for (s_steps, s_samples), (t_steps, t_samples) in zip(serial, results, strict=True):
        assert s_steps.tobytes() == t_steps.tobytes()
        assert s_samples.tobytes() == t_samples.tobytes()
    assert serial[0][0]["average_speed"][-1] != serial[1][0]["average_speed"][-1]


def test_research_hook_replaces_the_high_level(tmp_path):
    """A Python high level every update period: here it holds the start gait and pushes
    nothing; the robot walks the start gait's speed and the hook ran once per 10 ms."""
    calls = []

    def hold(tick, cmd):
        calls.append(tick.t)
        cmd.dbeta[...] = 0.0

    sc = load_scenario("paper-step")
    summary = simulate(sc, steps=4, progress=False, figures=False, high_level=hold)
    assert not summary["fell"]
    t = np.array(calls)
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-12)
    assert len(calls) == pytest.approx(summary["simulated_time"] / 0.01, abs=1.5)
    seg = summary["segments"][0]
    assert seg["settled_speed"] == pytest.approx(1.0, abs=2e-3)


def test_exported_configuration_reads_back_exactly(core, family, tmp_path):
    cfg = _config(core, family)
    text = walk_config.export_text(cfg, ["test"])
    back, driver = Config(core), ScenarioDriver(core)
    for line in text.splitlines():
        if line.startswith("#"):
            continue
        name, *values = line.split()
        target = back if name in back.layout.fields else driver
        target[name] = [float(v) for v in values]
    assert back.tobytes() == cfg.tobytes()
    assert driver.tobytes() == cfg.driver.tobytes()


def _on_orbit(lib, beta, n_steps=1, **options):
    sim = LowLevel(3, HybridOptions(**options), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    return sim, walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=n_steps)


def test_walker_locates_the_impact_in_a_tick_to_1e_9(lib, beta):
    """Walker.locate_impact (the C core's Brent's method on the swing foot's height over the
    RK4 map of s in (0, dt]) from the last tick before an impact: the root is the run's impact
    time, it brackets a sign change of the foot height within 1e-9 s, and the same substep h
    on two tick grids gives the same impact time to 1e-9 s."""
    sim, res = _on_orbit(lib, beta, substeps=4)
    tr = res.trajectory
    k = len(tr.t) - 2  # the last tick before the impact sample
    t_k, x_k = tr.t[k], tr.x[k]
    zero, dt = np.zeros_like(beta), sim.options.dt

    def height(s):
        return float(sim.integrate(x_k, beta, zero, np.zeros(4), s)[2].foot_p[1])

    g0, g1 = float(sim.monitor(x_k, beta).foot_p[1]), height(dt)
    assert g0 > 0.0 > g1
    cfg = walk_config.external(Core.of(lib), 3, sim.options, beta, None)
    walker = Walker(lib, cfg, x0=x_k)
    walker.command(beta, zero, np.zeros(4))
    s = walker.locate_impact(x_k, dt, g0, g1)
    assert t_k + s == pytest.approx(res.steps[0].t_impact, abs=1e-12)
    assert height(s - 1e-9) > 0.0 > height(s + 1e-9)
    _, other_grid = _on_orbit(lib, beta, dt=5e-4, substeps=2)
    assert abs(other_grid.steps[0].t_impact - res.steps[0].t_impact) < 1e-9
