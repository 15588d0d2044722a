"""The sensor block (fahvctl.sim.sensors) and the contract "the controller sees only y"."""

import math

import numpy as np
import pytest

from fahvctl.errors import InputError
from fahvctl.model.signals import X_ETA1, X_H, X_V
from fahvctl.sim import sensors as S
from fahvctl.sim.controllers import Controller, controller_function
from fahvctl.sim.engine import simulate, simulate_many
from fahvctl.sim.references import prefilter_reference
from fahvctl.sim.signals import STATUS_CONTROLLER_NOT_FINITE

MASK = (1 << 64) - 1


def _mix_reference(z):
    """SplitMix64 in plain Python integers (the independent formulation)."""
    z = (z + 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _normal_reference(seed, channel, index):
    key = _mix_reference(_mix_reference(_mix_reference(seed) ^ channel) ^ index)
    h1 = _mix_reference(key)
    h2 = _mix_reference(h1)
    u1 = ((h1 >> 11) + 0.5) * 2.0**-53
    u2 = ((h2 >> 11) + 0.5) * 2.0**-53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def test_counter_normal_matches_a_plain_python_formulation():
    # oracle: the same hash in Python's exact integers; equal to the last bits of the libm calls
    for seed, channel, index in [(0, 0, 0), (1, 2, 3), (2**52, 12, 10**9), (77, 4, 123456)]:
        assert S.counter_normal(seed, channel, index) == pytest.approx(
            _normal_reference(seed, channel, index), rel=1e-14, abs=1e-14
        )


def test_counter_normal_is_standard_normal_and_decorrelated():
    z = np.array([S.counter_normal(5, 1, k) for k in range(40_000)])
    w = np.array([S.counter_normal(5, 2, k) for k in range(40_000)])
    # oracle: N(0, 1) sample moments; 5 standard errors (1/sqrt(n) = 0.005) of slack
    assert abs(z.mean()) < 0.025 and abs(z.std() - 1.0) < 0.025
    assert abs(np.corrcoef(z, w)[0, 1]) < 0.025  # channels independent
    assert abs(np.corrcoef(z[1:], z[:-1])[0, 1]) < 0.025  # white in the sample index


def _reference_sensor(xs, channel: S.SensorChannel, every: int, seed: int, i: int):
    """Independent formulation: the pipeline of the module docstring, vectorized."""
    n = xs.shape[0]
    delayed = np.array([xs[max(k - channel.delay, 0), i] for k in range(n)])
    out = np.empty(n)
    held = None
    for k in range(n):
        if k % every == 0:
            v = delayed[k] + channel.bias
            if channel.noise_std:
                v += channel.noise_std * _normal_reference(seed, i, k)
            if channel.quantum:
                v = channel.quantum * math.floor(v / channel.quantum + 0.5)
            held = v
        out[k] = held
    return out


def test_sense_delay_hold_bias_noise_quantization():
    rng = np.random.default_rng(0)
    xs = np.cumsum(rng.normal(size=(60, 13)), axis=0)
    chans = {
        "V": S.SensorChannel(delay=3, bias=0.25),
        "gamma": S.SensorChannel(rate=250.0),  # every 4 samples at 1 kHz
        "h": S.SensorChannel(noise_std=0.5, quantum=0.125, delay=2, rate=500.0),
        "Q": S.SensorChannel(),
    }
    sens = S.Sensors(channels=chans, seed=11)
    table = sens.table(1e-3)
    memory = np.full(S.memory_shape(table), 123.0)  # its content at k = 0 must not matter
    ys = np.empty_like(xs)
    for k in range(xs.shape[0]):
        S.sense(k, xs[k].copy(), table, memory, ys[k])
    for name, chan in chans.items():
        i = S.MEASURABLE.index(name)
        expected = _reference_sensor(xs, chan, chan.every(1e-3), 11, i)
        np.testing.assert_allclose(ys[:, i], expected, rtol=0, atol=1e-12)
    unmeasured = [i for i, n in enumerate(S.MEASURABLE) if n not in chans]
    assert np.isnan(ys[:, unmeasured]).all()


def test_ideal_sensors_copy_bits():
    x = np.array([7846.4, -0.0, 85000.0, 0.02, 1e-300, *range(8)], dtype=float)
    table = S.ideal_sensors().table(1e-3)
    y = np.empty(13)
    S.sense(0, x, table, np.zeros(S.memory_shape(table)), y)
    assert y.tobytes() == x.tobytes()  # bit for bit, signed zero included


def test_rate_must_divide_the_controller_rate():
    with pytest.raises(ValueError, match="whole number"):
        S.SensorChannel(rate=300.0).every(1e-3)
    with pytest.raises(ValueError):
        S.SensorChannel(delay=1.5)
    with pytest.raises(ValueError):
        S.Sensors(channels={"Vee": S.SensorChannel()})


# --- the contract: the controller sees the sensors' y, never the true state -----------------


def _probe(t, z, y, r, p, dz, out):
    out[0] = p[0]
    out[1] = p[1]
    out[2] = y[X_V]
    out[3] = y[X_H]


def _probe_eta(t, z, y, r, p, dz, out):
    out[0] = p[0] + 0.0 * y[X_ETA1]  # uses an elastic state, which flight sensors do not give
    out[1] = p[1]


_PROBE_COMPILED = controller_function(_probe)
_PROBE_ETA_COMPILED = controller_function(_probe_eta)


@pytest.fixture(scope="module")
def trim_point():
    from fahvctl import trim

    return trim(7846.4, 85000.0)


def _controller(tp, update, diagnostics=("y_V", "y_h")):
    return Controller(
        name="probe",
        update=update,
        params=np.array(tp.inputs),
        z0=np.zeros(0),
        state_names=(),
        diagnostic_names=diagnostics,
    )


def _run(tp, ctrl, sensors, t_final=0.05):
    ref = prefilter_reference(tp.velocity, tp.altitude, delta_velocity=0.0)
    return simulate(tp.params, ctrl, ref, x0=tp, t_final=t_final, record_every=1, sensors=sensors)


@pytest.mark.parametrize("update", [_PROBE_COMPILED, _probe], ids=["compiled", "python"])
def test_controller_sees_the_sensors_not_the_state(trim_point, update):
    sensors = S.Sensors(
        channels={"V": S.SensorChannel(bias=2.5), "h": S.SensorChannel(noise_std=3.0)}, seed=4
    )
    res = _run(trim_point, _controller(trim_point, update), sensors)
    assert res.success, res.message
    # oracle: the bias is exact; the noise is the counter-based generator's at each sample
    np.testing.assert_allclose(res["y_V"] - res["V"], 2.5, rtol=0, atol=1e-9)
    k = np.rint(res.time / 1e-3).astype(int)
    noise = np.array([3.0 * S.counter_normal(4, X_H, int(j)) for j in k])
    np.testing.assert_allclose(res["y_h"] - res["h"], noise, rtol=0, atol=1e-8)
    assert np.abs(res["y_h"] - res["h"]).max() > 1.0  # a controller given x would see 0


def test_ideal_sensors_give_the_true_state(trim_point):
    res = _run(trim_point, _controller(trim_point, _PROBE_COMPILED), None)
    assert np.array_equal(res["y_V"], res["V"]) and np.array_equal(res["y_h"], res["h"])


@pytest.mark.parametrize("update", [_PROBE_ETA_COMPILED, _probe_eta], ids=["compiled", "python"])
def test_using_an_unmeasured_state_stops_the_run(trim_point, update):
    res = _run(trim_point, _controller(trim_point, update, ()), S.flight_sensors())
    assert not res.success
    assert res.status == STATUS_CONTROLLER_NOT_FINITE and res.final_time == 0.0


def test_noise_is_the_same_in_threads_and_in_series(trim_point):
    ctrl = _controller(trim_point, _PROBE_COMPILED)
    ref = prefilter_reference(trim_point.velocity, trim_point.altitude, delta_velocity=0.0)
    configs = [
        dict(
            plant_params=trim_point.params,
            controller=ctrl,
            reference=ref,
            x0=trim_point,
            t_final=0.02,
            record_every=1,
            sensors=S.flight_sensors(seed=seed),
        )
        for seed in (1, 2, 1)
    ]
    threaded = simulate_many(configs, max_workers=2, backend="threads", progress=False)
    serial = [simulate(**c) for c in configs]
    for a, b in zip(threaded, serial, strict=True):
        assert np.array_equal(a.diagnostics, b.diagnostics)
    assert np.array_equal(threaded[0].diagnostics, threaded[2].diagnostics)  # same seed
    assert not np.array_equal(threaded[0].diagnostics, threaded[1].diagnostics)


# --- the [sensors] table -----------------------------------------------------------------------

_SCENARIO = """
[meta]
name = "s"
[maneuver]
model = "flexible"
velocity = 7710.0
altitude = 85000.0
delta_velocity = 100.0
delta_altitude = 1000.0
omega = 0.06
zeta = 0.95
t_final = 1.0
"""


def _scenario(tmp_path, sensors_text):
    from fahvctl.studies.scenarios import load_scenario

    path = tmp_path / "s.toml"
    path.write_text(_SCENARIO + sensors_text)
    return load_scenario(path)


def test_scenario_sensors_table(tmp_path):
    s = _scenario(
        tmp_path,
        '[sensors]\npreset = "flight"\nseed = 9\n[sensors.h]\nrate = 100.0\ndelay = 2\n',
    )
    assert s.sensors.seed == 9
    assert s.sensors.channels["h"].rate == 100.0 and s.sensors.channels["h"].delay == 2
    assert s.sensors.channels["h"].noise_std == S.FLIGHT_NOISE["h"]  # kept from the preset
    assert "eta1" not in s.sensors.measured
    assert _scenario(tmp_path, "").sensors is None


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[sensors]\n[sensors.Vee]\nbias = 1.0\n", "sensors.Vee"),
        ("[sensors]\n[sensors.V]\ndelay = 1.5\n", "sensors.V.delay"),
        ("[sensors]\n[sensors.V]\nnoise_std = -1.0\n", "sensors.V.noise_std"),
        ("[sensors]\n[sensors.V]\nrate = 300.0\n", "sensors"),
        ('[sensors]\npreset = "perfect"\n', "sensors.preset"),
        ("[sensors]\nseed = -1\n", "sensors.seed"),
    ],
)
def test_bad_sensors_table_names_file_and_key(tmp_path, text, key):
    with pytest.raises(InputError) as info:
        _scenario(tmp_path, text)
    message = str(info.value)
    assert "s.toml" in message and key in message


def test_load_sensors_names(tmp_path):
    assert S.load_sensors("ideal").ideal
    with pytest.raises(InputError, match="unknown sensor set"):
        S.load_sensors("flihgt")
    path = tmp_path / "x.toml"
    path.write_text("[sensors]\n[sensors.V]\nnoise_std = 1.0\n")
    assert S.load_sensors(str(path)).measured == ("V",)


def test_simulate_cli_sensors(tmp_path):
    from fahvctl.cli import main

    assert main(["simulate", "--sensors", "flihgt", "--t-final", "0.01"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("[sensors]\n[sensors.V]\nrate = -1.0\n")
    assert main(["simulate", "--sensors", str(bad), "--t-final", "0.01"]) == 2
    # the LQR feeds back the elastic states, which the flight sensors do not measure: exit 1
    assert main(["simulate", "--sensors", "flight", "--t-final", "0.01"]) == 1
    assert main(["simulate", "--controller", "afts-smc-eso", "--sensors", "ideal",
                 "--velocity", "7710", "--t-final", "0.05"]) == 0  # fmt: skip
