"""Figures and products: sweep plots, map figures, root-locus branches."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

EX = Path(__file__).parents[1] / "examples"


def assert_real_png(path, min_bytes=20000):
    """A PNG that exists, is not tiny and is not one colour."""
    import matplotlib.image as mpimg

    path = Path(path)
    assert path.exists(), path
    assert path.stat().st_size > min_bytes, (path, path.stat().st_size)
    img = mpimg.imread(path)
    # at least a few distinct colours beyond white/black: a drawn figure
    colours = np.unique(img[..., :3].reshape(-1, 3).round(2), axis=0)
    assert len(colours) > 20, (path, len(colours))


def synthetic_map(kinds=("stable", "flutter", "divergence", "no-data", "galloping")):
    """A small (y, x) map with every kind present, hand-made (no solver)."""
    x = np.linspace(2.0, 12.0, 21)
    y = np.linspace(-2.0, 2.0, 17)
    gx, gy = np.meshgrid(x, y)
    vc = 5.0 + gx + 3.0 * gy**2
    kind = np.full(gx.shape, 1, dtype=np.int8)
    kind[gy > 1.2] = 0
    kind[(gy < -1.2)] = 2
    kind[(gx > 10.5)] = 3
    kind[(gx < 4) & (np.abs(gy) < 0.5)] = 4
    vc = np.where(np.isin(kind, (1, 2, 4)), vc, np.nan)
    codes = np.arange(len(kinds), dtype=np.int8)
    return xr.Dataset(
        {"critical_speed": (("y", "x"), vc, {"units": "m s-1"}),
         "instability": (("y", "x"), kind, {"flag_values": codes,
                                            "flag_meanings": " ".join(kinds)}),
         "onset_frequency": (("y", "x"), np.ones_like(vc)),
         "reduced_velocity": (("y", "x"), vc),
         "no_data_reason": (("y", "x"), (kind == 3).astype(np.int8),
                            {"flag_values": np.array([0, 1], np.int8),
                             "flag_meanings": "none outside"})},
        coords={"x": x, "y": y}, attrs={"speed_max": 50.0, "title": "synthetic"})


def test_nice_levels_are_round_and_cover():
    from wakeflutter.plot.maps import nice_levels

    lev = nice_levels(5.95, 58.3)
    assert lev[0] <= 5.95 and lev[-1] >= 58.3
    steps = np.diff(lev)
    assert np.allclose(steps, steps[0])
    # a 1-2-2.5-5 × 10^k step, and levels on multiples of it
    mant = steps[0] / 10 ** np.floor(np.log10(steps[0]))
    assert any(np.isclose(mant, m) for m in (1, 2, 2.5, 5))
    assert np.allclose(lev / steps[0], np.round(lev / steps[0]))


def test_map_with_any_flag_list(tmp_path):
    """Kinds come from the flag attributes: a fifth kind (galloping) is outlined and named
    in the legend; the lowest point is the hand-computed one."""
    from wakeflutter.plot.maps import legend_handles, lowest_point, plot_map

    ds = synthetic_map()
    labels = [h.get_label() for h in legend_handles(ds)]
    assert "galloping region" in labels and "divergence region" in labels
    vc = ds["critical_speed"].values
    iy, ix = np.unravel_index(np.nanargmin(vc), vc.shape)
    assert lowest_point(ds) == (vc[iy, ix], ds.x.values[ix], ds.y.values[iy])
    out = plot_map(ds, tmp_path / "m.png", contours=[8.0, 10.0, 12.0])
    assert out == [str(tmp_path / "m.png")]
    assert_real_png(out[0])


def test_contour_labels_do_not_overlap(tmp_path):
    from wakeflutter.plot.maps import declutter, draw_map, nice_levels, pyplot

    plt = pyplot()
    ds = synthetic_map()
    fig, ax = plt.subplots(figsize=(4, 2))
    _, texts = draw_map(ax, ds, nice_levels(5, 40), contours=list(np.arange(6, 40, 0.5)))
    assert len(texts) > 5
    kept = declutter(fig, texts)
    r = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in texts if t.get_visible()]
    assert len(boxes) == len(kept) >= 1
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b)
    plt.close(fig)


def test_colour_bar_is_the_height_of_the_map(tmp_path):
    from wakeflutter.plot import files, maps

    ds = synthetic_map()
    captured = {}
    orig = files.atomic_path         # where every figure is written (plot/files.py)

    def spy(path):
        import matplotlib.pyplot as plt

        fig = plt.gcf()
        fig.canvas.draw()
        main_ax, cax = fig.axes[0], fig.axes[-1]
        captured["main"] = main_ax.get_position().height
        captured["cbar"] = cax.get_position().height
        return orig(path)

    files.atomic_path = spy
    try:
        maps.plot_map(ds, tmp_path / "m.png")
    finally:
        files.atomic_path = orig
    assert captured["cbar"] == pytest.approx(captured["main"], rel=0.01)


def test_track_branches_follows_crossing_branches():
    """Two branches that cross, shuffled per speed, come back in order."""
    from wakeflutter.plot.locus import track_branches

    v = np.linspace(0, 1, 101)
    a = -0.1 + 1j * (1.0 + v)          # rising frequency
    b = -0.2 + 1j * (2.0 - v)          # falling: they cross at v = 0.5
    true = np.stack([a, b, np.conj(a), np.conj(b)], axis=1)
    rng = np.random.default_rng(1)
    shuffled = np.array([row[rng.permutation(4)] for row in true])
    shuffled[0] = true[0]
    got = track_branches(shuffled)
    assert np.allclose(got, true)


def test_sweep_example_plots(tmp_path, monkeypatch):
    """examples/sweep.toml (3 swept parameters) with --plot: small multiples and design
    curves, one pair per damping ratio; the design curve's numbers are the map's
    per-combination minima computed here directly."""
    from wakeflutter.cli.main import main
    from wakeflutter.plot.maps import design_table

    monkeypatch.chdir(tmp_path)
    assert main(["map", str(EX / "sweep.toml"), "-o", "s.nc", "--plot", "s.png"]) == 0
    for z in ("0.005", "0.02"):
        assert_real_png(tmp_path / f"s_damping_ratio={z}.png")
        assert_real_png(tmp_path / f"s_design_damping_ratio={z}.png")
    with xr.open_dataset(tmp_path / "s.nc") as ds:
        dims = ["axis_angle", "frequency_ratio", "damping_ratio"]
        vmin, xs, ys = design_table(ds, dims)
        vc = ds["critical_speed"].values
        for idx in np.ndindex(*vc.shape[:3]):
            panel = vc[idx]
            if np.isfinite(panel).any():
                assert vmin[idx] == np.nanmin(panel)
                iy, ix = np.unravel_index(np.nanargmin(panel), panel.shape)
                assert (xs[idx], ys[idx]) == (ds.x.values[ix], ds.y.values[iy])
            else:
                assert np.isnan(vmin[idx])


def test_two_dim_sweep_plot_names(tmp_path):
    from wakeflutter.plot.maps import plot_map

    ds = xr.concat([synthetic_map(), synthetic_map()], dim="a").assign_coords(a=[1.0, 2.0])
    out = plot_map(ds, tmp_path / "p.png")
    assert out == [str(tmp_path / "p.png"), str(tmp_path / "p_design.png")]
    for p in out:
        assert_real_png(p, 15000)


def test_a_swept_switch_is_drawn_as_false_and_true(tmp_path):
    """A boolean sweep (map.static_equilibrium = [false, true]) is two categories on the
    design curves and in the panel titles, not a number line from 0.0 to 1.0."""
    from wakeflutter.plot.maps import pyplot, sweep_figures

    ds = xr.concat([synthetic_map(), synthetic_map()], dim="static_equilibrium")
    ds = ds.assign_coords(static_equilibrium=("static_equilibrium", [False, True],
                                              {"long_name": "map.static_equilibrium"}))
    figs = {kind: fig for _, kind, fig in sweep_figures(ds)}
    design = figs["design"].axes
    ticks = [t.get_text() for t in design[-1].get_xticklabels()]
    assert ticks == ["false", "true"]
    titles = [ax.get_title() for ax in figs["maps"].axes if ax.get_title()]
    assert any(t.endswith("= false") for t in titles) and any(t.endswith("= true") for t in titles)
    for fig in figs.values():
        pyplot().close(fig)


def _subparsers(parser, name="wakeflutter"):
    import argparse

    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _subparsers(sub, f"{name} {sub_name}")


def test_every_option_has_help_and_every_command_an_example():
    import argparse

    from wakeflutter.cli.main import build_parser

    seen = 0
    for name, p in _subparsers(build_parser()):
        seen += 1
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction) or action.help == \
                    argparse.SUPPRESS:
                continue
            assert action.help, f"{name}: {action.option_strings or action.dest} has no help"
        text = p.format_help().rstrip()
        tail = text[text.rfind("example:"):] if "example:" in text else ""
        assert tail and tail.count("\n") >= 1 and "wakeflutter " in tail, name
        assert text.endswith(tail), name
    assert seen >= 11      # wakeflutter, point, map, simulate, response, field (3), compare, report


def test_field_help_lists_the_formats(capsys):
    from wakeflutter.cli.main import main

    for argv in (["field", "--help"], ["field", "import", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        out = capsys.readouterr().out
        for fmt in ("netCDF", "CSV", "OpenFOAM"):
            assert fmt in out, (argv, fmt)


def test_warnings_are_one_line(capsys):
    import warnings

    from wakeflutter.cli import point as cli_point
    from wakeflutter.cli.main import main

    def warn_then_point(args):
        warnings.warn("first line\n  second line", UserWarning, stacklevel=1)
        return 0

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        before = warnings.showwarning
        orig = cli_point.cmd_point
        cli_point.cmd_point = warn_then_point
        try:
            # the parser binds cmd_point when it is built: build it after the swap
            assert main(["point", str(EX / "flow_b.toml"), "--x", "0", "--y", "0"]) == 0
        finally:
            cli_point.cmd_point = orig
        assert warnings.showwarning is before          # put back after the command
    err = capsys.readouterr().err
    assert err == "wakeflutter: warning: first line second line\n"


def readme_commands():
    """The README's example commands (the block that writes into out/)."""
    text = (Path(__file__).parents[1] / "README.md").read_text()
    start = text.index("The examples write into `out/`")
    block = text[text.index("```sh", start) + 5:text.index("```", text.index("```sh", start) + 5)]
    lines = [ln.split("#")[0].strip() for ln in block.splitlines()]
    return [ln for ln in lines if ln.startswith(".venv/bin/wakeflutter")]


