"""Tests of the batch path (fahvctl.sim.batch) against its oracles.

Oracles: ``fahvctl.simulate`` run one by one on each variant's configuration (the batch runs
the engine's own sample pieces, so equality is bit for bit), :func:`fahvctl.sim.metrics.summarize`
and the seed study's sample-time table on full-rate histories of those runs (the online
metrics sum in another order, so the integrals and RMS values agree to rounding).
"""

import math
import types

import numpy as np
import pytest

from fahvctl import designs, trim
from fahvctl.sim.actuators import loss_of_effectiveness
from fahvctl.sim.batch import Variant, simulate_batch
from fahvctl.sim.engine import simulate
from fahvctl.sim.metrics import summarize
from fahvctl.sim.references import constant_reference, prefilter_reference
from fahvctl.studies.seed import sample_time_table

T_FINAL = 4.0
T_FAULT = 1.0
WINDOW = 1.5


@pytest.fixture(scope="module")
def tp():
    return trim(7710.0, 85000.0, 0.0, "flexible", throw=True)


@pytest.fixture(scope="module")
def smc(tp):
    return designs.create("afts-smc", tp)


@pytest.fixture(scope="module")
def maneuver(tp):
    return prefilter_reference(
        tp.velocity, tp.altitude, delta_velocity=100.0, delta_altitude=1000.0
    )


def _variants(tp):
    """A mix of every kind of variant, the last one diverging (no elevator at all from
    0.2 s and alpha 1 deg off trim: the open-loop short period is unstable)."""
    fault = loss_of_effectiveness(tp.params, effectiveness=(0.7, 0.7), t_fault=T_FAULT)
    return [
        Variant(label="base"),
        Variant(label="fault", actuator=fault),
        Variant(label="offset", x0_offset={"V": 2.0, "alpha": math.radians(0.2)}),
        Variant(
            label="step",
            reference=prefilter_reference(
                tp.velocity, tp.altitude, delta_velocity=-50.0, delta_altitude=400.0
            ),
            actuator=fault,
        ),
        Variant(label="coefficient", coefficients={"zeta_m": 0.03}, actuator=fault),
        Variant(
            label="diverges",
            x0_offset={"alpha": math.radians(1.0)},
            actuator=loss_of_effectiveness(tp.params, effectiveness=(1.0, 0.0), t_fault=0.2),
        ),
    ]


@pytest.fixture(scope="module")
def batch(tp, smc, maneuver):
    return simulate_batch(
        tp.params, smc, maneuver, _variants(tp), x0=tp, t_final=T_FINAL, window=WINDOW,
        histories=(1, 5), record_every=7, max_workers=2, chunk_size=1, progress=False,
    )  # fmt: skip


@pytest.fixture(scope="module")
def one_by_one(batch):
    """Each variant through simulate, every sample recorded."""
    return [simulate(**config, record_every=1) for config in batch.configs]


def test_batch_equals_simulate_run_one_by_one_bit_for_bit(batch, one_by_one):
    # Oracle: simulate on the same configuration; the batch runs the same compiled sample
    # pieces in the same order, so every value is the same double (asserted exactly).
    assert batch.labels[-1] == "diverges"
    assert batch.success.tolist() == [True] * 5 + [False]
    for i, one in enumerate(one_by_one):
        assert batch.status[i] == one.status
        assert batch.messages[i] == one.message
        assert batch.final_time[i] == one.time[-1]
        assert batch.samples_run[i] == one.time.size - 1
        for key in ("states", "controller_states", "reference_states", "references",
                    "inputs_commanded", "inputs_applied", "diagnostics"):  # fmt: skip
            np.testing.assert_array_equal(batch.final[key][i], getattr(one, key)[-1])
        for name, value in one.extremes.items():
            assert batch.metrics[f"extremes.{name}"][i] == value
        for name in ("Phi_c", "delta_e"):
            assert batch.metrics[f"{name}.saturated_time_s"][i] == one.saturated_time[name]
            assert batch.metrics[f"{name}.rate_limited_time_s"][i] == one.rate_limited_time[name]
    # the variants differ, so the equality is not trivial
    assert len({tuple(batch.final["states"][i]) for i in range(len(batch))}) == len(batch)


