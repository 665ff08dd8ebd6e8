"""What a sweep map's labels and attributes say about a swept key, and the comparison and
report of sweep maps (an attacker's findings): a swept ``speed_max`` or
``near_wake_distance`` was labelled with the first (base) value on every panel and in the
file's attributes; ``compare --plot`` and ``report`` crashed on a swept axis_angle printed
with %g and on a swept boolean; the comparison figure drew the windward body at the
origin whatever the maps' bodies; simulations and comparisons carried no provenance."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
import xarray as xr
from matplotlib.patches import Circle

import wakeflutter
from wakeflutter.cli.main import main
from wakeflutter.compare import compare_maps
from wakeflutter.io import mapfile
from wakeflutter.io.mapfile import read_map
from wakeflutter.maps import format_summary, stability_map, summarize, write_map
from wakeflutter.plot import compare as plot_compare
from wakeflutter.plot.maps import map_figure, sweep_figures
from wakeflutter.report import summary_lines

CONDUCTOR = ('[conductor]\ndiameter = 0.0281\nmass = 1.628\nfrequencies = [1.0, 1.1]\n'
             'damping_ratios = [0.005, 0.005]\naxis_angle = 10.0\ndrag_coefficient = 1.0\n')
GAUSS = '[field]\nmodel = "gaussian-wake"\ndrag_coefficient = 1.0\n'
GRID = 'x = { start = 4, stop = 24, num = 6 }\ny = { start = -3, stop = 3, num = 7 }\n'


def _case(tmp_path, name, sweep="", map_extra="", field=GAUSS, grid=GRID, damping=0.005):
    text = (f'title = "{name}"\n' + CONDUCTOR.replace("0.005, 0.005", f"{damping}, {damping}")
            + field + f"[map]\nspeed_max = 60.0\n{map_extra}{grid}"
            + (f"[sweep]\n{sweep}" if sweep else ""))
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _legend_texts(fig) -> list:
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()] + \
        [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def _near_circles(ax) -> list:
    """(centre, radius) of the dashed near-wake circles drawn on an axes."""
    return [(tuple(p.center), p.radius) for p in ax.patches
            if isinstance(p, Circle) and p.get_linestyle() == "--"]


def _bodies(ax) -> list:
    """(centre, radius) of the filled body discs drawn on an axes."""
    return sorted((tuple(np.round(p.center, 9)), p.radius) for p in ax.patches
                  if isinstance(p, Circle) and p.get_fill() and p.get_linestyle() != "--")


# --- 1. a swept key's labels and attributes are each panel's own ---------------------

def test_a_swept_speed_max_is_each_panels_own_in_file_report_and_legend(tmp_path):
    path = _case(tmp_path, "sm", '"map.speed_max" = [9.0, 60.0]\n')
    write_map(stability_map(path), tmp_path / "sm.nc")
    ds = read_map(tmp_path / "sm.nc")
    # the file does not state 9 m/s (the base case's first value) for all combinations
    assert not isinstance(ds.attrs["speed_max"], float | np.floating)
    for v in (9.0, 60.0):
        assert mapfile.map_attr(ds.sel(speed_max=v), "speed_max") == v
    line = [s for s in summary_lines(ds) if s.startswith("speed_max")]
    assert line == ["speed_max        9 | 60 m/s (per sweep combination)"]
    maps = [fig for _, kind, fig in sweep_figures(ds) if kind == "maps"][0]
    texts = _legend_texts(maps)
    assert not any("9 m/s" in t for t in texts), texts
    assert "stable up to each panel's speed_max" in texts
    # one panel's own figure says its own limit
    single = map_figure(ds.sel(speed_max=60.0))
    assert "stable up to 60 m/s" in _legend_texts(single)


def test_a_swept_near_wake_distance_draws_each_panels_circle(tmp_path):
    path = _case(tmp_path, "nw", '"map.near_wake_distance" = [3.0, 9.0]\n')
    write_map(stability_map(path), tmp_path / "nw.nc")
    ds = read_map(tmp_path / "nw.nc")
    at = ds["quasi_steady_flags"].attrs["near_wake_distance"]
    assert at == "per combination: the near_wake_distance coordinate"
    maps = [fig for _, kind, fig in sweep_figures(ds) if kind == "maps"][0]
    drawn = {}
    for ax in maps.axes:
        title = ax.get_title()
        if title.startswith("near_wake_distance = "):
            drawn[float(title.split(" = ")[1])] = _near_circles(ax)
    # the case's values, one circle about the windward body at the origin on each panel
    assert drawn == {3.0: [((0.0, 0.0), 3.0)], 9.0: [((0.0, 0.0), 9.0)]}
    texts = _legend_texts(maps)
    assert not any("< 3 D" in t for t in texts), texts
    assert "near wake (< each panel's near_wake_distance): not quasi-steady" in texts


def test_a_derived_attribute_that_a_sweep_changes_is_a_variable(tmp_path):
    """Sweeping the field's drag coefficient changes the field description: the file
    holds each combination's, not the first one's for all."""
    path = _case(tmp_path, "cd", '"field.drag_coefficient" = [1.0, 2.0]\n')
    write_map(stability_map(path), tmp_path / "cd.nc")
    ds = read_map(tmp_path / "cd.nc")
    assert ds.attrs["field"] == "per combination: the field variable"
    assert ["CD = 1" in str(f) for f in ds["field"].values] == [True, False]
    assert ["CD = 2" in str(f) for f in ds["field"].values] == [False, True]
    assert "CD = 2" in mapfile.map_attr(ds.sel(drag_coefficient=2.0), "field")


# --- 2. compare --plot and report of sweeps: the values, not their text --------------

def test_compare_plot_of_a_sweep_selects_the_panel_by_value(tmp_path, monkeypatch):
    sweep = '"conductor.axis_angle" = [0.0, 10.123456789]\n'
    for name, damping in (("A", 0.005), ("B", 0.02)):
        write_map(stability_map(_case(tmp_path, name, sweep, damping=damping)),
                  tmp_path / f"{name}.nc")
    a, b = read_map(tmp_path / "A.nc"), read_map(tmp_path / "B.nc")
    cmp = compare_maps(a, b)
    sub, where = plot_compare._panel(cmp)
    # the reference: A's lowest critical speed found here over the whole array
    vc = np.where(np.isfinite(a["critical_speed"].values), a["critical_speed"].values,
                  np.inf)
    k = np.unravel_index(np.argmin(vc), vc.shape)[a["critical_speed"].dims.index("axis_angle")]
    assert float(sub["axis_angle"]) == a["axis_angle"].values[k]
    monkeypatch.chdir(tmp_path)
    assert main(["compare", "A.nc", "B.nc", "--plot", "c.png"]) == 0
    assert (tmp_path / "c.png").stat().st_size > 0


def _holes_csv(path) -> None:
    """A wake-like sampled field with a hole of 2 nodes (a careless export)."""
    rows = ["x,y,u,v"]
    for y in np.arange(-4.0, 4.5, 1.0):
        for x in np.arange(2.0, 20.0, 1.0):
            if (x, y) in ((9.0, 1.0), (10.0, 1.0)):
                continue
            u = 1.0 - 0.8 / np.sqrt(x) * np.exp(-y * y / (0.4 * x))
            rows.append(f"{x},{y},{u},{-0.02 * y / x}")
    path.write_text("\n".join(rows) + "\n")


def test_a_swept_switch_stays_boolean_and_compare_and_report_work(tmp_path, monkeypatch,
                                                                  capsys):
    monkeypatch.chdir(tmp_path)
    _holes_csv(tmp_path / "holes.csv")
    field = '[field]\nfile = "holes.csv"\nlength_unit = "D"\nreference_speed = 1.0\n'
    grid = 'x = { start = 3, stop = 15, num = 7 }\ny = { start = -3, stop = 3, num = 5 }\n'
    for name, damping in (("hb", 0.005), ("hb2", 0.02)):
        _case(tmp_path, name, '"field.fill" = [true, false]\n', field=field, grid=grid,
              damping=damping)
    assert main(["map", "hb.toml", "-o", "hb.nc", "--no-plot", "--json"]) == 0
    low = json.loads(capsys.readouterr().out)["lowest_critical_speed"]
    assert low is not None and isinstance(low["fill"], bool)
    assert main(["map", "hb2.toml", "-o", "hb2.nc", "--no-plot"]) == 0
    text = format_summary(summarize(read_map("hb.nc")))
    assert f"fill = {'true' if low['fill'] else 'false'}" in text
    assert "fill = 1" not in text and "fill = 0" not in text
    assert main(["compare", "hb.nc", "hb2.nc", "--plot", "c.png"]) == 0
    assert main(["report", "hb.nc", "-o", "hb.pdf"]) == 0
    assert (tmp_path / "c.png").stat().st_size > 0 and (tmp_path / "hb.pdf").stat().st_size


def test_one_row_maps_are_refused_in_one_line_before_comparing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for name, damping in (("a1", 0.005), ("b1", 0.02)):
        _case(tmp_path, name, grid="x = { start = 4, stop = 24, num = 6 }\ny = [-1.0]\n",
              damping=damping)
        assert main(["map", f"{name}.toml", "-o", f"{name}.nc", "--no-plot"]) == 0
    capsys.readouterr()
    assert main(["compare", "a1.nc", "b1.nc", "--plot", "c.png", "-o", "c.nc"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "comparison plot" in err and "6 x 1" in err
    assert not (tmp_path / "c.nc").exists()          # refused before anything is written
    assert main(["report", "a1.nc", "-o", "r.pdf"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "a report needs" in err
    assert "--no-plot" not in err            # report has no such option


# --- 3. the comparison figure draws the maps' bodies ---------------------------------

def test_the_comparison_figure_draws_the_maps_bodies_like_the_map_plot(tmp_path,
                                                                       monkeypatch):
    wakes = ''.join(f'[[field.wakes]]\nmodel = "gaussian-wake"\ndrag_coefficient = 1.0\n'
                    f'offset = [0.0, {oy}]\n' for oy in (8.13, -8.13))
    grid = 'x = { start = 8, stop = 24, num = 5 }\ny = { start = -12, stop = 12, num = 7 }\n'
    for name, damping in (("qa", 0.005), ("qb", 0.02)):
        write_map(stability_map(_case(tmp_path, name, field=wakes, grid=grid, damping=damping,
                                      map_extra="near_wake_distance = 5.0\n")),
                  tmp_path / f"{name}.nc")
    a, b = read_map(tmp_path / "qa.nc"), read_map(tmp_path / "qb.nc")
    figures = []
    monkeypatch.setattr(plot_compare, "save_figure", lambda fig, path: figures.append(fig))
    plot_compare.plot_comparison(compare_maps(a, b), tmp_path / "c.png")
    # the case's offsets and near-wake distance: two bodies at (0, +-8.13) D
    bodies = [((0.0, -8.13), 0.5), ((0.0, 8.13), 0.5)]
    near = sorted([((0.0, -8.13), 5.0), ((0.0, 8.13), 5.0)])
    map_ax = map_figure(a).axes[0]
    assert _bodies(map_ax) == bodies and sorted(_near_circles(map_ax)) == near
    panels = [ax for ax in figures[0].axes if ax.get_title()]
    assert len(panels) == 2
    for ax in panels:
        assert _bodies(ax) == bodies
        assert sorted(_near_circles(ax)) == near
        assert _dotted_circles(ax) == []        # B's near wake is A's: drawn once


def _dotted_circles(ax) -> list:
    """(centre, radius) of the dotted circles (B's near wake) drawn on an axes."""
    return sorted((tuple(np.round(p.center, 9)), p.radius) for p in ax.patches
                  if isinstance(p, Circle) and p.get_linestyle() == ":")


@pytest.mark.parametrize(("offset_b", "near_b"), [(8.13, 3.0), (6.0, 4.0), (6.0, 5.0)])
def test_the_comparison_figure_draws_each_maps_near_wake(tmp_path, monkeypatch, offset_b,
                                                         near_b):
    """Quad bundles A and B whose near-wake distances or bodies differ: each map's own
    near-wake circles, A's dashed and B's dotted (only A's were drawn)."""
    grid = 'x = { start = 8, stop = 24, num = 5 }\ny = { start = -12, stop = 12, num = 7 }\n'

    def wakes(oy):
        return ''.join(f'[[field.wakes]]\nmodel = "gaussian-wake"\ndrag_coefficient = 1.0\n'
                       f'offset = [0.0, {s * oy}]\n' for s in (1, -1))

    for name, oy, near in (("qa", 8.13, 5.0), ("qb", offset_b, near_b)):
        write_map(stability_map(_case(tmp_path, name, field=wakes(oy), grid=grid,
                                      map_extra=f"near_wake_distance = {near}\n")),
                  tmp_path / f"{name}.nc")
    figures = []
    monkeypatch.setattr(plot_compare, "save_figure", lambda fig, path: figures.append(fig))
    plot_compare.plot_comparison(compare_maps(read_map(tmp_path / "qa.nc"),
                                              read_map(tmp_path / "qb.nc")), tmp_path / "c.png")
    panels = [ax for ax in figures[0].axes if ax.get_title()]
    assert len(panels) == 2
    for ax in panels:
        assert sorted(_near_circles(ax)) == [((0.0, -8.13), 5.0), ((0.0, 8.13), 5.0)]
        assert _dotted_circles(ax) == [((0.0, -offset_b), near_b), ((0.0, offset_b), near_b)]


# --- 4. provenance of simulations and comparisons ------------------------------------

def _check_provenance(path, case_path) -> None:
    with xr.open_dataset(path) as ds:
        at = dict(ds.attrs)
    assert tomllib.loads(at["case_toml"]) == tomllib.loads(case_path.read_text())
    assert at["wakeflutter_version"] == wakeflutter.__version__
    assert "Gaussian" in at["field"] and "circular" in at["section"]


@pytest.mark.parametrize("buffeting", [False, True])
def test_simulations_carry_the_case_and_versions(tmp_path, monkeypatch, buffeting):
    monkeypatch.chdir(tmp_path)
    path = _case(tmp_path, "s", grid="")
    if buffeting:
        path.write_text(path.read_text() + "[turbulence]\nintensity_u = 0.03\n"
                        "intensity_v = 0.03\nlength_scale = 5.0\n")
    args = ["simulate", "s.toml", "--x", "6", "--y", "-0.5", "--speed", "4",
            "--duration", "5", "-o", "sim.nc"] + (["--buffeting", "--members", "2"]
                                                   if buffeting else [])
    assert main(args) == 0
    _check_provenance(tmp_path / "sim.nc", path)


def test_a_comparison_file_carries_both_cases_and_versions(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name, damping in (("A", 0.005), ("B", 0.02)):
        _case(tmp_path, name, damping=damping)
        assert main(["map", f"{name}.toml", "-o", f"{name}.nc", "--no-plot"]) == 0
    assert main(["compare", "A.nc", "B.nc", "-o", "cmp.nc"]) == 0
    with xr.open_dataset(tmp_path / "cmp.nc") as ds:
        at = dict(ds.attrs)
    assert at["wakeflutter_version"] == wakeflutter.__version__
    for tag, name in (("a", "A"), ("b", "B")):
        case = tomllib.loads((tmp_path / f"{name}.toml").read_text())
        assert tomllib.loads(at[f"case_toml_{tag}"]) == case
        assert at[f"wakeflutter_version_{tag}"] == wakeflutter.__version__
        assert "Gaussian" in at[f"field_{tag}"] and "circular" in at[f"section_{tag}"]


def test_a_variable_only_some_combinations_have_is_not_marked():
    """A swept static_equilibrium: only its true combination has the deflection; the
    deflection's attributes (units, long_name) are not 'per combination' variables."""
    case = tomllib.loads(CONDUCTOR + GAUSS + '[map]\nspeed_max = 60.0\n'
                         '[sweep]\n"map.static_equilibrium" = [true, false]\n')
    ds = stability_map(case, x=[10.0, 15.0], y=[-1.5, -1.0])
    assert "units" not in ds.variables and "long_name" not in ds.variables
    assert ds["deflected_x"].attrs["units"] == "1"
    assert ds.attrs["static_equilibrium"] == \
        "per combination: the static_equilibrium coordinate"
