"""The ambient survey (SCIENCE §5): solver.

Peak-to-peak of the scalar record in windows → u(B), the typical (median) window and the
hour-of-day profile, with a type A uncertainty from the variation between the windows
(the run's budget is stored but not used); a survey of a field a site can have is added
to the site's surveys, audited.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

import numpy as np
from sqlalchemy.orm import Session

from gausslab.audit import service as audit
from gausslab.lab.models import Site, SiteSurvey
from gausslab.runs.models import Result, Run
from gausslab.runs.solving.parameters import _positive
from gausslab.runs.solving.record import StepRecord, _result
from gausslab.science import timerecords
from gausslab.science.gum import certificate_coverage_factor

# -- ambient survey (SCIENCE §5) ----------------------------------------------------------
#: an ambient-survey window needs this share of a typical step's readings (drops the
#: partial window at the end of the record)
MIN_WINDOW_SHARE = 0.5
MIN_WINDOW_SAMPLES = 5


def solve_ambient_survey(session: Session, run: Run) -> Result:
    record = StepRecord(session, run)
    readings = record.means("field_nt")
    time_s, values, step = record.samples("field_nt")
    use = step >= 0
    if not np.any(use):
        raise record.too_few("an ambient survey needs readings after the dead band")
    window_s = _positive("window_s", run.parameters.get("window_s")
                         or run.parameters.get("dwell_s"))
    # Windows start with the survey: the record's time is shifted by the first step's phase
    # in the window grid, and the hour of day shifted back.
    epoch0 = record.t0.timestamp()
    phase = epoch0 % window_s
    min_samples = max(MIN_WINDOW_SAMPLES,
                      math.ceil(MIN_WINDOW_SHARE * np.median(readings.count[readings.count > 0])))
    survey = timerecords.ambient_survey(
        time_s=(epoch0 - phase) + time_s[use], field_nt=values[use], window_s=window_s,
        min_samples=min_samples, utc_offset_s=phase,
    )
    start = [datetime.fromtimestamp(s + phase, UTC) for s in survey.window_start_s]
    u_windows = survey.u_field_nt
    n = len(u_windows)
    notes = []
    if n > 1:
        # u of a median of n windows: sqrt(π/2)·s/√n (normal approximation).
        u = math.sqrt(math.pi / 2) * float(np.std(u_windows, ddof=1)) / math.sqrt(n)
        dof = n - 1.0
        basis = "type A: sqrt(π/2)·s/sqrt(n) of the windows' u (the median of n windows)"
    else:
        u, dof = float(u_windows[0]), math.inf
        basis = "one window: its variation between windows is unknown; u stated as 100 %"
        notes.append("a single window: survey longer for a meaningful typical value")
    coverage = certificate_coverage_factor(degrees_of_freedom=dof)
    mean_field = float(np.mean(values[use]))
    site = run.coil_system.site
    site_survey = site is not None and 0 < mean_field <= MAX_SURVEY_FIELD_NT
    if site is not None:
        notes.append(f"added to the surveys of site {site.name!r}: the mean total field and "
                     f"the largest {window_s:g} s peak-to-peak" if site_survey else
                     f"not added to the surveys of site {site.name!r}: the mean total field "
                     f"{mean_field:g} nT is not a field a site has")
    result = _result(run, quantity="ambient field variation u(B)", unit="nT",
                     value=survey.u_field_typical_nt, u=u, coverage=coverage, details={
        "method": "peak-to-peak of the scalar record in windows → u(B) = pp/(2√3) "
                  "(rectangular); value: the typical (median) window",
        "uncertainty_basis": basis,
        "window_s": window_s,
        "min_samples_per_window": min_samples,
        "n": n,
        "degrees_of_freedom": dof,
        "typical_u_nt": survey.u_field_typical_nt,
        "worst_u_nt": survey.u_field_worst_nt,
        "median_peak_to_peak_nt": survey.median_peak_to_peak_nt,
        "max_peak_to_peak_nt": survey.max_peak_to_peak_nt,
        "windows": [{"start": t, "peak_to_peak_nt": pp, "u_nt": uw, "samples": c}
                    for t, pp, uw, c in zip(start, survey.peak_to_peak_nt, u_windows,
                                            survey.count)],
        "skipped_windows": [datetime.fromtimestamp(s + phase, UTC)
                            for s in survey.skipped_window_start_s],
        "quietest_hour_utc": survey.quietest_hour,
        "hourly_median_peak_to_peak_nt": survey.hourly_median_pp_nt,
        "hourly_windows": survey.hourly_count,
        "mean_field_nt": mean_field,
        "site_id": site.id if site_survey else None,
        "notes": notes,
        **record.details(readings),
    })
    if site_survey:
        session.add(result)  # flushed with the survey (solve() adds it anyway)
        in_use = time_s[use]
        _add_site_survey(session, run, site, measured_at=record.time((in_use[0] + in_use[-1]) / 2),
                         magnitude_nt=mean_field,
                         noise_peak_to_peak_nt=float(survey.max_peak_to_peak_nt),
                         window_s=window_s)
    return result


#: a survey mean above this is no site's field (the registry refuses it), nT
MAX_SURVEY_FIELD_NT = 200_000.0


def _add_site_survey(session: Session, run: Run, site: Site, *, measured_at: datetime,
                     magnitude_nt: float, noise_peak_to_peak_nt: float,
                     window_s: float) -> SiteSurvey:
    """The site's ambient field as the survey run found it (history, audited)."""
    survey = SiteSurvey(site_id=site.id, measured_at=measured_at, magnitude_nt=magnitude_nt,
                        noise_peak_to_peak_nt=noise_peak_to_peak_nt, source="run",
                        run_id=run.id,
                        note=f"ambient survey run {run.id}: mean total field, largest "
                             f"{window_s:g} s peak-to-peak")
    session.add(survey)
    session.flush()
    audit.record(session, actor=None, action="create", entity=survey, changes={
        "site_id": site.id, "run_id": run.id, "source": "run",
        "measured_at": measured_at.astimezone(UTC).isoformat(), "magnitude_nt": magnitude_nt,
        "noise_peak_to_peak_nt": noise_peak_to_peak_nt})
    return survey
