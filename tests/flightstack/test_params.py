import json
import os

import pytest

from flightstack.params import FLOAT, INT32, Param, ParamError, ParamStore

DECL = [
    Param("MPC_XY_CRUISE", FLOAT, 5.0, 0.0, 20.0, "m/s", "cruise speed"),
    Param("NAV_DLL_ACT", INT32, 0, 0, 6, "", "data link loss action"),
    Param("MIS_TAKEOFF_ALT", FLOAT, 2.5, 0.0, 100.0, "m", "takeoff altitude"),
]


def test_out_of_range_set_refused_with_message_and_no_change(tmp_path):
    store = ParamStore(DECL, str(tmp_path / "p.json"))
    gen = store.generation
    with pytest.raises(ParamError, match=r"MPC_XY_CRUISE = 25.0 refused: outside \[0, 20\] m/s"):
        store.set("MPC_XY_CRUISE", 25.0)
    assert store.get("MPC_XY_CRUISE") == 5.0 and store.generation == gen
    assert not os.path.exists(tmp_path / "p.json")
    with pytest.raises(ParamError, match="unknown parameter"):
        store.set("NO_SUCH", 1)
    with pytest.raises(ParamError, match="not finite"):
        store.set("MPC_XY_CRUISE", float("nan"))


def test_int32_type_check():
    store = ParamStore(DECL)
    with pytest.raises(ParamError, match="INT32"):
        store.set("NAV_DLL_ACT", 2.5)
    with pytest.raises(ParamError, match="not a number"):
        store.set("NAV_DLL_ACT", True)
    assert store.set("NAV_DLL_ACT", 3.0) is True
    assert store.get("NAV_DLL_ACT") == 3 and isinstance(store.get("NAV_DLL_ACT"), int)
    assert store.set("NAV_DLL_ACT", 3) is False  # unchanged


def test_atomic_persist_and_reload(tmp_path):
    path = str(tmp_path / "params.json")
    store = ParamStore(DECL, path)
    seen = []
    store.observers.append(lambda n, v: seen.append((n, v)))
    store.set("MPC_XY_CRUISE", 12.5)
    store.set("NAV_DLL_ACT", 2)
    assert seen == [("MPC_XY_CRUISE", 12.5), ("NAV_DLL_ACT", 2)]
    assert json.load(open(path)) == {"MPC_XY_CRUISE": 12.5, "NAV_DLL_ACT": 2}  # only non-defaults
    assert [f for f in os.listdir(tmp_path) if f.startswith(".params-")] == []  # no temp left
    again = ParamStore(DECL, path)
    again.load(path)
    assert again.get("MPC_XY_CRUISE") == 12.5 and again.get("NAV_DLL_ACT") == 2
    assert again.get("MIS_TAKEOFF_ALT") == 2.5


def test_set_many_is_all_or_nothing(tmp_path):
    store = ParamStore(DECL, str(tmp_path / "p.json"))
    with pytest.raises(ParamError):
        store.set_many({"MPC_XY_CRUISE": 7.0, "NAV_DLL_ACT": 99})
    assert store.get("MPC_XY_CRUISE") == 5.0


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", json.dumps({"MPC_XY_CRUISE": 500.0}),
                                     json.dumps({"MPC_XY_CRUISE": 6.0, "NO_SUCH": 1})])
def test_broken_file_refused_and_nothing_changes(tmp_path, content):
    path = tmp_path / "params.json"
    path.write_text(content)
    store = ParamStore(DECL, str(path))
    with pytest.raises(ParamError):
        store.load(str(path))
    assert store.get("MPC_XY_CRUISE") == 5.0
    assert path.read_text() == content  # a refused load does not rewrite the file


def test_declarations_checked_and_indexed():
    with pytest.raises(ParamError, match="upper-case"):
        Param("lower", FLOAT, 0, 0, 1)
    with pytest.raises(ParamError, match="default"):
        Param("BAD_DEFAULT", FLOAT, 5, 0, 1)
    with pytest.raises(ParamError, match="declared twice"):
        ParamStore(DECL + DECL[:1])
    store = ParamStore(DECL)
    assert store.names() == sorted(p.name for p in DECL)
    assert store.index("NAV_DLL_ACT") == store.names().index("NAV_DLL_ACT") and len(store) == 3


def test_default_store_collects_module_declarations():
    store = ParamStore.default()
    assert "MAV_SYS_ID" in store and "SYS_FAILURE_EN" in store
