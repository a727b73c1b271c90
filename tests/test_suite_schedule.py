"""``make test``'s schedule (tests/conftest.py): units of tests and the slowest first, made where xdist collects."""

from types import SimpleNamespace

import conftest


def test_the_schedule_is_made_on_an_xdist_worker(request):
    """xdist collects the tests on its workers, where it sets ``option.dist`` to "no" and ``option.loadgroup``
    to whether the run is ``--dist loadgroup``: conftest's hook must make its units and order in that state
    (it once read ``dist`` alone, and the schedule was never applied). In the worker's state, every test gets
    its unit's ``xdist_group`` mark, the tests of one unit are adjacent, and the unit of the slowest collected
    test of ``FIRST`` comes first."""
    items = list(request.session.items)
    for option in (SimpleNamespace(dist="no", loadgroup=True), SimpleNamespace(dist="loadgroup")):
        ordered = list(items)
        conftest.pytest_collection_modifyitems(SimpleNamespace(option=option), ordered)
        assert sorted(i.nodeid for i in ordered) == sorted(i.nodeid for i in items)
        groups = [next(i.iter_markers("xdist_group")).args[0] for i in ordered]
        assert all(groups)
        seen, last = set(), None
        for g in groups:  # each unit's tests in one run
            assert g == last or g not in seen, g
            seen.add(g)
            last = g
        ranks = [min((r for r, f in enumerate(conftest.FIRST) if i.nodeid.split("[")[0].endswith(f)), default=99)
                 for i in ordered]  # fmt: skip
        assert ranks[0] == min(ranks)
    unchanged = list(items)
    conftest.pytest_collection_modifyitems(SimpleNamespace(option=SimpleNamespace(dist="no")), unchanged)
    assert unchanged == items  # no xdist (plain pytest): collection order
