"""How pytest-xdist shares the tests between its workers (scripts/test.sh runs ``-n 2 --dist loadgroup``).

A module-scoped fixture is computed once per worker that runs a test of its module: under plain
``--dist load`` a file's tests are spread over both workers, so its closed-loop drive, envelope
sweep or server start is paid twice. Every test of a file that uses a module-scoped fixture is put
in one ``xdist_group`` (the file's name): the file runs on one worker, the fixture is computed once,
and the JAX programs and compiled NLPs its tests share are built by one process only. xdist starts
the largest groups first; the remaining tests are handed out one by one to fill the gaps. Without
``--dist loadgroup`` the marks change nothing.
"""

from __future__ import annotations

import pytest

SHARED_COMPILES = {"test_perf_equivalence.py", "test_model.py"}
"""Files without a module fixture whose tests still share in-process compiles (eager JAX ops of
the same shapes, the same jitted rollouts): kept on one worker too."""


def _uses_module_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    for name in item.fixturenames:
        defs = info.name2fixturedefs.get(name)
        if defs and defs[-1].scope in ("module", "package"):
            return True
    return False


def _unique_node_ids(items: list[pytest.Item]) -> None:
    """Give items that share a node id their own (the file's, then the item's name).

    schemathesis names every operation's test ``test_no_server_errors`` in its node id (the
    operation only in ``item.name``); xdist's group scheduling keys the work by node id, so under
    ``--dist loadgroup`` all but one of such items would silently not run."""
    count: dict[str, int] = {}
    for item in items:
        count[item.nodeid] = count.get(item.nodeid, 0) + 1
    for item in [item for item in items if count[item.nodeid] > 1]:
        if hasattr(item, "_id"):  # pytest >= 9 keeps the node id as a NodeId
            item._id = item.parent.id.child(item.name)
        else:
            item._nodeid = f"{item.parent.nodeid}::{item.name}"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    _unique_node_ids(items)
    grouped = {item.path.name for item in items if item.path.name in SHARED_COMPILES or _uses_module_fixture(item)}
    for item in items:
        if item.path.name in grouped:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))


@pytest.fixture(scope="module")
def viser_server():
    """An in-process viser server on a free port, one per test module that asks for it."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()
