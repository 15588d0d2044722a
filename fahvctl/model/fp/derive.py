"""Fit the curve-fit (Parker) form to the first-principles forces: the ``flexible-derived`` set.

At the seed flight condition the flexible first-principles model is evaluated on a
Latin-hypercube design over (alpha, delta_e, Phi, eta1, eta2, eta3) and every curve-fit
coefficient of :mod:`fahvctl.model.layout` is fitted by linear least squares:

- ``C_L, C_D`` from L/(q S), D/(q S), ``C_M`` from (M - z_T T)/(q S c) (the curve fit's
  moment is z_T T + q S c C_M), each with its rigid regressors plus eta_1..3;
- the thrust in the beta form (alpha^3, alpha^2, alpha, 1, each times Phi and alone) plus
  eta_1..3 (C_T^eta);
- the generalized forces N_i with the curve fit's regressors (alpha^2, alpha, delta_e, 1,
  eta_1..3).

Decision (docs/first-principles.md s6): the rigid coefficients are refitted too, so the
set is one consistent fit of one model; the confirmed values stay in ``parker2007-rigid``
and the study compares the two. The first-principles vehicle has no canard, so the canard
terms are zero (and ``k_ec = 0``). Each coefficient gets its standard error from the fit's
covariance; each force its RMS residual and R^2.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from fahvctl.model.fp import calibrate, vehicle
from fahvctl.model.fp.geometry import FirstPrinciplesModel
from fahvctl.model.fp.trim import trim_fp
from fahvctl.model.parameters import VehicleParameters

__all__ = ["CoefficientFit", "DerivedFit", "derive", "to_toml"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class CoefficientFit:
    """One fitted coefficient: value, standard error, and its force's fit quality."""

    name: str
    value: float
    standard_error: float
    force: str
    force_rms: float
    force_r2: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class DerivedFit:
    """The whole fit.

    Attributes
    ----------
    coefficients : dict of str to CoefficientFit
        Every fitted coefficient.
    samples : int
        Design points.
    ranges : dict
        The sampled range of each variable.
    velocity, altitude : float
        Flight condition [ft/s], [ft].
    eta_trim : ndarray
        Modal deflections at the first-principles trim (the eta ranges are 3x these).
    """

    coefficients: dict
    samples: int
    ranges: dict
    velocity: float
    altitude: float
    eta_trim: np.ndarray


def _lhs(n, rng, lows, highs):
    d = len(lows)
    u = (rng.permuted(np.tile(np.arange(n), (d, 1)), axis=1).T + rng.random((n, d))) / n
    return np.asarray(lows) + u * (np.asarray(highs) - np.asarray(lows))


def _fit(y, columns, names, force):
    X = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    dof = max(len(y) - len(coef), 1)
    sigma2 = float(resid @ resid) / dof
    cov = sigma2 * np.linalg.pinv(X.T @ X)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    rms = float(np.sqrt(np.mean(resid**2)))
    ss = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float(resid @ resid) / ss if ss > 0 else 1.0
    return {
        n: CoefficientFit(
            name=n, value=float(c), standard_error=float(s), force=force, force_rms=rms,
            force_r2=r2,
        )
        for n, c, s in zip(names, coef, se, strict=True)
    }  # fmt: skip


def derive(
    model: FirstPrinciplesModel,
    params: VehicleParameters,
    *,
    samples: int = 600,
    seed: int = 16,
    velocity: float = calibrate.SEED_CONDITION[0],
    altitude: float = calibrate.SEED_CONDITION[1],
) -> DerivedFit:
    """Fit every curve-fit coefficient to the flexible first-principles model.

    Parameters
    ----------
    model : FirstPrinciplesModel
        The (flexible) first-principles model.
    params : VehicleParameters
        Gives the reference area, chord, thrust arm and the fit's trusted range.
    samples : int
        Latin-hypercube design points.
    seed : int
        Random seed of the design (the fit is reproducible).
    velocity, altitude : float
        Flight condition [ft/s], [ft].

    Returns
    -------
    DerivedFit
    """
    tp = trim_fp(model, velocity, altitude)
    eta_span = 3.0 * np.maximum(np.abs(tp.eta), 1e-3)
    lows = [
        0.6 * params["alpha_min"], 0.6 * params["delta_e_min"], 0.1, *(-eta_span + tp.eta),
    ]  # fmt: skip
    highs = [0.7 * params["alpha_max"], 0.8 * params["delta_e_max"], 0.6, *(eta_span + tp.eta)]
    rng = np.random.default_rng(seed)
    X = _lhs(samples, rng, lows, highs)
    q = model.vector
    rows = np.empty((samples, 9))
    for k, (a, d, f, e1, e2, e3) in enumerate(X):
        r = vehicle.forces(velocity, altitude, a, 0.0, d, f, e1, e2, e3, 0.0, 0.0, 0.0, q)
        rows[k] = r[:9]
    qbar = rows[:, 0]
    S = params["reference_area"]
    c = params["mean_chord"]
    zT = params["thrust_moment_arm"]
    a, d, f, e1, e2, e3 = X.T
    one = np.ones(samples)
    etas = [e1, e2, e3]
    out = {}
    out.update(
        _fit(
            rows[:, 1] / (qbar * S),
            [a, d, one, *etas],
            ["CL_a", "CL_de", "CL_0", "CL_eta1", "CL_eta2", "CL_eta3"],
            "lift",
        )
    )
    out.update(
        _fit(
            rows[:, 2] / (qbar * S),
            [a * a, a, d * d, d, one, *etas],
            ["CD_a2", "CD_a", "CD_de2", "CD_de", "CD_0", "CD_eta1", "CD_eta2", "CD_eta3"],
            "drag",
        )
    )
    thrust = rows[:, 3]
    out.update(
        _fit(
            (rows[:, 4] - zT * thrust) / (qbar * S * c),
            [a * a, a, d, one, *etas],
            ["CM_a2", "CM_a", "c_e", "CM_0", "CM_eta1", "CM_eta2", "CM_eta3"],
            "moment",
        )
    )
    out.update(
        _fit(
            thrust,
            [f * a**3, a**3, f * a * a, a * a, f * a, a, f, one, *etas],
            ["b1", "b2", "b3", "b4", "b5", "b6", "b7", "b8", "CT_eta1", "CT_eta2", "CT_eta3"],
            "thrust",
        )
    )
    for i in (1, 2, 3):
        out.update(_fit(rows[:, 4 + i], [a * a, a, d, one, *etas],
                        [f"N{i}_a2", f"N{i}_a", f"N{i}_de", f"N{i}_0", f"N{i}_eta1",
                         f"N{i}_eta2", f"N{i}_eta3"], f"N{i}"))  # fmt: skip
    names = ("alpha", "delta_e", "Phi", "eta1", "eta2", "eta3")
    ranges = {n: (float(lo), float(hi)) for n, lo, hi in zip(names, lows, highs, strict=True)}
    return DerivedFit(
        coefficients=out, samples=samples, ranges=ranges, velocity=velocity,
        altitude=altitude, eta_trim=tp.eta,
    )  # fmt: skip


