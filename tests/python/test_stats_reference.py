"""`pdd stats` agrees with an independent pandas / NumPy / SciPy implementation of the same
statistics (benches/stats_reference.py; Comfort with SciPy's savgol_filter) on every shared
column of route_stats, scenario_stats, driver_stats and stats.json."""
import importlib.util
import subprocess

from conftest import PDD, ROOT, make_dataset


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benches" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_pdd_stats_match_the_pandas_reference(tmp_path, capsys):
    _, ds = make_dataset(tmp_path, drivers=3)
    stats = tmp_path / "stats"
    subprocess.run([PDD, "stats", str(ds), "--out", str(stats), "--json"], check=True, capture_output=True)
    ref = tmp_path / "ref"
    load("stats_reference").main(str(ds), str(ref))
    code = load("stats_compare").main(str(stats), str(ref))
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "route_stats: 60 rows" in printed
