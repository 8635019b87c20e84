"""`roadsense predict-response`: the trained response recogniser on measured signals from a CSV and on a road
profile driven through the car; every fault of the CSV a one-line error."""

import numpy as np
import pandas as pd
import pytest
import torch

from roadsense import cli, config
from roadsense.response import signals as S
from roadsense.response import study
from roadsense.roads import iso8608
from roadsense.stages import response as stage

CURRENTS = np.array([0.05, 0.1, 0.2, 0.3])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A linear recogniser trained on the tiny preset's drives, saved as the response stage saves it."""
    cfg = config.load(["preset=tiny"])
    drives, sig = S.simulate_all(cfg, CURRENTS)
    names = stage.classes(cfg)
    split = {s: study.windows(cfg, drives, sig, names, s, cfg.response.window_s) for s in S.SPLITS}
    scored = study.train_and_score(cfg, "linear", split, len(names))
    path = tmp_path_factory.mktemp("model") / "model.pt"
    torch.save(stage.checkpoint(cfg, scored, split["train"], names, cfg.response.window_s, list(CURRENTS)), path)
    test = next(j for j, d in enumerate(drives) if d.split == "test" and d.road == "pebble")
    return cfg, path, drives[test], sig[test]


def _signals_csv(path, sig, fs, drop=(), every=1):
    frame = pd.DataFrame({"time_s": np.arange(sig.shape[1]) / fs, "body_accel_m_s2": sig[0], "wheel_accel_m_s2": sig[1],
                          "deflection_m": sig[2], "speed_m_s": sig[3]}).iloc[::every]
    frame.drop(columns=list(drop)).to_csv(path, index=False)
    return path


def _cli(*args) -> int:
    return cli.main(["predict-response", *map(str, args), "preset=tiny"])


def test_measured_signals_are_classified_per_window(trained, tmp_path, capsys):
    cfg, model, drive, sig = trained
    fs = cfg.response.sample_rate_hz
    assert _cli("--signals", _signals_csv(tmp_path / "s.csv", sig, fs), "--out", tmp_path / "out", "--model", model) == 0
    pred = pd.read_csv(tmp_path / "out" / "predictions.csv")
    probs = pred[[f"p_{c}" for c in cfg.roads]].to_numpy()
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, rtol=1e-5)
    n = int((cfg.response.drive_s - 1.0) / cfg.response.window_s)       # disjoint windows after the 1 s warm-up
    assert len(pred) == n and (pred["predicted"] == drive.road).mean() >= 0.5
    assert (tmp_path / "out" / "predictions.png").stat().st_size > 10_000
    assert "windows of 1 s" in capsys.readouterr().out


def test_a_higher_sample_rate_is_brought_down_to_the_models(trained, tmp_path):
    """Interpolated to 4x the rate, the same drive reads (nearly) the same probabilities."""
    cfg, model, _, sig = trained
    fs = cfg.response.sample_rate_hz
    t = np.arange(sig.shape[1]) / fs
    fine_t = np.arange(int(t[-1] * 4 * fs) + 1) / (4 * fs)
    fine = np.stack([np.interp(fine_t, t, x) for x in sig])
    _cli("--signals", _signals_csv(tmp_path / "a.csv", sig, fs), "--out", tmp_path / "a", "--model", model)
    _cli("--signals", _signals_csv(tmp_path / "b.csv", fine, 4 * fs), "--out", tmp_path / "b", "--model", model)
    a, b = pd.read_csv(tmp_path / "a" / "predictions.csv"), pd.read_csv(tmp_path / "b" / "predictions.csv")
    assert list(a["predicted"]) == list(b["predicted"])
    cols = [f"p_{c}" for c in cfg.roads]
    assert np.abs(a[cols].to_numpy() - b[cols].to_numpy()).max() < 0.15


@pytest.mark.parametrize("case, message", [
    ("no_wheel", "missing column(s) wheel_accel_m_s2"),
    ("backwards", "time_s must increase from row to row"),
    ("slow", "sampled at 50 Hz; the recogniser needs at least 200 Hz"),
    ("short", "one window needs 2 s"),
    ("gap", "a gap of"),
    ("text", "column speed_m_s has a missing or non-numeric value at data row 3"),
    ("reversing", "speed_m_s is -"),
])
def test_each_fault_of_a_signals_csv_is_one_line(trained, tmp_path, capsys, case, message):
    cfg, model, _, sig = trained
    fs, path = cfg.response.sample_rate_hz, tmp_path / "s.csv"
    if case == "no_wheel":
        _signals_csv(path, sig, fs, drop=["wheel_accel_m_s2"])
    elif case == "slow":
        _signals_csv(path, sig, fs, every=4)
    elif case == "short":
        _signals_csv(path, sig[:, : int(1.5 * fs)], fs)
    else:
        _signals_csv(path, sig, fs)
        frame = pd.read_csv(path)
        if case == "backwards":
            frame.loc[10, "time_s"] = frame.loc[8, "time_s"]
        elif case == "gap":
            frame = frame.drop(index=range(300, 400))
        elif case == "reversing":
            frame["speed_m_s"] = -frame["speed_m_s"]
        else:
            frame["speed_m_s"] = frame["speed_m_s"].astype(object)
            frame.loc[2, "speed_m_s"] = "fast"
        frame.to_csv(path, index=False)
    assert _cli("--signals", path, "--out", tmp_path / "out", "--model", model) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err, err
    assert not (tmp_path / "out").exists()                   # nothing half-written


