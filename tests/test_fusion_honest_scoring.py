"""Honest event scoring (issue 11 item 9): every reference event of the Marpino walks counted, each
miss in exactly one category; the walking-window score is a subset of it."""
from __future__ import annotations

import numpy as np

from fusion.validation import MISS_CATEGORIES, honest_event_scores, marpino_event_errors


def test_every_reference_event_is_matched_or_categorised(shared_data):
    from ingest.table import read_marpino_csv

    recs = {f.stem: read_marpino_csv(f) for f in sorted((shared_data / "marpino_walking_dataset" / "csv").glob("*.csv"))}
    honest = honest_event_scores(recs)
    window = marpino_event_errors(recs)
    assert len(honest) == 20  # 5 files × 2 sides × 2 events
    for h in honest:
        assert set(h.misses) == set(MISS_CATEGORIES)
        assert h.errors_ms.size + sum(h.misses.values()) == h.n_reference
        assert 0 <= h.n_false <= h.n_detected_valid
        w = window.select(h.name, side=h.side)
        w = [r for r in w if r.file == h.file][0]
        # the same reference thresholds: the window's reference events are among all of them
        assert h.n_reference >= w.errors_ms.size + w.missed
        assert h.errors_ms.size >= w.errors_ms.size
    n_ref = sum(h.n_reference for h in honest)
    matched = sum(h.errors_ms.size for h in honest)
    assert n_ref > sum(r.errors_ms.size + r.missed for r in window.rows)  # more than the window saw
    # the misses are mostly first/last steps and turns (the corridor walk), not mid-walk
    by_cat = {c: sum(h.misses[c] for h in honest) for c in MISS_CATEGORIES}
    assert by_cat["first_last_step"] + by_cat["turn"] >= 0.9 * (n_ref - matched)
    toe_bias = [np.mean(h.errors_ms) for h in honest if h.name == "toe_off" and h.errors_ms.size]
    assert all(b < 0 for b in toe_bias)  # the gyro toe-off is early in every file and side