def to_toml(fit: DerivedFit, base: VehicleParameters) -> str:
    """The ``flexible-derived`` parameter file: fitted coefficients (status ``derived``,
    with their standard errors in the source) and the rest copied from ``base``."""
    from fahvctl.model import layout

    lines = [
        "# Flexible FAHV parameter set -- DERIVED from the first-principles model (issue 16).",
        "#",
        "# Every aerodynamic, thrust and coupling coefficient is a least-squares fit of the",
        "# curve-fit form to the first-principles model of fahvctl.model.fp (recalled",
        "# Bolender-Doman geometry; engine, elevator and c.g. calibrated to the confirmed",
        "# rigid fit; a beam tuned to the flexible set's frequencies), at the seed condition",
        f"# V = {fit.velocity} ft/s, h = {fit.altitude} ft, over {fit.samples} Latin-hypercube",
        "# points in:",
    ]
    for n, (lo, hi) in fit.ranges.items():
        lines.append(f"#   {n}: [{lo:.6g}, {hi:.6g}]")
    lines += [
        "# Each source gives the coefficient's standard error and its force's RMS residual and",
        "# R^2. These are NOT the published Parker 2007 / Fiorentini 2009 values: they are one",
        "# documented model's, and depend on its chosen structure and calibrated constants",
        "# (docs/first-principles.md; `fahvctl study model-fidelity` shows how much).",
        "# The modal coordinates are those of mass-normalized free-free modes (a different",
        "# normalization from the illustrative 'flexible' set). No canard: the first-principles",
        "# vehicle has none, so [canard] is zero with k_ec = 0.",
        "# Regenerate with: python -m fahvctl.model.fp.derive",
        "",
        "[meta]",
        'name = "flexible-derived"',
        'description = "Flexible FAHV coefficients DERIVED from the first-principles model '
        '(fahvctl.model.fp)"',
        'source = "docs/first-principles.md s6; fahvctl.model.fp.derive"',
    ]
    for section, names in layout.SECTIONS.items():
        lines += ["", f"[{section}]"]
        for name in names:
            c = base.coefficients[name]
            if name in fit.coefficients:
                cf = fit.coefficients[name]
                value = cf.value
                status = "derived"
                source = (
                    f"fit to the first-principles {cf.force}: standard error "
                    f"{cf.standard_error:.3g}; {cf.force} RMS residual {cf.force_rms:.3g}, "
                    f"R^2 {cf.force_r2:.5f}"
                )
            elif section in ("canard",) or name.endswith("_dc"):
                value, status = 0.0, "derived"
                source = "the first-principles vehicle has no canard"
            else:
                value, status, source = c.value, c.status, c.source
            units = layout_units(name)
            lines.append(
                f"{name} = {{ value = {float(value)!r}, units = {json.dumps(units)}, "
                f"status = {json.dumps(status)}, source = {json.dumps(source)} }}"
            )
    return "\n".join(lines) + "\n"


def layout_units(name: str) -> str:
    """The key's units (:data:`fahvctl.model.ranges.UNITS`)."""
    from fahvctl.model.ranges import UNITS

    return UNITS[name]


def main() -> None:  # pragma: no cover - regenerates the shipped file
    """Write ``fahvctl/model/data/flexible-derived.toml`` from the shipped model."""
    from importlib import resources

    from fahvctl.model.fp.geometry import load_model
    from fahvctl.model.parameters import load_parameters

    base = load_parameters("flexible")
    fit = derive(load_model(engine_zeta=base["zeta_n"], engine_omega=base["omega_n"]), base)
    path = resources.files("fahvctl.model") / "data" / "flexible-derived.toml"
    text = to_toml(fit, base)
    with open(str(path), "w", encoding="utf-8") as fh:
        fh.write(text)
    print(f"wrote {path}")


if __name__ == "__main__":  # pragma: no cover
    main()