def test_a_road_profile_is_driven_through_the_car(trained, tmp_path, capsys):
    cfg, model, _, _ = trained
    d, z = iso8608.synthesize(120.0, 0.05, cfg.iso8608.gd_n0_m3["D"], cfg.iso8608.band_cycles_per_m, 3)
    pd.DataFrame({"distance_m": d, "elevation_m": z}).to_csv(tmp_path / "road.csv", index=False)
    assert _cli("--profile", tmp_path / "road.csv", "--speed", 10, "--current", 0.3, "--out", tmp_path / "out",
                "--model", model) == 0
    pred = pd.read_csv(tmp_path / "out" / "predictions.csv")
    assert len(pred) >= 8 and (pred["predicted"] == "pebble").mean() >= 0.5
    sensed = pd.read_csv(tmp_path / "out" / "signals.csv")
    assert list(sensed.columns) == ["time_s", "body_accel_m_s2", "wheel_accel_m_s2", "deflection_m", "speed_m_s"]
    assert "the recogniser's drives switched between" not in capsys.readouterr().out    # 0.3 A: a trained current
    assert _cli("--profile", tmp_path / "road.csv", "--speed", 10, "--current", 1.5, "--out", tmp_path / "hi",
                "--model", model) == 0
    assert ("--current 1.5 A is outside the 0.05-0.3 A the recogniser's drives switched between"
            in capsys.readouterr().out)
    assert _cli("--profile", tmp_path / "road.csv", "--out", tmp_path / "x", "--model", model) == 2
    assert "--profile needs --speed" in capsys.readouterr().err
    assert _cli("--profile", tmp_path / "road.csv", "--speed", 10, "--out", tmp_path / "x",
                "--model", tmp_path / "none.pt") == 2
    assert "no trained response recogniser" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--speed", "nan"], "--profile needs --speed (m/s, a number of at least 1"),
    (["--speed", "0.5"], "--profile needs --speed (m/s, a number of at least 1"),
    (["--speed", "10", "--model", "road.csv"], "road.csv: not a response recogniser of roadsense"),
    (["--speed", "10", "--model", "nothing.pt"], "nothing.pt: no trained response recogniser; --model takes a model.pt"),
    (["--speed", "10", "--out", "road.csv"], "--out road.csv: is a file; a folder is expected"),
])
def test_a_profile_drive_refuses_a_speed_a_model_or_an_out_it_cannot_use(trained, tmp_path, capsys, monkeypatch,
                                                                          args, message):
    cfg, model, _, _ = trained
    d, z = iso8608.synthesize(120.0, 0.05, cfg.iso8608.gd_n0_m3["D"], cfg.iso8608.band_cycles_per_m, 3)
    pd.DataFrame({"distance_m": d, "elevation_m": z}).to_csv(tmp_path / "road.csv", index=False)
    monkeypatch.chdir(tmp_path)
    given = dict(zip(args[::2], args[1::2]))
    assert _cli("--profile", "road.csv", "--out", given.pop("--out", "out"), "--model", given.pop("--model", model),
                *[x for kv in given.items() for x in kv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["road.csv"]          # nothing written


def test_the_signals_a_profile_drive_writes_read_back_to_the_same_windows(trained, tmp_path):
    """The last window is kept: the time stamps' rounding does not cost the last sample."""
    cfg, model, _, _ = trained
    d, z = iso8608.synthesize(120.0, 0.05, cfg.iso8608.gd_n0_m3["D"], cfg.iso8608.band_cycles_per_m, 3)
    pd.DataFrame({"distance_m": d, "elevation_m": z}).to_csv(tmp_path / "road.csv", index=False)
    assert _cli("--profile", tmp_path / "road.csv", "--speed", 10, "--out", tmp_path / "a", "--model", model) == 0
    assert _cli("--signals", tmp_path / "a/signals.csv", "--out", tmp_path / "b", "--model", model) == 0
    a, b = (pd.read_csv(tmp_path / f / "predictions.csv") for f in "ab")
    assert len(a) == len(b) and list(a["predicted"]) == list(b["predicted"])
    assert (tmp_path / "a/signals.csv").is_file()            # not removed when it is what --signals reads ...
    assert _cli("--signals", tmp_path / "a/signals.csv", "--out", tmp_path / "a", "--model", model) == 0
    assert (tmp_path / "a/signals.csv").is_file()
    assert _cli("--signals", tmp_path / "b/../a/signals.csv", "--out", tmp_path / "a", "--model", model) == 0
    assert (tmp_path / "a/signals.csv").is_file()
    (tmp_path / "a/signals.csv").rename(tmp_path / "mine.csv")      # ... but an earlier --profile run's is
    (tmp_path / "a/signals.csv").write_text("an earlier --profile run's")
    assert _cli("--signals", tmp_path / "mine.csv", "--out", tmp_path / "a", "--model", model) == 0
    assert not (tmp_path / "a/signals.csv").exists()


def test_a_profile_too_short_for_one_window_is_one_line(trained, tmp_path, capsys):
    cfg, model, _, _ = trained
    d, z = iso8608.synthesize(3.0, 0.05, cfg.iso8608.gd_n0_m3["D"], cfg.iso8608.band_cycles_per_m, 3)
    pd.DataFrame({"distance_m": d, "elevation_m": z}).to_csv(tmp_path / "scan.csv", index=False)
    assert _cli("--profile", tmp_path / "scan.csv", "--speed", 10, "--out", tmp_path / "out", "--model", model) == 2
    err = capsys.readouterr().err.strip()
    assert "one window needs" in err and "\n" not in err, err


def test_speeds_the_recogniser_never_saw_are_named(trained, tmp_path, capsys):
    """km/h read as m/s: the windows are still classified, and the command says they lie outside training."""
    cfg, model, _, sig = trained
    fast = sig.copy()
    fast[3] *= 3.6
    assert _cli("--signals", _signals_csv(tmp_path / "kmh.csv", fast, cfg.response.sample_rate_hz), "--out",
                tmp_path / "kmh", "--model", model) == 0
    lo, hi = min(cfg.response.speeds_m_s), max(cfg.response.speeds_m_s)
    assert f"at speeds outside the {lo:g}-{hi:g} m/s the recogniser was trained on" in capsys.readouterr().out


@pytest.mark.parametrize("rows, scale, says", [
    ([2], 1000.0, "deflection disagrees with the other signals (it alone leaves what training saw): check the "
                  "units of deflection_m, or of the others"),
    ([0], 1 / 9.81, "body_accel disagrees with the other signals"),
    ([0, 1], 1 / 9.81, "accel disagrees with the other signals")])   # both in g: the one that leaves the range
def test_signals_unlike_any_training_window_are_named(trained, tmp_path, capsys, rows, scale, says):
    """A column in other units (deflection in mm, accelerations in g) moves its band powers by log(scale^2) against
    the others', which one car's roughness and speed move together: the windows are still classified, the command
    says they are unlike every training window and which signal (when one alone) makes them so, and
    predictions.csv marks them; the same drive in SI units passes without the line. A rough road's body acceleration
    in g lies inside the trained range of each band power: only their joint distance sees it."""
    cfg, model, _, sig = trained
    fs = cfg.response.sample_rate_hz
    assert _cli("--signals", _signals_csv(tmp_path / "si.csv", sig, fs), "--out", tmp_path / "si", "--model",
                model) == 0
    assert "unlike every training window" not in capsys.readouterr().out
    assert not pd.read_csv(tmp_path / "si" / "predictions.csv")["unseen"].any()
    odd = sig.copy()
    odd[rows] *= scale
    assert _cli("--signals", _signals_csv(tmp_path / "odd.csv", odd, fs), "--out", tmp_path / "odd", "--model",
                model) == 0
    out = capsys.readouterr().out
    pred = pd.read_csv(tmp_path / "odd" / "predictions.csv")
    assert pred["unseen"].all() and f"{len(pred)} of {len(pred)} window(s) are unlike every training window" in out
    assert says in out


def test_a_road_rougher_than_every_trained_one_is_named(trained, tmp_path, capsys):
    """16 x the roughest class's Gd(n0): every signal's band powers rise together, along the direction roughness
    spreads the training windows most, so only the per-band range sees it; the line says so instead of blaming a
    signal's units. The roughest class itself passes."""
    cfg, model, _, _ = trained
    for name, factor in (("D", 1.0), ("past_D", 16.0)):
        d, z = iso8608.synthesize(120.0, 0.05, cfg.iso8608.gd_n0_m3["D"] * factor, cfg.iso8608.band_cycles_per_m, 5)
        pd.DataFrame({"distance_m": d, "elevation_m": z}).to_csv(tmp_path / f"{name}.csv", index=False)
        assert _cli("--profile", tmp_path / f"{name}.csv", "--speed", 15, "--current", 0.1, "--out",
                    tmp_path / name, "--model", model) == 0
        out = capsys.readouterr().out
        if factor == 1.0:
            assert "unlike every training window" not in out
        else:
            assert "lie above every training window's (a road rougher than every trained road" in out
