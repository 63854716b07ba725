"""examples/cart_pole_swingup.py: the swing-up solves, re-solves without rebuilding, and plots."""

import importlib.util
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "cart_pole_swingup.py"


def test_cart_pole_example(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("cart_pole_swingup", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.main(tmp_path)
    assert res["success"]
    # HS, Radau and trapezoidal agree near 58.8 (tests/test_collocation_solving.py)
    assert 55.0 < res["cost"] < 62.0
    assert res["deviation"] < 1e-2
    costs = res["costs"]
    assert all(c is not None for c in costs.values())
    assert costs[1.6] > costs[1.8] > costs[2.2] > costs[2.5]  # more time, less effort
    for f in ("cart_pole_trajectory.png", "cart_pole_strobe.png", "cart_pole_solution.npz"):
        assert (tmp_path / f).stat().st_size > 1000
    out = capsys.readouterr().out
    assert out.startswith("ok: J = ")
    assert "the first on a cached NLP: True" in out  # re-solves reuse the refined mesh's NLP