def test_histories_of_chosen_runs_equal_simulate_records(batch):
    assert sorted(batch.histories) == [1, 5]
    for i, hist in batch.histories.items():
        one = simulate(**batch.configs[i], record_every=7)
        for name in ("time", "states", "inputs_commanded", "inputs_applied", "references",
                     "controller_states", "diagnostics", "reference_states"):  # fmt: skip
            np.testing.assert_array_equal(getattr(hist, name), getattr(one, name))
        assert hist.message == one.message and hist.extremes == one.extremes


def test_divergence_is_reported_per_run(batch):
    i = batch.labels.index("diverges")
    assert batch.status[i] != 0
    assert "diverged at t = " in batch.messages[i]
    assert batch.final_time[i] < T_FINAL
    assert batch.samples_run[i] < round(T_FINAL / 1e-3)
    # the others ran to the end
    others = np.arange(len(batch)) != i
    assert np.all(batch.final_time[others] == T_FINAL)


def _nested_items(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _nested_items(v, (*prefix, k))
        else:
            yield (*prefix, k), v


def _lookup(d, path):
    for k in path:
        d = d[k]
    return d


# Sums folded sample by sample against numpy's pairwise sums: a few thousand terms, each
# rounded once, so the relative difference is a few 1e-16 per term at most.
SUM_RTOL = 1e-12
SUMMED = {"IAE", "ISE", "ITAE", "control_energy", "chattering_index_per_s", "rms_error", "rms_s_V",
          "rms_s_h"}  # fmt: skip


def test_online_metrics_equal_summarize_on_full_rate_history(batch, one_by_one):
    # Oracle: fahvctl.sim.metrics.summarize on the full-rate history of the same run, with
    # the batch's per-run fault time; every metric both report must agree.
    for i, one in enumerate(one_by_one):
        t_fault = batch.t_fault[i]
        ref = summarize(one, t_fault=t_fault if math.isfinite(t_fault) else None)
        mine = batch.summary(i)
        shared = 0
        for path, expected in _nested_items(ref):
            if path[-1] in ("settling_time_s", "reference_settling_time_s",
                            "peak_error_after_settling"):  # fmt: skip
                continue  # need the whole history (documented as not online)
            got = _lookup(mine, path)
            if isinstance(expected, str | bool):
                assert got == expected, path
            elif path[-1] in SUMMED:
                np.testing.assert_allclose(got, expected, rtol=SUM_RTOL, err_msg=str(path))
            else:  # maxima, minima, final values, counts: exact
                assert got == expected or (math.isnan(got) and math.isnan(expected)), path
            shared += 1
        assert shared >= 30  # every summarize metric but the settling ones is checked
        # RMS over the whole run (not in summarize): numpy on the full history
        for c, ref_name in (("V", "V_d"), ("h", "h_d")):
            e = one[c] - one[ref_name]
            np.testing.assert_allclose(
                batch.metrics[f"{c}.rms_error"][i], np.sqrt(np.mean(e * e)), rtol=SUM_RTOL
            )
    # the faulted runs have post-fault metrics, the healthy ones none
    assert "post_fault_peak_error" in batch.summary(1)["V_tracking"]
    assert "post_fault_peak_error" not in batch.summary(0)["V_tracking"]


def test_window_metrics_equal_the_seed_sample_time_table(batch, one_by_one, tp):
    # Oracle: the seed study's sample-time table (its last-window RMS errors, elevator-limit
    # fraction and chattering) on the full-rate history of each completed run.
    for i, one in enumerate(one_by_one[:-1]):
        cr = types.SimpleNamespace(
            result=one,
            case=types.SimpleNamespace(label="run-T1ms", sample_time=1e-3),
            params=batch.configs[i]["plant_params"],
        )
        (row,) = sample_time_table([cr], window=WINDOW)
        m = {k: v[i] for k, v in batch.metrics.items()}
        for c in ("V", "h"):
            np.testing.assert_allclose(
                m[f"{c}.window_rms_error"], row[f"rms_e_{c}"], rtol=SUM_RTOL
            )
            w = one.time >= one.time[-1] - WINDOW
            assert m[f"{c}.window_max_abs_error"] == np.max(np.abs(one[c] - one[f"{c}_d"])[w])
        for u in ("Phi_c", "delta_e"):
            np.testing.assert_allclose(
                m[f"{u}.window_chattering_per_s"], row[f"chattering_{u}_per_s"], rtol=SUM_RTOL
            )
        assert m["fraction_on_elevator_limit"] == row["fraction_on_elevator_limit"]
    # a run that stopped before the window has none
    assert math.isnan(batch.metrics["V.window_rms_error"][-1])


def test_sensor_noise_seeds_per_run_equal_simulate(tp, smc, maneuver):
    # Oracle: simulate with the same sensor block; the batch calls the same sense() at the
    # same seam, with each run's own table and delay line (bit for bit).
    from fahvctl.sim.sensors import MEASURABLE, SensorChannel, Sensors

    channels = {n: SensorChannel() for n in MEASURABLE}
    channels["V"] = SensorChannel(noise_std=0.5)
    channels["h"] = SensorChannel(noise_std=1.0)
    noisy = Sensors(channels=channels, name="noisy-V-h")
    delayed = Sensors(channels={**channels, "alpha": SensorChannel(delay=3)}, name="delayed")
    variants = [{"noise_seed": 1}, {"noise_seed": 2}, {"sensors": delayed, "noise_seed": 1}, {}]
    res = simulate_batch(
        tp.params, smc, maneuver, variants, x0=tp, t_final=1.0, sensors=noisy,
        max_workers=2, chunk_size=1, histories=(2,), progress=False,
    )  # fmt: skip
    assert res.success.all()
    for i, config in enumerate(res.configs):
        one = simulate(**config)
        np.testing.assert_array_equal(res.final["states"][i], one.states[-1])
        np.testing.assert_array_equal(res.final["diagnostics"][i], one.diagnostics[-1])
    np.testing.assert_array_equal(res.histories[2].states, simulate(**res.configs[2]).states)
    assert res.configs[1]["sensors"].seed == 2 and res.configs[3]["sensors"].seed == 0
    # another seed, other noise, another trajectory
    assert not np.array_equal(res.final["states"][0], res.final["states"][1])


def test_threads_and_chunks_do_not_change_results(tp, smc, maneuver, batch):
    serial = simulate_batch(
        tp.params, smc, maneuver, _variants(tp), x0=tp, t_final=T_FINAL, window=WINDOW,
        max_workers=1, progress=False,
    )  # fmt: skip
    np.testing.assert_array_equal(serial.final["states"], batch.final["states"])
    for name, values in serial.metrics.items():
        np.testing.assert_array_equal(values, batch.metrics[name], err_msg=name)


def test_metrics_only_memory_does_not_grow_with_the_horizon(tp, smc):
    # O(N) memory: the result of a metrics-only batch holds the same arrays for 0.5 s and
    # for 2 s of flight (four times the samples).
    ref = constant_reference(tp.velocity, tp.altitude)

    def nbytes(t_final):
        res = simulate_batch(
            tp.params, smc, ref, [{}, {"x0_offset": {"V": 1.0}}], x0=tp, t_final=t_final,
            progress=False,
        )  # fmt: skip
        arrays = [*res.final.values(), *res.metrics.values(), res.status, res.final_time]
        assert not res.histories
        return sum(a.nbytes for a in arrays)

    assert nbytes(0.5) == nbytes(2.0)


def test_bad_variants_are_refused_with_the_run_named(tp, smc, maneuver):
    def run(variants, **kw):
        return simulate_batch(
            tp.params, smc, maneuver, variants, x0=tp, t_final=0.01, progress=False, **kw
        )

    with pytest.raises(ValueError, match="variant 1: noise_seed"):
        run([{}, {"noise_seed": -3}])
    with pytest.raises(ValueError, match="variant 0: x0_offset names 'speed'"):
        run([{"x0_offset": {"speed": 1.0}}])
    with pytest.raises(ValueError, match="variant 0: coefficients"):
        run([{"coefficients": {"no_such": 1.0}}])
    with pytest.raises(TypeError, match="variant 0"):
        run([{"colour": "red"}])
    with pytest.raises(ValueError, match="histories"):
        run([{}], histories=[3])
    from fahvctl.sim.references import smooth_prefilter_reference

    other = smooth_prefilter_reference(tp.velocity, tp.altitude)
    with pytest.raises(ValueError, match="another generator"):
        run([{"reference": other}])
