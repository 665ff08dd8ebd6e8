"""A sweep of ``[map] confidence_threshold`` (a careless user's trial: the summary said
"> 1 %" for every value, the first combination's, and so did the map file's attributes)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from wakeflutter.cli.main import main
from wakeflutter.io.statistics import import_sequence
from wakeflutter.maps import format_summary, stability_map, summarize

from .test_field_confidence import SHIFT, V0, D, case, write_sequence

THRESHOLDS = [0.01, 0.05, 0.5]


@pytest.fixture(scope="module")
def field(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweepconf")
    out = tmp / "wake.nc"
    import_sequence(write_sequence(tmp / "seq.nc", SHIFT), out, diameter=D,
                    reference_speed=V0)
    return out


def _swept(field):
    c = case(field, field_confidence=True)
    c["sweep"] = {"map.confidence_threshold": THRESHOLDS}
    return c


def test_the_summary_shows_each_combinations_threshold_and_counts(field):
    ds = stability_map(_swept(field))
    summary = summarize(ds)
    text = format_summary(summary)
    # the reference: one plain map per threshold, not swept
    for t in THRESHOLDS:
        flags = stability_map(case(field, field_confidence=True, confidence_threshold=t))[
            "field_confidence"].values
        changed = int((flags == 1).sum())
        line = [s for s in text.splitlines() if f"confidence_threshold = {t:g}:" in s]
        assert len(line) == 1, text
        assert f"changed by > {100 * t:g} %: {changed}," in line[0]
        combo = [c for c in summary["field_confidence"]["combinations"]
                 if c["at"] == {"confidence_threshold": t}]
        assert combo[0]["threshold"] == t and combo[0]["critical_speed_changed"] == changed
    counts = [c["critical_speed_changed"] for c in summary["field_confidence"]["combinations"]]
    assert len(set(counts)) == 3          # the thresholds do change the flags here
    assert summary["field_confidence"]["threshold"] is None   # no single value to give


def test_the_map_file_and_json_do_not_claim_the_first_threshold(field, tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        f"[conductor]\ndiameter = {D}\nmass = 1.628\nfrequencies = [1.0, 1.1]\n"
        "damping_ratios = [0.005, 0.005]\naxis_angle = 10.0\ndrag_coefficient = 1.0\n"
        f"[field]\nfile = \"{field}\"\n[map]\nspeed_max = 60.0\nfield_confidence = true\n"
        "x = [6.0, 8.0, 10.0]\ny = [-0.5, 0.0, 0.5]\n"
        f"[sweep]\n\"map.confidence_threshold\" = {THRESHOLDS}\n")
    assert main(["map", "c.toml", "-o", "m.nc", "--no-plot", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    got = [c["threshold"] for c in out["field_confidence"]["combinations"]]
    assert got == THRESHOLDS
    with xr.open_dataset(tmp_path / "m.nc") as ds:
        for at in (ds.attrs, ds["field_confidence"].attrs):
            assert not isinstance(at["confidence_threshold"], float | np.floating)
        np.testing.assert_array_equal(ds["confidence_threshold"].values, THRESHOLDS)
