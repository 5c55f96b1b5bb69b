"""granhcs.theory against `granhcs-gpu theory --format json`: the same rows, vectorised over e
and φ, the same refusals naming the keyword."""

import json
import math
import warnings

import numpy as np
import pytest

import granhcs
from conftest import cli_error


def same(a, b):
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def test_the_rows_are_the_cli_json_rows_key_for_key(cli):
    t = granhcs.theory(e=[0.25, 0.4], phi="0.05:0.15:0.05", sonine="both")
    code, out, _ = cli("theory", "--e", "0.25,0.4", "--phi", "0.05:0.15:0.05", "--format", "json")
    assert code == 0
    rows = json.loads(out)
    assert len(t) == len(rows) == 12
    for mine, theirs in zip(t.rows, rows):
        assert list(mine.keys()) == list(theirs.keys())
        assert dict(mine) == theirs


def test_arrays_of_e_and_phi_give_every_pair_e_outermost():
    e = np.array([0.25, 0.4])
    phi = np.array([0.05, 0.1, 0.15])
    t = granhcs.theory(e, phi, sonine="modified")
    assert len(t) == 6
    assert list(t["e"]) == [0.25, 0.25, 0.25, 0.4, 0.4, 0.4]
    assert list(t["phi"]) == [0.05, 0.1, 0.15] * 2
    assert t["l_vortex"].dtype == float and t["l_vortex"].shape == (6,)
    assert set(t["sonine"]) == {"modified"}
    # A scalar works too, and the critical lengths grow as φ falls (the paper's Fig. 3 trend).
    one = granhcs.theory(0.25, 0.05, sonine="standard")
    assert len(one) == 1 and one.rows[0].l_vortex > t["l_vortex"][1]


def test_growth_rates_and_a_measured_cooling_rate(cli):
    t = granhcs.theory(0.4, 0.05, k=[1, 2, 3], l_over_d=30)
    code, out, _ = cli("theory", "--e", "0.4", "--phi", "0.05", "--k", "1,2,3", "--l-over-d", "30", "--format", "json")
    assert [dict(r) for r in t.rows] == json.loads(out)
    assert len(t.rows[0].growth_rates) == 3
    m = granhcs.theory(0.25, 0.1, cooling_rate=0.26)
    assert all(r.cooling_rate == 0.26 for r in m)
    assert "zeta_scale" in m


def test_bad_values_raise_value_error_naming_the_keyword(cli):
    with pytest.raises(ValueError) as err:
        granhcs.theory(e=1.5)
    assert str(err.value) == "e=: restitution 1.5 is outside the allowed range (0, 1]"
    _, _, stderr = cli("theory", "--e", "1.5")
    assert cli_error(stderr) == "--e: restitution 1.5 is outside the allowed range (0, 1]"
    with pytest.raises(ValueError, match=r"^k=: needs l_over_d="):
        granhcs.theory(k=[1])
    with pytest.raises(ValueError, match=r"sonine="):
        granhcs.theory(sonine="neither")
    with pytest.raises(ValueError, match=r"^phi="):
        granhcs.theory(phi=0.6)


def test_a_dense_phi_warns_as_the_cli_does():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        granhcs.theory(0.4, 0.35)
    assert any("0.35" in str(x.message) for x in w)


def test_tables_become_data_frames_when_pandas_is_there():
    pd = pytest.importorskip("pandas")
    df = granhcs.theory(0.25, [0.05, 0.1]).to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns[:3]) == ["e", "phi", "sonine"]
