"""Keypoint-event gates (issue 11 item 4) on the real OpenCap sample (sample_data, in the repo):
the spurious heel strike is rejected with a reason and does not split a stride; a change of
tracked person, a recording without progression and a mirrored walking direction."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fusion.keypoint_events import KeypointEventDetector, body_height
from fusion.recording import detect_events
from ingest.open import open_recording

TRC = Path(__file__).resolve().parents[1] / "sample_data" / "opencap_walk_legs.trc"


@pytest.fixture(scope="module")
def rec():
    return open_recording(TRC)


def with_track(rec, **changes):
    return replace(rec, keypoints=replace(rec.keypoints, **changes))


def test_opencap_spurious_heel_strike_is_gated(rec):
    res = detect_events(rec)
    # before the gates: a right heel strike at 1.068 s (heel 8 cm *behind* the pelvis, 50 ms before
    # the left heel strike) made a "valid" 0.62 s stride at cadence 192 and a right CV of 38.8 %
    spurious = [e for e in res.events if e.side == "right" and e.name == "heel_strike" and abs(e.t_s - 1.068) < 0.02]
    assert len(spurious) == 1 and not spurious[0].valid and "weak_peak" in spurious[0].reason
    valid = [s for s in res.strides if s.valid]
    assert len(valid) >= 4 and all(1.0 < s.stride_s < 1.25 for s in valid)
    assert all(s.cadence_steps_min < 120 for s in valid)
    right = res.summaries["right"]
    assert right.stride_s.cv_pct < 5.0 and right.n_valid >= 2
    assert res.walking_direction == "+x" and res.to_dict()["walking_direction"] == "+x"


def test_change_of_tracked_person(rec):
    k = rec.keypoints
    xy = k.xy_m.copy()
    cut = int(np.searchsorted(k.time_s, 1.9))
    xy[cut:, :, 0] += 1.2  # from here on, another walker 1.2 m further along
    res = detect_events(with_track(rec, xy_m=xy))
    t_jump = k.time_s[cut]
    assert any(not s.valid and "person_change" in s.reason and s.start_s < t_jump < s.end_s for s in res.strides)
    assert all(not (s.start_s < t_jump < s.end_s) for s in res.strides if s.valid)
    near = [e for e in res.events if abs(e.t_s - t_jump) < 0.4]
    assert near and all(not e.valid and "person_change" in e.reason for e in near)
    # the intact track has no such jump (its single-frame triangulation spikes of 0.3 m are not one)
    assert KeypointEventDetector().detect(k).person_changes_s_.size == 0


def test_no_progression_is_not_walking(rec):
    # the same legs with the pelvis' travel removed (walking on the spot / a treadmill): no valid stride
    k = rec.keypoints
    hips = [k.names.index(n) for n in ("left_hip", "right_hip")]
    travel = np.nanmean(k.xy_m[:, hips, 0], axis=1)
    xy = k.xy_m.copy()
    xy[..., 0] -= (travel - travel[0])[:, None]
    res = detect_events(with_track(rec, xy_m=xy))
    assert not any(s.valid for s in res.strides)
    assert all("not_walking" in e.reason for e in res.events if not e.valid) and not any(e.valid for e in res.events)


def test_walking_direction_from_progression(rec):
    base = detect_events(rec)
    k = rec.keypoints
    # coordinates walking towards -x, whatever the label says: detected, same events
    mirrored = with_track(rec, xy_m=k.xy_m * np.array([-1.0, 1.0]), walking_direction="+x")
    res = detect_events(mirrored)
    assert res.walking_direction == "-x"
    # ingest mirrors right-to-left walks to +x and labels them "-x": the label must not flip them back
    relabelled = detect_events(with_track(rec, walking_direction="-x"))
    for r in (res, relabelled):
        assert [(e.side, e.name, e.valid) for e in r.events] == [(e.side, e.name, e.valid) for e in base.events]
        assert np.allclose([e.t_s for e in r.events], [e.t_s for e in base.events], atol=1e-6)
    assert body_height(k) == pytest.approx(1.86, rel=0.05)  # OpenCap subject: 1.86 m (sessionMetadata.yaml)
