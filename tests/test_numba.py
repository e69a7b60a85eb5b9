"""How the laws are compiled: a cache keyed on every module that defines laws, and packs."""

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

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


@intrinsic
def _counted(typingctx, array):
    """Whether compiled code counts references to ``array`` (its meminfo is not NULL)."""
    def codegen(context, builder, signature, args):
        a = context.make_array(array)(context, builder, value=args[0])
        return builder.icmp_unsigned("!=", a.meminfo, cgutils.get_null_value(a.meminfo.type))
    return types.boolean(array), codegen


@njit
def _views_of_borrowed(a):
    b = _numba.borrowed(a)
    view = b[1:]
    return _counted(a), _counted(b), _counted(view), view.shape[0], b.strides[0]


@njit
def _write_through_borrowed(a, value):
    b = _numba.borrowed(a)
    b[0, 1] = value
    return b.T[1, 0] + b.sum()


def test_a_borrowed_array_is_the_same_data_without_reference_counts():
    a = np.arange(6.0)
    counted, borrowed_counted, view_counted, size, stride = _views_of_borrowed(a)
    assert counted and not borrowed_counted and not view_counted
    assert (size, stride) == (5, 8)
    strided = np.arange(12.0)[::3]  # strides kept
    assert _views_of_borrowed(strided)[3:] == (3, 24)
    readonly = np.arange(4.0)
    readonly.setflags(write=False)
    assert not _views_of_borrowed(readonly)[1]
    m = np.zeros((2, 3))
    assert _write_through_borrowed(m, 7.0) == 14.0
    assert m[0, 1] == 7.0  # written into the caller's array
    f_ordered = np.asfortranarray(np.ones((2, 3)))
    assert _write_through_borrowed(f_ordered, 2.0) == 2.0 + 7.0
    assert f_ordered[0, 1] == 2.0


@njit
def _borrow_maybe(a):
    if a is None:
        return -1.0 if _numba.borrowed_or_none(a) is None else 0.0
    return _numba.borrowed_or_none(a).sum()


def test_borrowed_or_none_passes_none_through():
    assert _borrow_maybe(None) == -1.0
    assert _borrow_maybe(np.arange(4.0)) == 6.0
