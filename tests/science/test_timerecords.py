"""Time records: segmentation, statistics, screening, merging, survey (SCIENCE.md §5)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from gausslab.science import timerecords as tr

# --- segmentation ----------------------------------------------------------------------------

STARTS = np.array([0.0, 20.0, 45.0])
ENDS = np.array([20.0, 40.0, 60.0])  # a 5 s gap between steps 1 and 2


def reference_segmentation(t, starts, ends, dead):
    out = np.full(len(t), -1)
    for i, ti in enumerate(t):
        for k, (s, e) in enumerate(zip(starts, ends)):
            if s + dead[k] <= ti < e:
                out[i] = k
    return out


def test_segmentation_boundaries_are_exact():
    t = np.array([-0.25, 0.0, 1.75, 2.0, 19.75, 20.0, 21.75, 22.0, 39.75, 40.0, 42.0, 46.75,
                  47.0, 59.75, 60.0, 70.0])
    idx = tr.segment_by_schedule(time_s=t, step_start_s=STARTS, step_end_s=ENDS, dead_band_s=2.0)
    assert_array_equal(idx, [-1, -1, -1, 0, 0, -1, -1, 1, 1, -1, -1, -1, 1 + 1, 2, -1, -1])
    assert idx.dtype.kind == "i"


def test_segmentation_matches_reference_on_a_record_in_any_order():
    rng = np.random.default_rng(0)
    t = np.arange(-5.0, 70.0, 0.3)
    rng.shuffle(t)
    dead = np.array([2.0, 0.0, 3.5])
    idx = tr.segment_by_schedule(time_s=t, step_start_s=STARTS, step_end_s=ENDS, dead_band_s=dead)
    assert_array_equal(idx, reference_segmentation(t, STARTS, ENDS, dead))
    # 0.3 s sampling: step 1 (no dead band) spans [20, 40) → 67 samples.
    assert np.count_nonzero(idx == 1) == np.count_nonzero((t >= 20) & (t < 40))


def test_segmentation_validates_schedule():
    t = np.arange(0.0, 10.0)
    with pytest.raises(ValueError, match="overlap"):
        tr.segment_by_schedule(time_s=t, step_start_s=[0, 5], step_end_s=[6, 9], dead_band_s=0)
    with pytest.raises(ValueError, match="not after its start"):
        tr.segment_by_schedule(time_s=t, step_start_s=[0, 5], step_end_s=[5, 5], dead_band_s=0)
    with pytest.raises(ValueError, match="non-negative"):
        tr.segment_by_schedule(time_s=t, step_start_s=[0], step_end_s=[5], dead_band_s=-1)
    with pytest.raises(ValueError, match="length"):
        tr.segment_by_schedule(time_s=t, step_start_s=[0, 5], step_end_s=[5], dead_band_s=0)


# --- step statistics -------------------------------------------------------------------------


def test_step_statistics_match_per_step_numpy():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 60.0, 0.3)
    v = 49_000.0 + rng.normal(0, 0.05, len(t))
    starts, ends = np.array([0.0, 20.0, 40.0, 60.0, 70.0]), np.array([20.0, 40.0, 60.0, 70.0, 80.0])
    idx = tr.segment_by_schedule(time_s=t, step_start_s=starts, step_end_s=ends, dead_band_s=2.0)
    idx[np.flatnonzero(idx == 2)[1:]] = -1  # leave step 2 with a single sample
    st = tr.step_statistics(time_s=t, values=v, step_index=idx, n_steps=5)
    for k in (0, 1):
        sel = idx == k
        assert st.count[k] == sel.sum()
        assert_allclose(st.mean[k], v[sel].mean(), rtol=1e-15)
        assert_allclose(st.std[k], v[sel].std(ddof=1), rtol=1e-9)  # two-pass: no cancellation
        assert_allclose(st.mid_time_s[k], t[sel].mean(), rtol=1e-15)
        assert_allclose(st.standard_error[k], v[sel].std(ddof=1) / np.sqrt(sel.sum()), rtol=1e-9)
    assert st.count[2] == 1 and np.isnan(st.std[2]) and np.isfinite(st.mean[2])
    assert_array_equal(st.count[3:], [0, 0])  # steps beyond the record
    assert np.all(np.isnan(st.mean[3:])) and np.all(np.isnan(st.mid_time_s[3:]))


def test_step_statistics_validation():
    t = np.arange(5.0)
    with pytest.raises(ValueError, match=">= n_steps"):
        tr.step_statistics(time_s=t, values=t, step_index=[0, 1, 2, 3, 4], n_steps=3)
    with pytest.raises(ValueError, match="non-finite"):
        tr.step_statistics(time_s=t, values=[1, np.nan, 1, 1, 1], step_index=[0] * 5, n_steps=1)
    # NaN outside every step is fine.
    st = tr.step_statistics(time_s=t, values=[1, np.nan, 3, 1, 1], step_index=[0, -1, 0, 0, 0],
                            n_steps=1)
    assert_allclose(st.mean, [1.5])


# --- screening -------------------------------------------------------------------------------


def test_screen_by_current_reports_unconfirmed_samples():
    step_index = np.array([0, 0, 0, 1, 1, 1, -1, 2, 2])
    commanded = np.array([[0.0, 0.0], [0.6, 0.0], [-0.6, 0.6]])
    measured = np.array([[0.0, 0.0], [1e-5, 0], [0, 0], [0.3, 0], [0.6, 0], [0.6, 0.0],
                         [9, 9], [-0.6, 0.6], [-0.6, np.nan]])
    res = tr.screen_by_current(step_index=step_index, current_a=measured,
                               step_current_a=commanded, tolerance_a=1e-3)
    assert_array_equal(res.excluded_index, [3, 8])  # index 6 is outside every step already
    assert_array_equal(res.excluded_step, [1, 2])
    assert_array_equal(res.step_index, [0, 0, 0, -1, 1, 1, -1, 2, -1])
    assert "coil 0" in res.reason[0] and "0.3 A" in res.reason[0]
    assert "coil 1" in res.reason[1] and "nan" in res.reason[1]
    assert "0.001" in res.rule


def test_screen_quality_gsm19_digits():
    q = np.array([99, 98, 69, 95, 77, 0, 89])
    idx = np.array([0, 0, 0, 0, 0, 0, -1])
    res = tr.screen_quality(step_index=idx, quality=q)
    assert_array_equal(res.excluded_index, [2, 3, 5])  # X=6; Y=5; 00
    assert res.reason[0] == "quality 69: X=6, Y=9"
    assert res.reason[2] == "quality 00: X=0, Y=0"
    with pytest.raises(ValueError, match="0..99"):
        tr.screen_quality(step_index=[0], quality=[120])


def test_group_median_matches_numpy():
    rng = np.random.default_rng(2)
    groups = rng.integers(0, 7, 500)
    values = rng.normal(size=500)
    med = tr._group_median(values, groups, 9)
    for g in range(7):
        assert_allclose(med[g], np.median(values[groups == g]), rtol=0, atol=0)
    assert np.all(np.isnan(med[7:]))


def test_mad_outliers_excluded_and_reported():
    pattern = np.array([-2, -1, 0, 1, 2, -1, 0, 1, 50.0])  # median 0, MAD 1 → σ 1.4826
    values = np.concatenate([49_000 + pattern, 48_000 + pattern[:-1], [10.0, 11.0, 500.0]])
    step_index = np.repeat([0, 1, 2], [9, 8, 3])
    res = tr.screen_outliers_mad(values=values, step_index=step_index, n_steps=3)
    assert_array_equal(res.excluded_index, [8])
    assert_array_equal(res.excluded_step, [0])
    assert "33.7 robust σ" in res.reason[0]
    assert_array_equal(res.untested_steps, [2])  # 3 samples < min_count: not judged, but listed
    assert res.step_index[8] == -1 and np.count_nonzero(res.step_index == -1) == 1


def test_mad_zero_scale_and_resolution_floor():
    values = np.array([5.0, 5.0, 5.0, 5.0, 5.0, 5.01])
    idx = np.zeros(6, dtype=int)
    strict = tr.screen_outliers_mad(values=values, step_index=idx, n_steps=1)
    assert_array_equal(strict.excluded_index, [5])
    floored = tr.screen_outliers_mad(values=values, step_index=idx, n_steps=1, min_scale=0.01)
    assert floored.excluded_index.size == 0


# --- merging ---------------------------------------------------------------------------------

SRC_T = np.array([0.0, 1, 2, 3, 4, 5, 8, 9, 10])  # logging hole between 5 and 8 s


def test_merge_nearest_with_max_gap():
    values = 10 * SRC_T
    t = np.array([0.2, 0.5, 0.6, 6.4, 7.6, 11.5, -0.4])
    m = tr.merge_records(time_s=t, source_time_s=SRC_T, source_values=values, max_gap_s=0.5)
    assert_array_equal(m.matched, [True, True, True, False, True, False, True])
    # A tie at 0.5 s goes to the earlier sample; 7.6 s is 0.4 s from the 8 s sample.
    assert_allclose(m.values[m.matched], [0.0, 0.0, 10.0, 80.0, 0.0])
    assert_allclose(m.gap_s, [0.2, 0.5, 0.4, 1.4, 0.4, 1.5, 0.4], atol=1e-12)
    assert_array_equal(m.unmatched_index, [3, 5])
    assert np.all(np.isnan(m.values[~m.matched]))


def test_merge_linear_does_not_bridge_holes_and_handles_2d():
    values = np.column_stack([2 * SRC_T + 1, -SRC_T])
    t = np.array([2.25, 6.4, 10.0, -1.0, 0.0, 4.5])
    m = tr.merge_records(time_s=t, source_time_s=SRC_T, source_values=values, max_gap_s=1.5,
                         method="linear")
    assert_array_equal(m.matched, [True, False, True, False, True, True])
    assert_allclose(m.values[m.matched], np.column_stack([2 * t + 1, -t])[m.matched], rtol=1e-15)
    assert_allclose(m.gap_s, [1.0, 3.0, 0.0, np.inf, 0.0, 1.0])


def test_merge_ptb_voltmeter_onto_magnetometer_with_clock_offset():
    # Magnetometer at ~3.3 Hz; voltmeter at 1 Hz with jitter, its clock 0.4 s behind.
    rng = np.random.default_rng(3)
    t_mag = np.arange(0.0, 600.0, 0.3)
    t_dvm_true = np.arange(0.0, 601.0, 1.0) + rng.uniform(-0.05, 0.05, 601)
    voltage = lambda t: 0.6 + 1e-4 * np.sin(2 * np.pi * t / 120.0)
    m = tr.merge_records(time_s=t_mag, source_time_s=t_dvm_true - 0.4,
                         source_values=voltage(t_dvm_true), max_gap_s=1.5, method="linear",
                         source_offset_s=0.4)
    assert np.all(m.matched[t_mag >= t_dvm_true[0]])
    ok = m.matched
    # Linear interpolation error ≤ h²/8·|v''| = 1/8·1e-4·(2π/120)² ≈ 3.4e-8 V.
    assert np.max(np.abs(m.values[ok] - voltage(t_mag[ok]))) < 4e-8
    m_nearest = tr.merge_records(time_s=t_mag, source_time_s=t_dvm_true, max_gap_s=0.55,
                                 source_values=voltage(t_dvm_true))
    assert m_nearest.matched.all() and np.max(m_nearest.gap_s) <= 0.55


def test_merge_validation():
    with pytest.raises(ValueError, match="strictly increasing"):
        tr.merge_records(time_s=[0.0], source_time_s=[1.0, 1.0], source_values=[1, 2], max_gap_s=1)
    with pytest.raises(ValueError, match="method"):
        tr.merge_records(time_s=[0.0], source_time_s=[1.0], source_values=[1], max_gap_s=1,
                         method="cubic")


# --- ambient survey --------------------------------------------------------------------------


def quiet_night_record():
    """24 h at 1 Hz from a UTC midnight; 60 s sine whose amplitude depends on the hour."""
    t0 = 1_700_006_400.0  # 2023-11-15 00:00:00 UTC
    t = t0 + np.arange(86_400.0)
    amplitude = np.full(24, 2.5)
    amplitude[1:4] = [0.2, 0.05, 0.3]  # 01:00–04:00 quiet (thesis)
    hour = ((t - t0) // 3600).astype(int)
    field = 49_000.0 + amplitude[hour] * np.sin(2 * np.pi * (t - t0) / 60.0)
    return t, field, amplitude


def test_ambient_survey_on_constructed_record():
    t, field, amplitude = quiet_night_record()
    s = tr.ambient_survey(time_s=t, field_nt=field)
    assert len(s.window_start_s) == 288 and np.all(s.count == 300)
    expected_pp = np.repeat(2 * amplitude, 12)  # samples hit the sine's peaks exactly
    assert_allclose(s.peak_to_peak_nt, expected_pp, atol=1e-9)
    assert_allclose(s.u_field_nt, expected_pp / (2 * np.sqrt(3)), atol=1e-9)
    assert_allclose(s.hourly_median_pp_nt, 2 * amplitude, atol=1e-9)
    assert_array_equal(s.hourly_count, np.full(24, 12))
    assert s.quietest_hour == 2
    assert_allclose(s.u_field_worst_nt, 5.0 / (2 * np.sqrt(3)), atol=1e-9)
    assert_allclose(s.u_field_typical_nt, 5.0 / (2 * np.sqrt(3)), atol=1e-9)
    # Local time one hour ahead of UTC (CET): the quiet hour reads 03:00.
    assert tr.ambient_survey(time_s=t, field_nt=field, utc_offset_s=3600).quietest_hour == 3


def test_ambient_survey_skips_and_reports_sparse_windows():
    t, field, _ = quiet_night_record()
    keep = ~((t >= t[0] + 600) & (t < t[0] + 895))  # window 2 keeps only 5 samples
    s = tr.ambient_survey(time_s=t[keep], field_nt=field[keep])
    assert_array_equal(s.skipped_window_start_s, [t[0] + 600])
    assert len(s.window_start_s) == 287
    with pytest.raises(ValueError, match="at least"):
        tr.ambient_survey(time_s=t[:5], field_nt=field[:5])