@pytest.mark.slow
def test_readme_commands_run_with_their_plots(tmp_path, monkeypatch):
    """Every README example command, as written (plots included), from a folder that
    looks like the repository; every PNG named is a real figure, the report a PDF."""
    import shlex

    from wakeflutter.cli.main import main

    root = Path(__file__).parents[1]
    for name in ("examples", "data"):
        (tmp_path / name).symlink_to(root / name)
    (tmp_path / "out").mkdir()
    monkeypatch.chdir(tmp_path)
    commands = readme_commands()
    assert len(commands) >= 12
    for cmd in commands:
        argv = shlex.split(cmd)[1:]
        assert main(argv) == 0, cmd
    for cmd in commands:
        argv = shlex.split(cmd)
        if "--plot" in argv:
            png = Path(argv[argv.index("--plot") + 1])
            if "sweep" in png.name:
                for z in ("0.005", "0.02"):
                    assert_real_png(png.with_name(f"sweep_damping_ratio={z}.png"))
                    assert_real_png(png.with_name(f"sweep_design_damping_ratio={z}.png"))
            else:
                assert_real_png(png)
        if argv[1] == "field" and argv[2] == "plot":
            assert_real_png(argv[argv.index("-o") + 1])
    assert Path("out/sweep-report.pdf").read_bytes().startswith(b"%PDF")
    from tests.test_maps import check_readme_outputs

    check_readme_outputs(tmp_path / "out")


