"""How the laws are compiled: a cache keyed on every module that defines laws, and packs."""

import numpy as np

from rled_redundant import _numba
from rled_redundant.adaptation import robust_term
from rled_redundant.plant import friction_torque


def test_the_laws_cache_is_keyed_on_all_modules_that_define_laws(tmp_path, monkeypatch):
    robust_term(1.0, np.ones(2), 1.0)
    locator = robust_term._cache._impl.locator
    assert isinstance(locator, (_numba._InTreeLocator, _numba._UserWideLocator))
    assert friction_torque._cache._impl.locator.get_source_stamp() == locator.get_source_stamp()
    # a module with a law changes the stamp; one without does not
    for name, text in (("law.py", "@law\ndef f(): pass\n"), ("plain.py", "x = 1\n")):
        (tmp_path / name).write_text(text)
    monkeypatch.setattr(_numba, "_PACKAGE", tmp_path)
    with_law = locator.get_source_stamp()
    (tmp_path / "plain.py").write_text("x = 2\n")
    assert locator.get_source_stamp() == with_law
    (tmp_path / "law.py").write_text("@law\ndef f(): return 1\n")
    assert locator.get_source_stamp() != with_law


def test_a_pack_keeps_its_parts_in_order():
    pack = _numba.Pack(np.arange(3.0), [[1.0, 2.0], [3.0, 4.0]], (5.0,), np.zeros(0))
    assert pack.bounds.tolist() == [0, 3, 7, 8, 8]
    assert _numba.part(pack.values, pack.bounds, 1).tolist() == [1.0, 2.0, 3.0, 4.0]
    assert _numba.part(pack.values, pack.bounds, 3).size == 0
    assert not pack.values.flags.writeable
