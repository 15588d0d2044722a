"""What the seed and sample-time studies ask of a design file before any run.

A study runs a sliding-mode design only if it passes ``fahvctl validate``
(:func:`fahvctl.analysis.validate.validate_design`), or on an explicit request
(``allow_invalid``), which then becomes a note in the report. The design's
``[operating_point]`` is used: its velocity and altitude set the study's trim. What the study
cannot use is refused (a climbing ``gamma``: the seed manoeuvre starts in level flight) or
reported in a note (an ``operating_point.model`` other than the study's truth model: each case
is designed at the trim of its own truth model).
"""

from __future__ import annotations

import dataclasses

from fahvctl.errors import InputError

__all__ = ["StudyDesign", "check_study_design"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyDesign:
    """The design as a study uses it.

    Attributes
    ----------
    velocity, altitude : float
        Trim from the design's ``[operating_point]`` [ft/s, ft].
    passed : bool
        True when every ``fahvctl validate`` check passes.
    notes : tuple of str
        Warnings for the report (empty for a valid design used as written).
    """

    velocity: float
    altitude: float
    passed: bool
    notes: tuple[str, ...] = ()


def check_study_design(
    source: str, *, models: list[str], allow_invalid: bool = False
) -> StudyDesign:
    """Load and validate a study's SMC design file; refuse what the study cannot run.

    Parameters
    ----------
    source : str
        Built-in name or path.
    models : list of str
        The study's truth models, the headline first.
    allow_invalid : bool
        Run a design that fails validation (with a note) instead of refusing it.

    Raises
    ------
    fahvctl.errors.InputError
        A design of another kind, a malformed file, a failing design without
        ``allow_invalid``, a non-level operating point, or one outside the V/h limits of a
        study model.
    """
    from fahvctl.analysis.validate import resolve_model, validate_design
    from fahvctl.designs.design_files import design_kind
    from fahvctl.designs.smc_design import load_design
    from fahvctl.model.parameters import load_parameters

    try:
        kind = design_kind(source)
    except InputError:
        kind = None  # load_design reports the problem in its own words
    if kind is not None:
        raise InputError(
            f"--design {source}: a {kind!r} design file ([meta] kind); the seed studies run "
            "sliding-mode designs (files without [meta] kind, such as wang2013)"
        )
    design = load_design(source)
    report = validate_design(design, trim=True)
    notes = []
    if not report.passed:
        names = ", ".join(c.name for c in report.failures())
        if not allow_invalid:
            raise InputError(
                f"--design {source}: fails `fahvctl validate` ({names}); fix the file or "
                "pass --allow-invalid-design to run it anyway"
            )
        notes.append(
            f"the design {design.origin} FAILS `fahvctl validate` ({names}); it was run "
            "only because of --allow-invalid-design"
        )
    if design.gamma != 0.0:
        raise InputError(
            f"{design.origin}: operating_point.gamma: {design.gamma:g} rad, but the seed "
            "studies trim in level flight (allowed: 0 rad)"
        )
    for model in models:
        params = load_parameters(model)
        for label, value, units in (("V", design.velocity, "ft/s"), ("h", design.altitude, "ft")):
            lo, hi = params[f"{label}_min"], params[f"{label}_max"]
            if not lo <= value <= hi:
                key = "velocity" if label == "V" else "altitude"
                raise InputError(
                    f"{design.origin}: operating_point.{key}: {value:g} {units} lies outside "
                    f"the trusted limits of the study's model {model!r} (allowed: [{lo:g}, "
                    f"{hi:g}] {units})"
                )
    design_model = load_parameters(resolve_model(design))
    headline = load_parameters(models[0])
    if design_model.sha256 != headline.sha256:
        notes.append(
            f"the design's operating_point.model ({design.model}) is not the study's truth "
            f"model ({models[0]}): each case is designed at the trim of its own truth model, "
            f"at the design's V = {design.velocity:g} ft/s, h = {design.altitude:g} ft"
        )
    return StudyDesign(
        velocity=design.velocity,
        altitude=design.altitude,
        passed=report.passed,
        notes=tuple(notes),
    )