def test_span_modes_hatched_per_mode(tmp_path):
    """Each spanwise mode ≥ 2 gets its own hatch and legend entry; mode 1 alone says so."""
    from wakeflutter.plot.maps import MODE_HATCHES, legend_handles, plot_map

    ds = synthetic_map()
    mode = np.where(np.isin(ds["instability"].values, (1, 2, 4)), 1, 0).astype(np.int8)
    ds["mode"] = (("y", "x"), mode)
    labels = [h.get_label() for h in legend_handles(ds)]
    assert "spanwise mode 1 wherever unstable" in labels
    mode[:, 12:16] = np.where(mode[:, 12:16] > 0, 2, 0)
    mode[:, 16:] = np.where(mode[:, 16:] > 0, 3, 0)
    ds["mode"] = (("y", "x"), mode)
    handles = {h.get_label(): h for h in legend_handles(ds)}
    assert handles["spanwise mode 2 unstable"].get_hatch() == MODE_HATCHES[0]
    assert handles["spanwise mode 3 unstable"].get_hatch() == MODE_HATCHES[1]
    assert_real_png(plot_map(ds, tmp_path / "span.png")[0])


def test_response_progress_bar(capsys):
    """progress=True draws a bar over the speeds on stderr; the default draws none."""
    import wakeflutter as wf

    wf.buffeting_response(EX / "subspan.toml", 6.0, -0.5, speeds=[2.0, 4.0], progress=True)
    err = capsys.readouterr().err
    assert "response" in err and "2/2" in err
    wf.buffeting_response(EX / "subspan.toml", 6.0, -0.5, speeds=[2.0, 4.0])
    assert capsys.readouterr().err == ""
